"""report.html of a study: a small study (paper2 for 1 s, four gains, one
outside the FMU's range) run sequentially; its page read back from the file against
study.csv, the plot files and the study itself, and opened in headless Chromium: no
console errors or network requests, the table sorts by a click on a KPI's header,
every plot rendered."""
from __future__ import annotations

import base64
import csv
import json
import shutil
from importlib import metadata

import pytest

from tests.support.browser import IMAGES_SCRIPT, Chromium, find_chromium
from orchestrator import study
from orchestrator.cli import main
from orchestrator.report.build import png_size
from orchestrator.scenario import builtin_scenarios
from tests.support.report_page import ReportPage

KPIS = ["distance_m", "rms(controller.slip_error)", "final(vehicle.v)"]
GAINS = [400, -5, 200, 800]  # gamma1 >= 0 in the FMU: -5 fails the run at its start
SPEC = {
    "name": "gain_sweep",
    "description": "The super-twisting gain gamma1 (Eq 19) on paper2 for its first second.",
    "scenario": "paper2",
    "stop_time_s": 1.0,
    "vary": {"grid": {"controller.gamma1": GAINS}},
    "kpis": KPIS,
}
needs_chromium = pytest.mark.skipif(find_chromium() is None,
                                    reason="Chromium is not installed (Debian: apt-get install chromium)")


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study_report")
    spec_path = folder / "gain_sweep.json"
    spec_path.write_text(json.dumps(SPEC))
    study(spec_path, out_dir=folder / "out", workers=0, progress=False)
    return folder / "out"


def csv_rows(folder) -> dict[str, dict[str, str]]:
    """study.csv as its text, by run number."""
    with open(folder / "study.csv", newline="", encoding="utf-8") as stream:
        return {row["run"]: row for row in csv.DictReader(stream)}


def page_of(folder) -> ReportPage:
    return ReportPage((folder / "report.html").read_text(encoding="utf-8"))


def header_columns(page: ReportPage) -> list[str]:
    """The study table's columns as the header names them (the run-folder column has no name)."""
    return [cell["data-column"] for cell in page.header_attributes["study-table"] if "data-column" in cell]


def cells_by_column(page: ReportPage, run: str) -> dict[str, tuple[str, dict]]:
    """Run ``run``'s row: column name -> (text shown, the cell's attributes)."""
    texts = page.rows["study-table"][run]
    attributes = page.cell_attributes["study-table"][run]
    return {name: (text, cell) for name, text, cell in zip(header_columns(page), texts, attributes)}


@pytest.fixture(scope="module")
def page(study_dir) -> ReportPage:
    return page_of(study_dir)


def test_the_table_holds_every_run_with_the_kpi_values_of_study_csv(study_dir, page):
    expected = csv_rows(study_dir)
    runs = [key for key in page.rows["study-table"] if not key.startswith("error of")]
    assert runs == list(expected) == ["0", "1", "2", "3"]
    assert header_columns(page) == ["run", "controller.gamma1", "status", "wall_time_s", *KPIS]
    for run, row in expected.items():
        cells = cells_by_column(page, run)
        assert float(cells["controller.gamma1"][0]) == GAINS[int(run)]
        assert cells["status"][0] == row["status"]
        for kpi in KPIS:
            text, attributes = cells[kpi]
            if row[kpi] == "":  # the failed run has no KPIs
                assert attributes["data-value"] == "" and text == "\u2013"
                continue
            # the exact value sorts and shows on hover; 6 significant digits are shown
            assert float(attributes["data-value"]) == float(row[kpi]), (run, kpi)
            assert attributes["title"] == attributes["data-value"]
            assert float(text) == pytest.approx(float(row[kpi]), rel=5e-6), (run, kpi)
        assert float(cells["wall_time_s"][1]["data-value"]) == float(row["wall_time_s"])


def test_the_failed_run_is_marked_with_its_error(study_dir, page):
    expected = csv_rows(study_dir)
    failed = [run for run, row in expected.items() if row["status"] == "failed"]
    assert failed == ["1"]  # gamma1 = -5
    error = expected["1"]["error"]
    assert "gamma1" in error and "below the minimum 0" in error
    assert "failed" in page.row_attributes["study-table"]["1"]["class"].split()
    (line,) = page.rows["study-table"]["error of 1"]
    assert line == "run 1 failed: " + " ".join(error.split())
    for run in ("0", "2", "3"):
        assert "class" not in page.row_attributes["study-table"][run]
        assert f"error of {run}" not in page.rows["study-table"]
    assert "3 of 4 runs complete, 1 failed." in page.text


