"""The report of a shipped scenario opened in a real browser (headless Chromium over
its DevTools protocol, tests/support/browser.py): it loads without console errors or network
requests, its summary table shows the run's distance and energy as summary.json has
them, and every figure is decoded at its size and is not blank."""
from __future__ import annotations

import json

import numpy as np
import pytest

import orchestrator
from tests.support.browser import IMAGES_SCRIPT, Chromium, find_chromium
from orchestrator.report.build import ENERGY_CHART_WIDTH_PX, png_size

pytestmark = pytest.mark.skipif(find_chromium() is None,
                                reason="Chromium is not installed (Debian: apt-get install chromium)")

#: the summary table as the browser lays it out: each row's cells as shown
SUMMARY_SCRIPT = """
[...document.querySelectorAll("#summary tr[data-key]")].map(row => ({
  key: row.dataset.key, cells: [...row.cells].map(cell => cell.innerText.trim()),
  visible: row.getBoundingClientRect().height > 0}))
"""

PREFIX = {"G": 1e9, "M": 1e6, "k": 1e3, "": 1.0}


def shown_number(value_text: str, unit_text: str) -> float:
    if unit_text.endswith("J") and len(unit_text) in (1, 2):
        return float(value_text) * PREFIX[unit_text[:-1]]
    return float(value_text)


@pytest.fixture(scope="module")
def paper2_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper2_browser")
    result = orchestrator.run("paper2", out_dir=out, stop_time_s=3.0)
    assert result.complete, result.error
    return out


@pytest.fixture(scope="module")
def browser():
    with Chromium() as chromium:
        chromium.open_page(width=1100, height=900)
        yield chromium


def test_the_browser_check_sees_errors_when_there_are_some(browser, tmp_path):
    """The harness itself: a page with a script error, a console error and a missing
    image is reported as such (so a clean report is clean for a reason)."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><head><title>broken</title></head><body>'
                    '<img src="missing.png"><script>console.error("boom"); undefinedFunction();</script>'
                    '</body></html>')
    browser.load(page.as_uri())
    errors = " | ".join(browser.console_errors())
    assert "boom" in errors
    assert "undefinedFunction" in errors
    assert "missing.png" in errors or "ERR_FILE_NOT_FOUND" in errors


def test_the_report_loads_without_errors_or_network(browser, paper2_report, tmp_path):
    browser.load((paper2_report / "report.html").as_uri())
    assert browser.evaluate("document.title") == "paper2: simulation report"
    assert browser.console_errors() == []
    # the only resources: the page itself and its embedded data
    for url in browser.requested_urls():
        assert url.startswith(("file://", "data:")), url
    shot = browser.screenshot(tmp_path / "report.png")
    width, height = png_size(shot)
    assert width == 1100
    assert height == browser.evaluate("document.documentElement.scrollHeight")
    import matplotlib.image
    pixels = matplotlib.image.imread(tmp_path / "report.png")
    assert pixels[..., :3].std() > 0.05  # text, tables and figures, not an empty page


def test_the_summary_table_shows_the_runs_distance_and_energy(browser, paper2_report):
    browser.load((paper2_report / "report.html").as_uri())
    summary = json.loads((paper2_report / "summary.json").read_text())
    rows = {row["key"]: row for row in browser.evaluate(SUMMARY_SCRIPT)}
    for key in ("distance_m", "energy_at_motor_shafts_vehicle_J", "energy_losses_J", "top_speed_m_s"):
        row = rows[key]
        assert row["visible"], key
        label, value, unit, summary_key = row["cells"]
        assert summary_key == key
        assert shown_number(value, unit) == pytest.approx(summary[key], rel=1e-5), key
    assert rows["distance_m"]["cells"][2] == "m"


def test_every_figure_rendered_at_its_size_and_not_blank(browser, paper2_report):
    browser.load((paper2_report / "report.html").as_uri())
    images = browser.evaluate(IMAGES_SCRIPT)
    files = sorted(p.name for p in paper2_report.glob("fig*.png"))
    assert len(files) == 5
    assert sorted(img["file"] for img in images if img["file"] != "energy balance") == files
    for img in images:
        if img["file"] == "energy balance":
            assert img["naturalWidth"] == ENERGY_CHART_WIDTH_PX
        else:
            assert (img["naturalWidth"], img["naturalHeight"]) == png_size((paper2_report / img["file"]).read_bytes())
        assert img["complete"] and img["shownHeight"] > 100, img["file"]
        # a plot: axes, text and curves over a white background
        assert img["distinctColours"] > 20, img["file"]
        assert 0.01 < img["inkFraction"] < 0.9, img["file"]


def test_an_incomplete_run_shows_its_error_first(browser, tmp_path):
    # a 20 m curve from 1 s, which VehicleDynamics refuses (Eq 9: R > Cr2 = 30 m), given
    # by another FMU during the run, so the check before the run cannot see it
    track = {"fmu": "SignalSource", "parameters": {"ch1_n": 2, "ch1_interpolation": 1, "ch1_x2": 1.0, "ch1_y2": 20.0}}
    doc = {"start_time_s": 0.0, "stop_time_s": 2.0,
           "components": {"vehicle": {"fmu": "VehicleDynamics", "parameters": {"v_start": 5.0, "omega_w_start": 14.7}},
                          "track": track},
           "connections": ["track.y1 -> vehicle.curve_radius"],
           "algorithm": {"method": "jacobi", "step_s": 0.001}, "recording": {"decimation": 10}}
    path = tmp_path / "tight_curve.json"
    path.write_text(json.dumps(doc))
    result = orchestrator.run(path, out_dir=tmp_path / "out")
    assert not result.complete
    browser.load((tmp_path / "out" / "report.html").as_uri())
    assert browser.console_errors() == []
    banner = browser.evaluate("""(() => { const box = document.getElementById("incomplete").getBoundingClientRect();
        const table = document.getElementById("summary").getBoundingClientRect();
        return {top: box.top, height: box.height, tableTop: table.top,
                error: document.getElementById("run-error").innerText}; })()""")
    assert banner["height"] > 0 and banner["top"] < banner["tableTop"]
    assert banner["top"] < 900  # on the first screen
    assert " ".join(banner["error"].split()) == " ".join(result.error.split())
    assert np.isfinite(banner["top"])
