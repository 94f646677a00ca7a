"""A seeded scenario fuzzer: the shipped scenarios, mutated structurally (deleted keys,
wrong types, non-finite and huge numbers, empty and duplicated lists, unicode, deep
nesting, long strings), each run through the command line in this process.

Every outcome must be one of:
* a complete run (exit 0, results.parquet and a summary saying complete), or
* a refusal: exit 2, one ``error:`` line naming the file and a JSON path (``$...``)
  or the option at fault, and no output folder.
Never a traceback (an exception out of ``main``), never a hang: stop times are cut
to 20 steps, and a mutated scenario that the checks expect to run for more than a few
seconds is validated, not run (its long-run warning is checked instead).

Never exit 1 either: a value an FMU refuses although its model description allows it
(VehicleDynamics' ``curve_radius`` between 0 and 30 m, Eq 9, which a curve table
interpolated linearly from 0 to 60 m passes through; a field current start value that
overflows; a parameter pair Eq 19 forbids) is found before the run, when the check
tries the scenario's settings and signal values on each FMU
(:mod:`orchestrator.preflight`), and refused like any other bad scenario.
"""
from __future__ import annotations

import json
import random
import time
from pathlib import Path

import pytest

from orchestrator.api import prepare, release, validate
from orchestrator.cli import main as cli_main
from orchestrator.errors import ScenarioError
from orchestrator.scenario import builtin_scenarios
from orchestrator.studies.spec import builtin_studies

SEED = 20261215
CASES = 500
TIME_BUDGET_S = 120.0  # the whole fuzz run; 28 s on the development machine (2 cores, load 2.5)
LONG_RUN_S = 5.0
#: the length of the scenario name that once made a run hang for over a minute
HUGE = 300_000
#: a refusal quotes the start of a string, never all of it
LONGEST_ERROR_LINE = 600

HOSTILE_VALUES = [
    float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 10**30, 2**63, -(2**63) - 1,
    0, -1, 1.5, 1e-300, True, False, None, "", "é" * 3, "\u202e\u0000x", "x" * 10000,
    [], {}, [1, 2, 3], {"a": 1}, "PowerSupply", "vehicle.v -> controller.v",
]


def nested(depth: int) -> list:
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


def nodes(doc, path=()):
    """Every (path, node) of a JSON document, the root first."""
    yield path, doc
    if isinstance(doc, dict):
        for key, value in doc.items():
            yield from nodes(value, path + (key,))
    elif isinstance(doc, list):
        for i, value in enumerate(doc):
            yield from nodes(value, path + (i,))


def parent_of(doc, path):
    for part in path[:-1]:
        doc = doc[part]
    return doc


def mutate(doc: dict, rng: random.Random) -> str:
    """Apply one structural mutation in place; returns what it did."""
    candidates = [(p, n) for p, n in nodes(doc) if p]
    path, node = rng.choice(candidates)
    parent, last = parent_of(doc, path), path[-1]
    kind = rng.choice(["delete", "replace", "replace", "empty", "duplicate", "unicode-key", "deep", "long"])
    if kind == "delete":
        del parent[last]
    elif kind == "replace":
        parent[last] = rng.choice(HOSTILE_VALUES)
    elif kind == "empty":
        parent[last] = [] if isinstance(node, list) else {} if isinstance(node, dict) else ""
    elif kind == "duplicate" and isinstance(node, list) and node:
        node.append(node[rng.randrange(len(node))])
    elif kind == "duplicate" and isinstance(parent, list):
        parent.insert(last, node)
    elif kind == "unicode-key" and isinstance(node, dict):
        node[rng.choice(["ümlaut", "名前", "a\u0301", "\U0001f682", "x" * 300])] = rng.choice(HOSTILE_VALUES)
    elif kind == "deep":
        parent[last] = nested(rng.choice([40, 200]))  # twice 200 stays inside json's recursion limit
    else:
        parent[last] = (node * 2000) if isinstance(node, str) and node else "y" * rng.choice([300, 5000, HUGE])
    return f"{kind} at {'.'.join(map(str, path))}"