def test_every_plot_is_embedded_with_its_caption(study_dir, page):
    files = sorted(p.relative_to(study_dir).as_posix() for p in (study_dir / "plots").glob("*.png"))
    # a 1-D grid: one line plot per KPI
    assert len(files) == len(KPIS)
    images = {img["data-file"]: img for img in page.images}
    assert sorted(images) == files
    n_complete = sum(row["status"] == "ok" for row in csv_rows(study_dir).values())
    for file in files:
        data = (study_dir / file).read_bytes()
        image = images[file]
        assert base64.b64decode(image["src"].split(",", 1)[1]) == data
        assert (int(image["width"]), int(image["height"])) == png_size(data)
    for kpi in KPIS:
        assert f"{kpi} against controller.gamma1, over the {n_complete} completed runs." in page.text


def test_the_page_describes_the_study_and_the_software(study_dir, page):
    assert "gain_sweep" in page.text and SPEC["description"] in page.text
    base = json.loads(builtin_scenarios()["paper2"].read_text())
    assert " ".join(base["description"].split()) in page.text
    assert "1 s (set by the study)" in page.text
    how, quantity, meaning, values = page.rows["varied"]["controller.gamma1"]
    assert (how, quantity) == ("grid", "controller.gamma1")
    assert "gamma1 of controller" in meaning
    assert [float(v) for v in values.split(", ")] == GAINS
    assert "4 (grid) = 4 runs" in page.text
    assert page.rows["kpis"]["rms(controller.slip_error)"][1] == \
        "root mean square over time of the recorded variable controller.slip_error"
    for package in ("fmpy", "numpy", "dask", "distributed"):
        assert metadata.version(package) in page.text


def test_the_execution_record_holds_the_wall_time_and_the_plots(study_dir):
    record = json.loads((study_dir / "execution.json").read_text())
    rows = csv_rows(study_dir).values()
    assert record["name"] == "gain_sweep" and record["runs"] == 4 and record["already_complete"] == 0
    assert "one after the other" in record["where"]
    # sequential: the pass lasts at least as long as its runs together
    assert record["wall_time_s"] >= sum(float(row["wall_time_s"]) for row in rows)
    assert sorted(p["file"] for p in record["plots"]) == sorted(
        p.relative_to(study_dir).as_posix() for p in (study_dir / "plots").glob("*.png"))
    assert record["software"]["distributed"] == metadata.version("distributed")


def test_the_page_is_self_contained(study_dir, page):
    html = (study_dir / "report.html").read_text(encoding="utf-8")
    assert len(page.scripts) == 1 and "src" not in page.scripts[0]  # the inline sorter
    assert all(img["src"].startswith("data:image/png;base64,") for img in page.images)
    assert all(link["href"].startswith("data:") for link in page.links)
    assert page.anchors == []  # no run report yet to link to
    assert "http://" not in html and "https://" not in html and "url(" not in html


