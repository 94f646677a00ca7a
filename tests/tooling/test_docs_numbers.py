"""The numbers in README.md and docs/ against the current build (tools/docs_numbers.py).

The measured sections of the pages (between ``<!-- numbers:NAME -->`` markers, each on
one page) are regenerated from runs with ``python tools/docs_numbers.py --write``; here
they are measured again and each number compared with its measurement within the
tolerance of its kind (docs_numbers.TOLERANCES, where the reasons are given): 0.5 % for
energies, distances, speeds, currents and powers, one recorded sample for times, a
factor of 3 for agreement figures and residuals that sit at round-off. The words of a
section must be the template's exactly: a claim that changes with the build (braking
or motoring, settled or not) is a word filled from the measurement.

The runs are the shipped scenarios (a few seconds) and the interop comparisons of
tools/agreement/, which are made once per process: after the interop tests
in the same session they cost nothing more here. Benchmark sections (machine-dependent
times) are never compared, only found with the command that produced them.
"""
from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

from tools import docs_numbers as dn

PAGES = dn.read_pages()


@pytest.mark.slow
@pytest.mark.parametrize("section", dn.CHECKED)
def test_measured_section_is_the_current_build(section):
    problems = dn.differences(section, dn.SECTIONS[section](), dn.section_text(section, PAGES))
    assert not problems, "\n".join(problems) + "\n(python tools/docs_numbers.py --write regenerates it)"


@pytest.mark.parametrize("section", [*dn.CHECKED, *dn.BENCHMARKS])
def test_each_section_is_on_exactly_one_page(section):
    page = dn.locate(section, PAGES)
    assert page in dn.pages(), page


def test_a_section_missing_or_on_two_pages_is_refused(tmp_path):
    one, two = tmp_path / "one.md", tmp_path / "two.md"
    marked = "<!-- numbers:x -->\nold\n<!-- /numbers:x -->\n"
    with pytest.raises(KeyError, match="exactly one page"):
        dn.locate("x", {one: marked, two: marked})
    with pytest.raises(KeyError, match="exactly one page"):
        dn.locate("x", {one: "no markers\n"})
    assert dn.locate("x", {one: marked, two: "no markers\n"}) == one


@pytest.mark.parametrize("section, command", [
    ("benchmark", "benchmarks/compare_masters.py"),
    ("study-benchmark", "benchmarks/bench_study.py"),
    ("coupling-accuracy", "benchmarks/coupling_accuracy.py"),
])
def test_benchmark_sections_are_marked_with_the_command_that_made_them(section, command):
    page = PAGES[dn.locate(section, PAGES)]
    text = dn.read_section(page, section)
    begin = page.index(f"<!-- numbers:{section} -->")
    before = page[max(0, begin - 2500):begin]
    assert text.strip(), section
    assert command in text or command in before, f"{section}: no {command} in or just before the section"


def test_a_changed_number_or_word_is_found():
    """The check can fail: the scenario table with one energy 1 % off, or one word
    changed, differs; with the number moved within its rounding it holds."""
    pieces = dn.trimmed(dn.SECTIONS["scenarios"]())
    text = dn.render(pieces)
    assert dn.differences("scenarios", pieces, text) == []
    energy = next(p for p in pieces if isinstance(p, dn.Number) and p.kind == "energy" and p.value > 1)
    position = text.index(energy.text)
    off = f"{energy.value * 1.01:.2f}"
    problems = dn.differences("scenarios", pieces, text[:position] + off + text[position + len(energy.text):])
    assert len(problems) == 1 and f"printed {off}, measured {energy.text}" in problems[0], problems
    reworded = text.replace("drawn from the line", "from the line", 1)
    assert dn.differences("scenarios", pieces, reworded)[0].startswith("scenarios: the words differ")


@pytest.mark.parametrize("printed, value, kind, sample, holds", [
    ("6.95", 6.9523, "energy", 0.0, True),      # rounding of the last digit
    ("6.95", 6.99, "energy", 0.0, False),       # 0.6 %: beyond 0.5 % and the rounding
    ("264.9", 264.92, "time", 0.02, True),
    ("264.9", 265.0, "time", 0.02, False),      # 0.1 s: five samples of 0.02 s
    ("4.5e-4", 1.4e-4, "agreement", 0.0, False),  # a factor 3.2
    ("4.5e-4", 1.6e-4, "agreement", 0.0, True),
    ("4.5e-4", -4.5e-4, "agreement", 0.0, False),
    ("0", 0.0, "agreement", 0.0, True),
])
def test_tolerances(printed, value, kind, sample, holds):
    assert dn.within(printed, dn.Number(value, printed, kind, sample)) is holds


def test_sections_are_replaced_between_their_markers_only():
    readme = "a\n<!-- numbers:x -->\nold\n<!-- /numbers:x -->\nb\n"
    out = dn.replace_section(readme, "x", "new | table\n")
    assert out == "a\n<!-- numbers:x -->\n\nnew | table\n\n<!-- /numbers:x -->\nb\n"
    assert dn.read_section(out, "x") == "new | table"
    with pytest.raises(KeyError):
        dn.read_section(readme, "y")


def test_benchmark_section_from_compare_masters_output():
    markdown = ("paper1, jacobi, 60 s horizon, median of 3; Xeon, 2 cores\n\n"
                "CPU time of the stepping (the process's, all threads):\n\n| contender | a |\n|---|---|\n"
                "| native | 4.90 |\n\nat 1e-03 s: master overhead 0.59 us\n\n"
                "wall time of the stepping:\n\n| contender | a |\n|---|---|\n| native | 5.10 |\n\n")
    section = dn.benchmark_section(markdown)
    assert "| native | 4.90 |" in section and "5.10" not in section
    assert "master overhead 0.59 us" in section and "median of 3; Xeon, 2 cores" in section
    assert "benchmarks/compare_masters.py" in section