def short(doc: dict) -> dict:
    """The scenario cut to 20 communication steps."""
    step = doc.get("algorithm", {}).get("step_s", 1e-3)
    doc["stop_time_s"] = doc.get("start_time_s", 0.0) + 20 * step
    return doc


def json_text(doc) -> str:
    return json.dumps(doc, allow_nan=True)  # NaN and Infinity as Python's parser reads them


@pytest.mark.slow
def test_mutated_scenarios_run_completely_or_are_refused_with_a_json_path(tmp_path, capsys):
    rng = random.Random(SEED)
    bases = {name: short(json.loads(path.read_text())) for name, path in builtin_scenarios().items()}
    started = time.perf_counter()
    outcomes = {"complete": 0, "refused": 0, "validated-only": 0}
    for case in range(CASES):
        name = rng.choice(sorted(bases))
        doc = json.loads(json.dumps(bases[name]))
        done = [mutate(doc, rng) for _ in range(rng.choice([1, 1, 2, 3]))]
        where = f"case {case} ({name}: {'; '.join(done)})"
        scenario = tmp_path / f"case{case}.json"
        scenario.write_text(json_text(doc), encoding="utf-8")
        out = tmp_path / f"out{case}"
        try:
            system = prepare(str(scenario))
        except ScenarioError:
            system = None
        except BaseException as e:  # anything else is a bug: report the case
            pytest.fail(f"{where}: prepare raised {type(e).__name__}: {e}")
        if system is not None:
            release(system.scenario)
            if system.expected_wall_s > LONG_RUN_S:
                assert system.expected_wall_s < 60 or any(w.startswith("a long run") for w in system.warnings), where
                try:  # the FMUs still try its settings and signal values
                    validate(str(scenario))
                except ScenarioError as e:
                    assert e.json_path.startswith(("$", "--")), f"{where}: {e}"
                outcomes["validated-only"] += 1
                continue
        try:
            rc = cli_main(["run", str(scenario), "--out", str(out), "--no-plots", "-q"])
        except BaseException as e:
            pytest.fail(f"{where}: the command line raised {type(e).__name__}: {e}")
        err = capsys.readouterr().err
        if rc == 0:
            summary = json.loads((out / "summary.json").read_text())
            assert summary["complete"] is True and (out / "results.parquet").is_file(), where
            assert system is not None, f"{where}: ran although prepare refused it"
            outcomes["complete"] += 1
        else:
            assert rc == 2, f"{where}: exit {rc}\n{err}"
            lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
            assert len(lines) == 1, f"{where}: {err}"
            assert f"{scenario}: $" in lines[0] or f"{scenario}: --" in lines[0], f"{where}: {lines[0]}"
            assert not out.exists(), f"{where}: refused but wrote {out}"
            outcomes["refused"] += 1
        assert time.perf_counter() - started < TIME_BUDGET_S, f"fuzzing over budget at case {case}: {outcomes}"
    # the fuzzer exercises both outcomes (a seed that only breaks scenarios tests half)
    assert outcomes["complete"] >= 10 and outcomes["refused"] >= CASES // 2, outcomes
    print(outcomes, f"{time.perf_counter() - started:.1f} s")


def string_sites(doc, path=()):
    """(path, is_key) of every string value and every key of a JSON document."""
    if isinstance(doc, dict):
        for key, value in doc.items():
            yield path + (key,), True
            yield from string_sites(value, path + (key,))
    elif isinstance(doc, list):
        for i, value in enumerate(doc):
            yield from string_sites(value, path + (i,))
    elif isinstance(doc, str):
        yield path, False


def with_huge_string(doc, path, is_key, length):
    """A copy of the document with the string at path (or the key) made ``length``
    characters long, keeping its start so a name still looks like one."""
    doc = json.loads(json.dumps(doc))
    parent, last = parent_of(doc, path), path[-1]
    if is_key:
        parent[(last + "x" * length)[:length]] = parent.pop(last)
    else:
        parent[last] = (parent[last] + "x" * length)[:length]
    return doc