def test_report_rebuilds_a_study_folder_and_links_the_run_reports_there(study_dir, page, tmp_path, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(study_dir, folder)
    (folder / "report.html").unlink()
    assert main(["report", str(folder)]) == 0
    assert str(folder / "report.html") in capsys.readouterr().out
    rebuilt = page_of(folder)
    assert rebuilt.rows == page.rows
    assert [img["src"] for img in rebuilt.images] == [img["src"] for img in page.images]
    # a run's own report (built from its folder), then linked from its row
    run_id = csv_rows(folder)["2"]["run_id"]
    run_dir = folder / "runs" / run_id[:16]
    assert main(["report", str(run_dir)]) == 0
    assert main(["report", str(folder)]) == 0
    anchors = page_of(folder).anchors
    assert [a["href"] for a in anchors] == [f"runs/{run_id[:16]}/report.html"]
    assert (folder / anchors[0]["href"]).is_file()


def test_a_resumed_study_says_so(study_dir, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(study_dir, folder)
    spec_path = tmp_path / "gain_sweep.json"
    spec_path.write_text(json.dumps(SPEC))
    study(spec_path, out_dir=folder, workers=0, progress=False, plots=False)
    record = json.loads((folder / "execution.json").read_text())
    assert record["already_complete"] == 4 and record["plots"] == []
    again = page_of(folder)
    assert "4 of the runs were already complete" in again.text
    # plots an earlier pass left in plots/ are not shown as this pass's
    assert again.images == [] and "No plots in this folder" in again.text


def test_a_folder_without_its_execution_record_still_gets_its_page(study_dir, page, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(study_dir, folder)
    (folder / "execution.json").unlink()
    assert main(["report", str(folder)]) == 0
    older = page_of(folder)
    assert older.rows["study-table"] == page.rows["study-table"]
    assert "no-execution" in older.ids and "wall time of the study was not recorded" in older.text
    assert sorted(img["data-file"] for img in older.images) == sorted(img["data-file"] for img in page.images)


def test_a_broken_study_folder_is_a_clear_error(study_dir, tmp_path, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(study_dir, folder)
    table = (folder / "study.csv").read_text()
    (folder / "study.csv").unlink()
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "study.csv" in err and "did not finish" in err and "Traceback" not in err
    (folder / "study.csv").write_text(table.replace("final(vehicle.v)", "final(vehicle.omega_w)"))
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "no column 'final(vehicle.v)'" in err and "Traceback" not in err
    (folder / "study.json").write_text("{not json")
    assert main(["report", str(folder)]) == 2
    assert "study.json: not readable JSON" in capsys.readouterr().err


# ---------------------------------------------------------------------------------
# in headless Chromium

#: the study table's runs in the order shown
ORDER_SCRIPT = "[...document.querySelectorAll('#study-table tbody')].map(body => body.dataset.run)"


@pytest.fixture(scope="module")
def browser():
    if find_chromium() is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium)")
    with Chromium() as chromium:
        chromium.open_page(width=1100, height=900)
        yield chromium


@needs_chromium
def test_the_page_loads_without_errors_or_network(browser, study_dir):
    browser.load((study_dir / "report.html").as_uri())
    assert browser.evaluate("document.title") == "gain_sweep: study report"
    assert browser.console_errors() == []
    for url in browser.requested_urls():
        assert url.startswith(("file://", "data:")), url


@needs_chromium
def test_a_click_on_a_kpi_header_sorts_the_runs_by_it(browser, study_dir):
    browser.load((study_dir / "report.html").as_uri())
    kpi = "rms(controller.slip_error)"
    values = {run: float(row[kpi]) for run, row in csv_rows(study_dir).items() if row[kpi]}
    ascending = sorted(values, key=values.get)
    # the values sort differently as text: a text sort would fail this test
    assert ascending != sorted(values, key=lambda run: csv_rows(study_dir)[run][kpi])
    assert browser.evaluate(ORDER_SCRIPT) == ["0", "1", "2", "3"]
    click = f"document.querySelector('th[data-column=\"{kpi}\"]').click()"
    browser.evaluate(click)
    assert browser.evaluate(ORDER_SCRIPT) == ascending + ["1"]  # the failed run (no value) last
    assert browser.evaluate(f"document.querySelector('th[data-column=\"{kpi}\"]').getAttribute('aria-sort')") \
        == "ascending"
    browser.evaluate(click)
    assert browser.evaluate(ORDER_SCRIPT) == ascending[::-1] + ["1"]
    # the failed run's error line moves with it
    assert browser.evaluate("document.querySelector('#study-table tbody:last-of-type').rows[1].dataset.errorOf") == "1"
    # a varied quantity with a negative value sorts numerically too
    browser.evaluate("document.querySelector('th[data-column=\"controller.gamma1\"]').click()")
    assert browser.evaluate(ORDER_SCRIPT) == [str(GAINS.index(g)) for g in sorted(GAINS)]
    assert browser.console_errors() == []


@needs_chromium
def test_the_failed_run_and_its_error_are_in_view(browser, study_dir):
    browser.load((study_dir / "report.html").as_uri())
    shown = browser.evaluate("""(() => {
        const failed = document.querySelector('#study-table tr[data-run="1"]');
        const ok = document.querySelector('#study-table tr[data-run="0"]');
        const line = document.querySelector('#study-table tr[data-error-of="1"] .error-text');
        const box = line.getBoundingClientRect();
        return {failed: getComputedStyle(failed.cells[0]).backgroundColor,
                ok: getComputedStyle(ok.cells[0]).backgroundColor,
                text: line.innerText, left: box.left, right: box.right, height: box.height,
                width: window.innerWidth}; })()""")
    assert shown["failed"] != shown["ok"]
    error = csv_rows(study_dir)["1"]["error"]
    assert " ".join(shown["text"].split()) == "run 1 failed: " + " ".join(error.split())
    assert shown["height"] > 0 and 0 <= shown["left"] and shown["right"] <= shown["width"]


@needs_chromium
def test_every_plot_rendered_at_its_size_and_not_blank(browser, study_dir):
    browser.load((study_dir / "report.html").as_uri())
    images = browser.evaluate(IMAGES_SCRIPT)
    files = sorted(p.relative_to(study_dir).as_posix() for p in (study_dir / "plots").glob("*.png"))
    assert sorted(img["file"] for img in images) == files
    for img in images:
        assert (img["naturalWidth"], img["naturalHeight"]) == png_size((study_dir / img["file"]).read_bytes())
        assert img["complete"] and img["shownHeight"] > 100, img["file"]
        assert img["distinctColours"] > 20, img["file"]
        assert 0.01 < img["inkFraction"] < 0.9, img["file"]
