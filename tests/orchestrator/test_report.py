"""run.json and report.html of a run: what they hold, read back from the
files, against values computed here from the FMUs and summary.json."""
from __future__ import annotations

import base64
import hashlib
import json
import platform
from importlib import metadata
from xml.etree import ElementTree

import fmpy
import numpy
import pytest
from fmpy.model_description import read_model_description

import orchestrator
from orchestrator.cli import main
from orchestrator.fmus import fmu_path
from orchestrator.report.build import ENERGY_CHART_WIDTH_PX, ENERGY_SECTIONS, FIGURE_CAPTIONS, png_size
from orchestrator.traction.figures import FIGURE_FILES
from tests.support.report_page import ReportPage, shown_value


@pytest.fixture(scope="module")
def paper2_run(tmp_path_factory):
    """Paper scenario 2, first 2 s, with one controller gain overridden."""
    out = tmp_path_factory.mktemp("paper2_report")
    result = orchestrator.run("paper2", out_dir=out, stop_time_s=2.0, overrides={"controller.gamma1": 300.0})
    assert result.complete, result.error
    return result


def fmu_starts(model: str) -> dict[str, str]:
    md = read_model_description(str(fmu_path(model)), validate=False)
    return {v.name: v.start for v in md.modelVariables}


def page_of(folder) -> ReportPage:
    return ReportPage((folder / "report.html").read_text(encoding="utf-8"))