def assert_refused_at_once(argv, file, out, where, capsys, started):
    try:
        rc = cli_main(argv)
    except BaseException as e:
        pytest.fail(f"{where}: the command line raised {type(e).__name__}: {e}")
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert rc == 2 and len(lines) == 1, f"{where}: exit {rc}\n{err[:2000]}"
    assert f"{file}: $" in lines[0], f"{where}: {lines[0][:2000]}"
    assert len(lines[0]) < LONGEST_ERROR_LINE and "characters" in lines[0], f"{where}: {lines[0][:2000]}"
    assert not out.exists(), f"{where}: refused but wrote {out}"
    assert time.perf_counter() - started < TIME_BUDGET_S, f"over budget at {where}"


@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_a_huge_string_anywhere_in_a_scenario_is_refused_at_once(name, tmp_path, capsys):
    """Every string value and every key of a shipped scenario, one at a time, made
    300 000 characters long: ``run`` exits 2 with one short line naming the file and
    the JSON path, and writes nothing (the whole sweep within the fuzzer's budget,
    against a hang)."""
    base = short(json.loads(builtin_scenarios()[name].read_text()))
    started = time.perf_counter()
    sites = list(string_sites(base))
    assert len(sites) > 20, sites
    for i, (path, is_key) in enumerate(sites):
        where = f"{name}: {'key' if is_key else 'value'} at {'.'.join(map(str, path))}"
        scenario = tmp_path / f"case{i}.json"
        scenario.write_text(json_text(with_huge_string(base, path, is_key, HUGE)), encoding="utf-8")
        out = tmp_path / f"out{i}"
        assert_refused_at_once(["run", str(scenario), "--out", str(out), "--no-plots", "-q"], scenario, out,
                               where, capsys, started)


@pytest.mark.parametrize("path, length, json_path", [
    (("name",), 129, "$.name"),                                    # names: 128 characters
    (("components", "motor_1"), 129, "$.components"),              # an instance name (a key)
    (("connections", 0), 2101, "$.connections[0]"),
    (("signals", "speed_profile", "to", 0), 1025, "$.signals.speed_profile.to[0]"),
    (("components", "motor_1", "description"), 4097, "$.components.motor_1.description"),
])
def test_each_kind_of_string_has_its_limit(path, length, json_path, tmp_path, capsys):
    """One character over a kind's limit is refused at its JSON path."""
    base = short(json.loads(builtin_scenarios()["paper1"].read_text()))
    is_key = path == ("components", "motor_1")
    scenario = tmp_path / "s.json"
    scenario.write_text(json_text(with_huge_string(base, path, is_key, length)), encoding="utf-8")
    assert cli_main(["validate", str(scenario)]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"error: {scenario}: {json_path}: ") and f"of {length} characters" in line, line


@pytest.mark.parametrize("name", sorted(builtin_studies()))
def test_a_huge_string_anywhere_in_a_study_is_refused_at_once(name, tmp_path, capsys):
    """The same for every string and key of a shipped study (``study`` exits 2
    before any run)."""
    base = json.loads(builtin_studies()[name].read_text())
    base["scenario"] = str(builtin_scenarios()[base["scenario"]]) if base["scenario"] in builtin_scenarios() \
        else base["scenario"]
    started = time.perf_counter()
    for i, (path, is_key) in enumerate(string_sites(base)):
        where = f"{name}: {'key' if is_key else 'value'} at {'.'.join(map(str, path))}"
        study = tmp_path / f"study{i}.json"
        study.write_text(json_text(with_huge_string(base, path, is_key, HUGE)), encoding="utf-8")
        out = tmp_path / f"out{i}"
        assert_refused_at_once(["study", str(study), "--out", str(out), "--workers", "0", "-q"], study, out,
                               where, capsys, started)
