"""tools/mutation_check.py itself, on one cheap mutant (a Python one: no build): it is
reported killed by the test that covers it; a mutant whose snippet is not in its file
is an error; --list and --only. The full list is run by hand (docs/testing.md, Mutation check)."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "tools" / "mutation_check.py"
CHEAP = "signal-step-table-linear"


def mutant_list():
    spec = importlib.util.spec_from_file_location("mutants_under_test", REPO / "tools" / "mutants.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def check(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)


def table_row(output: str, mutant_id: str) -> list[str]:
    rows = [line.split() for line in output.splitlines() if line.startswith(mutant_id + " ")]
    assert len(rows) == 1, output
    return rows[0]


@pytest.mark.slow
def test_the_cheap_mutant_is_killed_by_the_test_that_covers_it():
    done = check("--only", CHEAP)
    assert done.returncode == 0, done.stdout + done.stderr
    row = table_row(done.stdout, CHEAP)
    assert row[1] == "killed"
    assert row[3] == "tests/orchestrator/test_units.py::test_step_table_holds_value_from_its_time"
    assert "1 mutants: 1 killed, 0 survived, 0 errors" in done.stdout


def test_a_snippet_that_does_not_match_is_an_error(tmp_path):
    cheap = next(m for m in mutant_list().MUTANTS if m.id == CHEAP)
    rotten = tmp_path / "rotten_mutants.py"
    rotten.write_text(
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('listed_mutants', {str(REPO / 'tools' / 'mutants.py')!r})\n"
        "listed = importlib.util.module_from_spec(spec)\n"
        "sys.modules[spec.name] = listed\n"
        "spec.loader.exec_module(listed)\n"
        "MUTANTS = [listed.Mutant('rotten', %r, %r, 'x', %r, 'a snippet the file no longer has')]\n"
        % (cheap.file, cheap.original + " # not in the file", cheap.tests))
    done = check("--mutants", str(rotten), "--no-baseline")
    assert done.returncode == 1, done.stdout + done.stderr
    row = table_row(done.stdout, "rotten")
    assert row[1] == "error"
    assert "occurs 0 times in orchestrator/signals.py" in done.stdout


def test_list_and_an_unknown_id():
    done = check("--list")
    assert done.returncode == 0, done.stderr
    listed = {line for line in done.stdout.splitlines() if line and not line.startswith(" ")}
    assert listed == {m.id for m in mutant_list().MUTANTS}
    unknown = check("--only", "no-such-mutant")
    assert unknown.returncode == 2
    assert "unknown mutant id(s): no-such-mutant" in unknown.stderr
    assert "Traceback" not in unknown.stderr


def test_the_killing_tests_are_read_from_the_short_summary_only():
    """A failing test's captured log may hold lines starting with ERROR; the killers
    are the node ids of pytest's short test summary, parameters with spaces included."""
    spec = importlib.util.spec_from_file_location("mutation_check_under_test", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = script
    spec.loader.exec_module(script)
    output = ("F\n=== FAILURES ===\n------ Captured log call ------\n"
              "ERROR    orchestrator.fmu.vehicle:logger.py:53 fmi2SetReal: rejected (t=0.7)\n"
              "==================== short test summary info ====================\n"
              "FAILED tests/test_a.py::test_b[1 2] - assert 1 == 2\n"
              "ERROR tests/test_c.py::test_d\n"
              "!!!!! stopping after 1 failures !!!!!\n")
    assert script.failed_tests(output) == ["tests/test_a.py::test_b[1 2]", "tests/test_c.py::test_d"]