def test_the_manifest_names_the_fmu_files_and_what_was_changed(paper2_run):
    manifest = json.loads((paper2_run.out_dir / "run.json").read_text())
    assert manifest["scenario"]["name"] == "paper2"
    assert manifest["scenario"]["stop_time_s"] == 2.0
    components = {c["name"]: c for c in manifest["components"]}
    assert list(components) == ["vehicle", "controller"]
    for name, model in (("vehicle", "VehicleDynamics"), ("controller", "SlipController")):
        comp = components[name]
        path = fmu_path(model)
        md = read_model_description(str(path), validate=False)
        assert comp["model_identifier"] == model
        assert comp["fmi_version"] == "2.0"
        assert comp["guid"] == md.guid
        assert comp["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    # what paper2.json sets (the start parameters v_start, omega_w_start; control_mode) and
    # the --set gain, each with the FMU's own default beside it
    vehicle_defaults, controller_defaults = fmu_starts("VehicleDynamics"), fmu_starts("SlipController")
    changed = {c["name"]: c for c in components["vehicle"]["changed"]}
    assert set(changed) == {"v_start", "omega_w_start"}
    assert changed["v_start"]["value"] == 10.5 and changed["v_start"]["default"] == float(vehicle_defaults["v_start"])
    assert changed["v_start"]["kind"] == "parameter" and changed["v_start"]["unit"] == "m/s"
    assert changed["omega_w_start"]["value"] == 50.0
    changed = {c["name"]: c for c in components["controller"]["changed"]}
    assert set(changed) == {"control_mode", "gamma1"}
    assert changed["gamma1"]["value"] == 300.0
    assert changed["gamma1"]["default"] == float(controller_defaults["gamma1"])
    assert changed["control_mode"]["value"] == 1
    assert changed["control_mode"]["default"] == int(controller_defaults["control_mode"])
    software = manifest["software"]
    assert software["fmpy"] == fmpy.__version__
    assert software["numpy"] == numpy.__version__
    assert software["python"] == platform.python_version()
    assert software["traction-cosim"] == metadata.version("traction-cosim")


def test_a_value_set_to_the_fmu_default_is_not_listed_as_changed(tmp_path):
    default_gamma1 = float(fmu_starts("SlipController")["gamma1"])
    orchestrator.run("paper2", out_dir=tmp_path, stop_time_s=0.1, plots=False,
                     overrides={"controller.gamma1": default_gamma1})
    manifest = json.loads((tmp_path / "run.json").read_text())
    controller = next(c for c in manifest["components"] if c["name"] == "controller")
    assert [c["name"] for c in controller["changed"]] == ["control_mode"]


def test_the_report_is_one_self_contained_file(paper2_run):
    html = (paper2_run.out_dir / "report.html").read_text(encoding="utf-8")
    page = ReportPage(html)
    assert page.scripts == []
    for link in page.links:
        assert link["href"].startswith("data:")
    for attributes in page.images:
        assert attributes["src"].startswith(("data:image/png;base64,", "data:image/svg+xml;base64,"))
    assert "http://" not in html and "https://" not in html
    assert "src=\"file:" not in html and "url(" not in html


def test_every_figure_is_embedded_with_its_caption(paper2_run):
    folder = paper2_run.out_dir
    page = page_of(folder)
    figures = {img["data-file"]: img for img in page.images if img.get("data-file", "").endswith(".png")}
    expected = {name for number, name in FIGURE_FILES.items() if number in (14, 15, 16, 17, 18)}
    assert set(figures) == expected
    for number in (14, 15, 16, 17, 18):
        name = FIGURE_FILES[number]
        data = (folder / name).read_bytes()
        # the very bytes of the PNG file, at its size
        assert base64.b64decode(figures[name]["src"].split(",", 1)[1]) == data
        width, height = png_size(data)
        assert (int(figures[name]["width"]), int(figures[name]["height"])) == (width, height)
        assert FIGURE_CAPTIONS[number] in page.text


def test_the_report_shows_the_scenario_and_its_key_numbers(paper2_run):
    page = page_of(paper2_run.out_dir)
    summary = json.loads((paper2_run.out_dir / "summary.json").read_text())
    doc = json.loads(orchestrator.scenario.builtin_scenarios()["paper2"].read_text())
    assert "paper2" in page.text and " ".join(doc["description"].split()) in page.text
    rows = page.rows["summary"]
    for key in ("distance_m", "top_speed_m_s", "end_time_s", "energy_at_motor_shafts_vehicle_J", "energy_losses_J"):
        assert shown_value(rows[key]) == pytest.approx(summary[key], rel=1e-5), key
    assert rows["distance_m"][2] == "m" and rows["top_speed_m_s"][2] == "m/s"
    # no supply in this system: no line energy row rather than a wrong one
    assert "energy_from_line_J" not in rows


def test_the_energy_balance_table_holds_every_energy_term(paper2_run):
    page = page_of(paper2_run.out_dir)
    summary = json.loads((paper2_run.out_dir / "summary.json").read_text())
    rows = page.rows["energy"]
    terms = [k for k, v in summary.items() if k.startswith("energy_") and k.endswith("_J") and v is not None
             and k != "energy_losses_J"]
    assert terms
    for key in terms:
        assert shown_value(rows[key]) == pytest.approx(summary[key], rel=1e-5), key
    # shares of the energy at the motor shafts (no line in this system), e.g. the kinetic energy
    share = float(rows["energy_kinetic_change_J"][3].split()[0])
    expected = 100.0 * summary["energy_kinetic_change_J"] / summary["energy_at_motor_shafts_vehicle_J"]
    assert share == pytest.approx(expected, rel=2e-3)
    chart = next(img for img in page.images if img.get("data-file") == "energy balance")
    assert int(chart["width"]) == ENERGY_CHART_WIDTH_PX
    # one bar per energy term, its length in proportion to the term (and a zero-length
    # term still shown as a sliver), its tooltip the term in MJ
    svg = ElementTree.fromstring(base64.b64decode(chart["src"].split(",", 1)[1]))
    bars = [r for r in svg.iter("{http://www.w3.org/2000/svg}rect") if r.find("{http://www.w3.org/2000/svg}title") is not None]
    shown = {b.find("{http://www.w3.org/2000/svg}title").text.rsplit(": ", 1)[0]: b for b in bars}
    labels = {label: summary[key] for _, rows_of in ENERGY_SECTIONS for key, label in rows_of
              if summary.get(key) is not None and key != "energy_balance_residual_J"}
    assert set(shown) == set(labels)
    largest = max(labels.values(), key=abs)
    px_per_j = float(shown[next(k for k, v in labels.items() if v == largest)].get("width")) / abs(largest)
    for label, value in labels.items():
        assert float(shown[label].get("width")) == pytest.approx(max(abs(value) * px_per_j, 0.5), abs=0.11), label


def test_the_report_lists_components_and_changed_parameters(paper2_run):
    page = page_of(paper2_run.out_dir)
    manifest = json.loads((paper2_run.out_dir / "run.json").read_text())
    for comp in manifest["components"]:
        assert comp["sha256"] in page.text and comp["guid"] in page.text and comp["file_name"] in page.text
    default = float(fmu_starts("SlipController")["gamma1"])
    name, kind, value, fmu_default, description = page.rows["controller"]["gamma1"]
    assert (name, kind) == ("gamma1", "parameter")
    assert float(value.split()[0]) == 300.0
    assert float(fmu_default.split()[0]) == pytest.approx(default, rel=1e-12)
    assert description == " ".join(next(v.description for v in read_model_description(
        str(fmu_path("SlipController")), validate=False).modelVariables if v.name == "gamma1").split())
    assert float(page.rows["vehicle"]["v_start"][2].split()[0]) == 10.5
    for name in ("fmpy", "numpy", "python", fmpy.__version__, numpy.__version__):
        assert name in page.text


def incomplete_run(tmp_path):
    """A vehicle run into a 20 m curve radius at t = 1 s: the FMU refuses it (Eq 9:
    R > Cr2 = 30 m). Another FMU (a SignalSource table) gives the radius during the
    run, so the check before the run cannot see it."""
    track = {"fmu": "SignalSource", "parameters": {"ch1_n": 2, "ch1_interpolation": 1, "ch1_x2": 1.0, "ch1_y2": 20.0}}
    doc = {"name": "coasting into a tight curve", "description": "stops at 1 s",
           "start_time_s": 0.0, "stop_time_s": 2.0,
           "components": {"vehicle": {"fmu": "VehicleDynamics", "parameters": {"v_start": 5.0, "omega_w_start": 14.7}},
                          "track": track},
           "connections": ["track.y1 -> vehicle.curve_radius"],
           "algorithm": {"method": "jacobi", "step_s": 0.001}, "recording": {"decimation": 10}}
    path = tmp_path / "coast.json"
    path.write_text(json.dumps(doc))
    return orchestrator.run(path, out_dir=tmp_path / "out")


@pytest.mark.slow
def test_an_incomplete_run_shows_its_error_at_the_top(tmp_path):
    result = incomplete_run(tmp_path)
    assert not result.complete
    page = page_of(tmp_path / "out")
    assert "incomplete" in page.ids and "summary" in page.ids
    assert page.ids.index("incomplete") < page.ids.index("summary")
    assert result.error.split(":")[0] in page.text
    assert " ".join(result.error.split()) in page.text
    manifest = json.loads((tmp_path / "out" / "run.json").read_text())
    assert manifest["complete"] is False and manifest["error"] == result.error


def test_report_rebuilds_from_the_folder(paper2_run, tmp_path, capsys):
    folder = tmp_path / "copy"
    folder.mkdir()
    for path in paper2_run.out_dir.iterdir():
        if path.name != "report.html":
            (folder / path.name).write_bytes(path.read_bytes())
    assert main(["report", str(folder)]) == 0
    assert str(folder / "report.html") in capsys.readouterr().out
    rebuilt, original = page_of(folder), page_of(paper2_run.out_dir)
    assert rebuilt.rows == original.rows
    assert [i["src"] for i in rebuilt.images] == [i["src"] for i in original.images]
    # a folder of an older run (no run.json) still gets its report, saying what is missing
    (folder / "run.json").unlink()
    assert main(["report", str(folder)]) == 0
    page = page_of(folder)
    assert "no-manifest" in page.ids and page.rows["summary"] == original.rows["summary"]


def test_report_of_a_folder_that_is_not_a_run_is_a_clear_error(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert "missing" in err and "no such folder" in err and "Traceback" not in err
    assert main(["report", str(tmp_path)]) == 2
    assert "no summary.json" in capsys.readouterr().err
    (tmp_path / "summary.json").write_text("{not json")
    assert main(["report", str(tmp_path)]) == 2
    assert "summary.json: not readable JSON" in capsys.readouterr().err


@pytest.mark.slow
def test_figures_an_earlier_run_left_in_the_folder_are_not_shown(tmp_path):
    orchestrator.run("paper2", out_dir=tmp_path, stop_time_s=0.5)
    assert (tmp_path / FIGURE_FILES[18]).is_file()
    assert any(img.get("data-file") == FIGURE_FILES[18] for img in page_of(tmp_path).images)
    orchestrator.run("paper2", out_dir=tmp_path, stop_time_s=0.5, plots=False)
    manifest = json.loads((tmp_path / "run.json").read_text())
    assert FIGURE_FILES[18] not in manifest["files"]
    assert {"results.parquet", "summary.json"} <= set(manifest["files"])
    assert [img.get("data-file") for img in page_of(tmp_path).images] == ["energy balance"]
