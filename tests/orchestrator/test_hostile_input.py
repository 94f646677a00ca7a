"""Hostile and careless input, the Python side: one test per class, each
with the hostile file or situation built here.

* an .ssp whose component source walks out of the archive, and a planted unpack cache
* non-finite, overflowing and oversized times; wrong JSON types and shapes
* values outside what an FMU declares (min, max, integer width, enumeration items)
* an FMU whose binary cannot be loaded or whose GUID does not match
* an output folder that cannot be written, before and during the run
* SIGINT and SIGTERM to a running ``python -m orchestrator run``
* an output folder reused by two runs
* tiny steps (the warning, the bar) and a failed initialization (no spurious terminate)

Every refused scenario must give exit status 2 and one ``error:`` line naming the
file and the JSON path (or option), with no traceback and nothing written.
"""
from __future__ import annotations

import json
import logging
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest
from lxml import etree

from orchestrator import ScenarioError, fmu_path
from orchestrator.api import export_ssp, run, validate
from orchestrator.cli import main as cli_main
from orchestrator.modeldesc import Variable
from orchestrator.scenario import MAX_NESTING, builtin_scenarios
from orchestrator.ssp import NS, SspError, load_ssp
from orchestrator.stepping import run_in_chunks
from orchestrator.system import range_problem

REPO = Path(__file__).resolve().parents[2]


def scenario_doc(name: str) -> dict:
    return json.loads(builtin_scenarios()[name].read_text())


def write_json(folder: Path, doc, name: str = "scenario.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(doc))
    return path


def refused(args: list[str], capsys) -> str:
    """Run the CLI in this process; assert rc 2 and one error line; return it."""
    rc = cli_main(args)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ---- SSP: nothing escapes the unpack folder ---------------------------------------

@pytest.fixture(scope="module")
def paper2_ssp(tmp_path_factory) -> Path:
    return export_ssp("paper2", tmp_path_factory.mktemp("ssp") / "paper2.ssp", stop_time_s=0.05)


def rewrite_ssp(source: Path, target: Path, edit_ssd, extra: dict[str, bytes] | None = None) -> Path:
    """A copy of an .ssp with its SSD edited (text -> text) and members added."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = edit_ssd(data.decode()).encode()
            zout.writestr(item, data)
        for name, data in (extra or {}).items():
            zout.writestr(name, data)
    return target


def test_ssp_component_source_outside_the_archive_is_refused(paper2_ssp, tmp_path, monkeypatch):
    """A source '../../x/Outside.fmu' with a member of that name: zipfile extracts the
    member inside the folder, but the source path itself resolves outside it, where
    an FMU waits; the package is refused naming the component's source attribute."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "t" / "tmp"))
    (tmp_path / "t" / "tmp").mkdir(parents=True)
    with zipfile.ZipFile(paper2_ssp) as z:
        member = next(n for n in z.namelist() if n.endswith("VehicleDynamics.fmu"))
        fmu_bytes = z.read(member)
    outside = "../../x/Outside.fmu"
    # the file the source reaches from $TMPDIR/traction-cosim-ssp-XXXX/, were it opened
    (tmp_path / "t" / "x").mkdir()
    (tmp_path / "t" / "x" / "Outside.fmu").write_bytes(fmu_bytes)
    bad = rewrite_ssp(paper2_ssp, tmp_path / "traversal.ssp",
                      lambda ssd: ssd.replace(f'source="{member}"', f'source="{outside}"'), {outside: fmu_bytes})
    with pytest.raises(SspError) as e:
        validate(bad)
    assert "@source" in e.value.json_path and "vehicle" in e.value.json_path
    assert "resolves outside the unpacked archive" in e.value.problem


def test_ssp_unpacks_into_a_fresh_private_folder_and_ignores_a_planted_cache(paper2_ssp, tmp_path, monkeypatch):
    """The old predictable cache ($TMPDIR/traction-cosim-ssp/<hash>/ with a marker)
    is planted with a broken VehicleDynamics.fmu: the run must not use it. Each load
    unpacks into its own folder of mode 0700, removed after the run."""
    import hashlib
    import tempfile

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    digest = hashlib.sha256(paper2_ssp.read_bytes()).hexdigest()[:20]
    planted = tmp / "traction-cosim-ssp" / digest
    with zipfile.ZipFile(paper2_ssp) as z:
        members = z.namelist()
    for name in members:
        (planted / name).parent.mkdir(parents=True, exist_ok=True)
        (planted / name).write_bytes(b"planted by someone else")
    (planted / ".complete").touch()

    doc = load_ssp(paper2_ssp)
    fmu = Path(doc["components"]["vehicle"]["fmu"])
    unpacked = tmp / fmu.relative_to(tmp).parts[0]   # the folder made for this load
    assert unpacked.name.startswith("traction-cosim-ssp-") and unpacked != planted.parent
    assert (unpacked.stat().st_mode & 0o777) == 0o700
    assert zipfile.is_zipfile(doc["components"]["vehicle"]["fmu"])

    before = set(tmp.iterdir())
    result = run(paper2_ssp, plots=False)
    assert result.complete, result.error
    assert set(tmp.iterdir()) == before  # the run's unpack and FMU folders are gone


# ---- times, sizes, types and shapes ------------------------------------------------

@pytest.mark.parametrize("args, where", [
    (["--stop", "nan"], "--stop"),
    (["--step", "nan"], "--step"),
    (["--stop", "inf"], "--stop"),
    (["--step", "-0.001"], "--step"),
    (["--stop", "1e308"], "$.algorithm.step_s"),                     # 1e311 steps
])
def test_non_finite_and_overflowing_options_are_refused(args, where, tmp_path, capsys):
    out = tmp_path / "out"
    line = refused(["run", "paper2", "--out", str(out), *args], capsys)
    assert where in line
    assert not out.exists()


@pytest.mark.parametrize("edit, where", [
    (lambda d: d.update(start_time_s=-1e308, stop_time_s=1e308), "$.stop_time_s"),  # the span overflows
    (lambda d: d.update(start_time_s=-1e308), "$.algorithm.step_s"),     # 1e311 steps
    (lambda d: d.update(stop_time_s=float("nan")), "$.stop_time_s"),
    (lambda d: d["algorithm"].update(step_s=float("inf")), "$.algorithm.step_s"),
    (lambda d: d["components"]["vehicle"]["parameters"].update(v_start=float("nan")), "$.components.vehicle.parameters.v_start"),
    (lambda d: d["signals"]["rail"]["time_s"].__setitem__(1, float("-inf")), "$.signals.rail.time_s[1]"),
    (lambda d: d["components"]["vehicle"]["parameters"].update(v_start=10**400), "$.components.vehicle.parameters.v_start"),
])
def test_non_finite_and_huge_numbers_in_the_file_name_their_json_path(edit, where, tmp_path, capsys):
    """Python's json writes and reads NaN and Infinity; the scenario must not."""
    doc = scenario_doc("paper2")
    edit(doc)
    line = refused(["validate", str(write_json(tmp_path, doc))], capsys)
    assert f": {where}: " in line, line


def test_a_recording_that_cannot_fit_in_memory_is_refused_before_running(tmp_path, capsys):
    """paper1 records every output every 0.02 s; a stop time of 1e7 s needs about
    1e7/0.02 = 5e8 rows of 130 doubles, half a terabyte."""
    out = tmp_path / "out"
    line = refused(["run", "paper1", "--stop", "1e7", "--out", str(out)], capsys)
    assert "$.recording.interval_s" in line and "GiB" in line
    assert not out.exists()


@pytest.mark.parametrize("edit, where, problem", [
    (lambda d: d.update(components=[1, 2]), "$.components", "is not of type 'object'"),
    (lambda d: d["components"].update(vehicle=42), "$.components.vehicle", "is not of type 'object'"),
    (lambda d: d.update(connections={"a": "b"}), "$.connections", "is not of type 'array'"),
    (lambda d: d["signals"]["rail"].update(values="0 1 2"), "$.signals.rail.values", "is not of type 'array'"),
    (lambda d: d["components"]["vehicle"].update(fmu="x" * 300 + ".fmu"), "$.components.vehicle.fmu",
     "File name too long"),                                   # over the file system's 255 bytes a name
    (lambda d: d["components"]["vehicle"].update(fmu="x" * 5000 + ".fmu"), "$.components.vehicle.fmu",
     "of 5004 characters"),                                   # over any path's 4096
    (lambda d: d.update(description=nest(500)), "$.description", f"nested more than {MAX_NESTING} levels"),
    (lambda d: d.update(plots=["14"]), "$.plots[0]", "is not of type 'integer'"),
    (lambda d: d["components"].update({"mötor": {"fmu": "MotorGroup"}}), "$.components", "does not match"),
])
def test_wrong_types_and_shapes_are_one_clean_error(edit, where, problem, tmp_path, capsys):
    doc = scenario_doc("paper2")
    edit(doc)
    line = refused(["validate", str(write_json(tmp_path, doc))], capsys)
    assert f": {where}" in line and problem in line, line


def nest(depth: int):
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


def test_files_that_are_not_json_text_are_refused(tmp_path, capsys):
    invalid_utf8 = tmp_path / "latin1.json"
    invalid_utf8.write_bytes('{"name": "caf\xe9"}'.encode("latin-1"))
    assert "not UTF-8 text" in refused(["validate", str(invalid_utf8)], capsys)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    assert "nested too deeply" in refused(["validate", str(deep)], capsys)
    assert "cannot be opened" in refused(["validate", str(tmp_path / ("y" * 5000))], capsys)


def test_plots_as_whole_floats_draw_and_an_empty_list_draws_nothing(tmp_path):
    doc = scenario_doc("paper2")
    doc["plots"] = [14.0]
    drawn = run(doc, out_dir=tmp_path / "one", stop_time_s=0.05)
    assert sorted(p.name for p in drawn.files if p.suffix == ".png") == ["fig14_wheel_vehicle_speed.png"]
    doc["plots"] = []
    none = run(doc, out_dir=tmp_path / "none", stop_time_s=0.05)
    assert none.complete and not list((tmp_path / "none").glob("*.png"))


# ---- declared ranges, integer widths, enumerations -----------------------------------

def declared(fmu: str, name: str) -> tuple[str, str]:
    """min and max of an FMU variable, read from the archive's modelDescription.xml."""
    with zipfile.ZipFile(fmu_path(fmu)) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    var = root.find(f"ModelVariables/ScalarVariable[@name='{name}']")
    typed = var[0]
    return typed.get("min"), typed.get("max")


@pytest.mark.parametrize("setting, where, problem", [
    ("supply.u_line=10000", "--set supply.u_line", "above the maximum {max}"),
    ("supply.C=-0.0188", "--set supply.C", "below the minimum {min}"),
    ("supply.C=NaN", "--set supply.C", "not a finite number"),
    ("controller.control_mode=4294967297", "--set controller.control_mode", "does not fit"),  # wrapped to 1 before
    ("controller.control_mode=3", "--set controller.control_mode", "above the maximum {max}"),
    ("controller.control_mode=1.5", "--set controller.control_mode", "type mismatch"),
    ("controller.control_mode=true", "--set controller.control_mode", "type mismatch"),
])
def test_values_outside_what_the_fmu_declares_are_refused_before_running(setting, where, problem, tmp_path, capsys):
    component, _, name = setting.partition("=")[0].partition(".")
    fmu = {"supply": "PowerSupply", "controller": "SlipController"}[component]
    low, high = declared(fmu, name)
    out = tmp_path / "out"
    line = refused(["run", "paper1", "--set", setting, "--out", str(out)], capsys)
    assert where in line and problem.format(min=f"{float(low or 0):g}", max=f"{float(high or 0):g}") in line, line
    assert not out.exists()


def test_signal_table_values_are_checked_against_every_target(tmp_path, capsys):
    """rail_condition declares 0 to 2 on both FMUs it feeds; a 5 in the table is refused."""
    assert declared("VehicleDynamics", "rail_condition") == ("0", "2")
    doc = scenario_doc("paper2")
    doc["signals"]["rail"]["values"][2] = 5
    line = refused(["validate", str(write_json(tmp_path, doc))], capsys)
    assert "$.signals.rail.values[2]" in line and "above the maximum 2" in line


def test_integer_widths_and_enumeration_items():
    """The FMI type fixes the integer range; an Enumeration accepts its items only."""
    def variable(fmi_type, enumeration=None, minimum=None, maximum=None):
        return Variable("c", "n", 0, "integer", fmi_type, "parameter", "fixed", "exact", None, "0", "",
                        minimum, maximum, enumeration)
    assert range_problem(variable("Integer"), 2**31 - 1) is None
    assert "does not fit" in range_problem(variable("Integer"), 2**31)
    assert "does not fit" in range_problem(variable("UInt8"), 256)
    assert "does not fit" in range_problem(variable("UInt32"), -1)
    assert range_problem(variable("Enumeration", (1, 2, 5)), 5) is None
    assert "not one of the values" in range_problem(variable("Enumeration", (1, 2, 5)), 3)


# ---- values the model refuses although its description allows them -------------------
# (checked before the run: each FMU is given the scenario's settings and signal values)

#: Eq 9 (Roeckl) below the switch radius: F_curve = Cr1/(R - Cr2) with Cr2 = 30 m; a
#: radius of 0 is straight track (docs/design.md, decision 6)
ROECKL_CR2_SMALL_M = 30.0
#: Table 1: alpha of Eq 19
TABLE1_ALPHA = 0.6


def curve_signal(**table) -> dict:
    return {"type": "time_table", "unit": "m", "interpolation": "step", "to": ["vehicle.curve_radius"], **table}


@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_curve_radius_inside_roeckls_pole_in_a_table_is_refused_before_running(command, tmp_path, capsys):
    """paper1 with a 10 m curve from t = 50 s: 10 m lies between 0 (straight) and Cr2
    (Eq 9), which VehicleDynamics refuses when it is set. The table's breakpoint is
    tried before the run, so the 50 s are not simulated to find it."""
    radius = 10.0
    assert 0 < radius <= ROECKL_CR2_SMALL_M
    doc = scenario_doc("paper1")
    doc["signals"]["curve"] = curve_signal(time_s=[0, 50, 60], values=[0, radius, 0])
    out = tmp_path / "out"
    extra = ["--out", str(out)] if command == "run" else []
    line = refused([command, str(write_json(tmp_path, doc))] + extra, capsys)
    assert ": $.signals.curve.values[1]: vehicle (VehicleDynamics.fmu)" in line, line
    assert f"curve_radius = {radius:g} m (at t = 50 s)" in line, line
    assert f"exceed Cr2 = {ROECKL_CR2_SMALL_M:g} m of Eq 9" in line, line  # the FMU's own message
    assert not out.exists()


@pytest.mark.parametrize("signal, where", [
    # from straight track, a linear table passes through every radius up to 60 m
    (curve_signal(interpolation="linear", time_s=[0, 145], values=[0, 60]), "$.signals.curve.values[0]"),
    (curve_signal(interpolation="linear", time_s=[0, 145], values=[60, 0]), "$.signals.curve.values[1]"),
    ({"type": "constant", "unit": "m", "value": 20.0, "to": ["vehicle.curve_radius"]}, "$.signals.curve.value"),
    ({"type": "track_table", "position": "vehicle.x", "unit": "m", "interpolation": "step",
      "position_m": [0, 100], "values": [0, 1e-300], "to": ["vehicle.curve_radius"]}, "$.signals.curve.values[1]"),
])
def test_every_radius_a_curve_signal_can_feed_is_tried_before_running(signal, where, tmp_path, capsys):
    doc = scenario_doc("paper1")
    doc["signals"]["curve"] = signal
    line = refused(["validate", str(write_json(tmp_path, doc))], capsys)
    assert f": {where}: vehicle (VehicleDynamics.fmu) refuses curve_radius" in line, line
    assert f"exceed Cr2 = {ROECKL_CR2_SMALL_M:g} m of Eq 9" in line, line
    if signal["type"] == "time_table":
        assert "linear segment" in line, line


def test_radii_the_model_accepts_pass_the_check(tmp_path):
    """Straight track and a linear table between radii above Cr2 (Eq 9) are fine."""
    doc = scenario_doc("paper1")
    doc["signals"]["curve"] = curve_signal(interpolation="linear", time_s=[0, 100, 145],
                                           values=[ROECKL_CR2_SMALL_M + 5, 60, 1000])
    validate(doc)


@pytest.mark.parametrize("component, fmu, name", [
    ("vehicle", "VehicleDynamics", "v_start"), ("vehicle", "VehicleDynamics", "omega_w_start"),
    ("motor_1", "MotorGroup", "i_a_start"), ("motor_1", "MotorGroup", "i_f_start"),
    ("supply", "PowerSupply", "v_dc_start"), ("supply", "PowerSupply", "i_line_start"),
])
def test_a_1e308_start_value_is_refused_by_its_declared_range(component, fmu, name, tmp_path, capsys):
    """Initial conditions declare finite physical bounds (docs/design.md, decision 27),
    so 1e308 is refused by the declared max, not by an overflow in the first steps."""
    low, high = (float(x) for x in declared(fmu, name))
    assert math.isfinite(low) and math.isfinite(high) and high < 1e308
    doc = scenario_doc("paper1")
    doc["components"][component]["parameters"] = {name: 1e308}
    out = tmp_path / "out"
    line = refused(["run", str(write_json(tmp_path, doc)), "--out", str(out)], capsys)
    assert f"$.components.{component}.parameters.{name}" in line and f"above the maximum {high:g}" in line, line
    assert not out.exists()


def test_a_parameter_that_overflows_at_initialization_is_refused_naming_it(tmp_path, capsys):
    """A body mass of 1e308 kg is inside its declared range (no physical upper bound
    is declared for a mass) and makes the weight m_stc*g overflow: VehicleDynamics
    refuses to leave initialization, and the check names the one parameter set."""
    doc = scenario_doc("paper1")
    doc["components"]["vehicle"]["parameters"] = {"mvb": 1e308}
    out = tmp_path / "out"
    line = refused(["run", str(write_json(tmp_path, doc)), "--out", str(out)], capsys)
    assert "$.components.vehicle.parameters.mvb: vehicle (VehicleDynamics.fmu)" in line, line
    assert "fmi2ExitInitializationMode returned Error" in line and "inf" in line, line
    assert not out.exists()


@pytest.mark.parametrize("given", ["file", "--set"])
def test_a_beta_breaking_eq19s_exponent_rule_is_refused_with_the_fmus_message(given, tmp_path, capsys):
    """Eq 19 needs 1 - 2 alpha + beta = 0: with Table 1's alpha, beta = 0.5 breaks it.
    Each value alone is in its declared range; SlipController refuses the pair when
    initialization ends."""
    beta = 0.5
    rule = 1 - 2 * TABLE1_ALPHA + beta
    assert abs(rule) > 1e-9
    doc = scenario_doc("paper2")
    args = ["run", str(write_json(tmp_path, doc)), "--out", str(tmp_path / "out")]
    if given == "file":
        doc["components"]["controller"]["parameters"]["beta"] = beta
        write_json(tmp_path, doc)
        where = "$.components.controller.parameters.beta"
    else:
        args += ["--set", f"controller.beta={beta}"]
        where = "--set controller.beta"
    line = refused(args, capsys)
    assert f": {where}: controller (SlipController.fmu)" in line, line
    assert (f"Eq 19 requires 1 - 2*alpha + beta = 0, but alpha = {TABLE1_ALPHA:g} and beta = {beta:g} "
            f"give {rule:g}") in line, line
    assert not (tmp_path / "out").exists()


# ---- FMUs that cannot be loaded ------------------------------------------------------

def broken_fmu(folder: Path, edit) -> Path:
    """A copy of the PowerSupply FMU with its members edited: edit(name, bytes) -> bytes."""
    target = folder / "PowerSupply.fmu"
    with zipfile.ZipFile(fmu_path("PowerSupply")) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, edit(item.filename, zin.read(item.filename)))
    return target


@pytest.mark.parametrize("case", ["truncated-binary", "foreign-binary", "guid-mismatch"])
def test_an_fmu_that_cannot_be_loaded_is_refused_by_validate_naming_the_component(case, tmp_path, capsys):
    def edit(name: str, data: bytes) -> bytes:
        if case == "truncated-binary" and name.endswith(".so"):
            return data[:4096]
        if case == "foreign-binary" and name.endswith(".so"):
            with zipfile.ZipFile(fmu_path("PowerSupply")) as z:   # the Windows DLL, or a Mach-O header
                dll = [n for n in z.namelist() if n.endswith(".dll")]
                return z.read(dll[0]) if dll else b"\xcf\xfa\xed\xfe" + bytes(4092)
        if case == "guid-mismatch" and name == "modelDescription.xml":
            root = etree.fromstring(data)
            root.set("guid", "{00000000-0000-0000-0000-000000000000}")
            return etree.tostring(root)
        return data
    fmu = broken_fmu(tmp_path, edit)
    doc = {"start_time_s": 0, "stop_time_s": 0.01, "components": {"supply": {"fmu": str(fmu)}}}
    line = refused(["validate", str(write_json(tmp_path, doc))], capsys)
    assert "$.components.supply.fmu" in line and "cannot be loaded" in line, line


# ---- output folders ------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["a-file", "under-a-file", "name-too-long"])
def test_an_unwritable_output_folder_is_refused_before_running(kind, tmp_path, capsys):
    """Tests run as root, for whom a read-only folder is writable: a path that is a
    file, lies under a file, or has a name longer than the file system allows (255
    bytes here) fails for everyone."""
    plain = tmp_path / "plain"
    plain.write_text("not a folder")
    out = {"a-file": plain, "under-a-file": plain / "results", "name-too-long": tmp_path / ("z" * 300)}[kind]
    started = time.perf_counter()
    line = refused(["run", "paper1", "--out", str(out)], capsys)
    assert "--out" in line and str(out) in line
    assert time.perf_counter() - started < 20  # refused before the 270 s scenario ran
    assert plain.read_text() == "not a folder"


def test_export_and_copy_into_an_unwritable_place_are_one_clean_error(tmp_path, capsys):
    plain = tmp_path / "plain"
    plain.write_text("not a folder")
    assert "cannot be written" in refused(["export-ssp", "paper2", str(plain / "paper2.ssp")], capsys)
    assert "--copy" in refused(["fmus", "--copy", str(plain / "fmus")], capsys)
    assert plain.read_text() == "not a folder"


def cli(*args: str, env: dict | None = None, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "orchestrator", *args], cwd=str(REPO), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, **(env or {})},
                            **kwargs)


def wait_for_progress(process: subprocess.Popen, timeout_s: float = 120) -> str:
    """Read stderr until the first progress line (the run is stepping)."""
    seen = ""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        seen += line
        if line.startswith("simulating:") or not line:
            return seen
    raise AssertionError("no progress line:\n" + seen)


@pytest.mark.slow
def test_results_go_to_a_fallback_folder_when_writing_fails_after_the_run(tmp_path):
    """The folder passed the check; while the run steps it is replaced by a file, so
    writing fails for real: the results are kept in a new folder, and said where."""
    out = tmp_path / "out"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    process = cli("run", "paper1", "--stop", "60", "--no-plots", "--out", str(out), env={"TMPDIR": str(tmp)})
    wait_for_progress(process)
    out.rmdir()
    out.write_text("in the way")
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 1, stderr
    assert "Traceback" not in stderr
    fallback = [p for p in tmp.iterdir() if p.name.startswith("traction-cosim-out-")]
    assert len(fallback) == 1, list(tmp.iterdir())
    assert f"the results are in {fallback[0]}" in stderr
    summary = json.loads((fallback[0] / "summary.json").read_text())
    assert summary["complete"] is True and summary["end_time_s"] == pytest.approx(60.0)


@pytest.mark.slow
@pytest.mark.parametrize("signal_number, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_run_keeps_its_data_and_removes_its_temporary_folders(signal_number, status, tmp_path):
    out = tmp_path / "out"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    process = cli("run", "paper1", "--out", str(out), "--no-plots", env={"TMPDIR": str(tmp)})
    wait_for_progress(process)
    process.send_signal(signal_number)
    stdout, stderr = process.communicate(timeout=120)
    name = signal.Signals(signal_number).name
    assert process.returncode == status, stderr
    assert "Traceback" not in stderr
    assert f"interrupted by {name} at t = " in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["interrupted_by_signal"] == signal_number
    reached = summary["end_time_s"]
    assert 0 < reached < 270
    assert f"interrupted by {name} at t = {reached:.6g} s" in (out / "INCOMPLETE").read_text()
    import pandas as pd
    table = pd.read_parquet(out / "results.INCOMPLETE.parquet")
    assert table.index[-1] == pytest.approx(reached) and len(table) > 10
    assert not (out / "results.parquet").exists()
    assert list(tmp.iterdir()) == []  # the FMUs' unpack folders are gone


@pytest.mark.slow
def test_a_reused_output_folder_holds_one_run(tmp_path, caplog):
    """paper2 then paper1 into one folder: paper2's figures go; a scenario the FMU
    refuses before the run (Eq 19's 1 - 2 alpha + beta = 0 violated) leaves the folder
    as it was; then a run that fails while running (its curve radius connected to the
    distance travelled, which passes through the refused 0 to 30 m of Eq 9 in its
    first step) leaves no complete results or figures of the earlier run under their
    normal names."""
    out = tmp_path / "out"
    first = run("paper2", out_dir=out, stop_time_s=0.5)
    assert any(p.name.startswith("fig14") for p in first.files)
    second = run("paper1", out_dir=out, stop_time_s=0.5)
    on_disk = {p.name for p in out.iterdir()}
    assert on_disk == {p.name for p in second.files}
    assert not any(name.startswith(("fig14", "fig15", "fig16", "fig17", "fig18")) for name in on_disk)

    with caplog.at_level(logging.DEBUG), pytest.raises(ScenarioError, match="Eq 19"):
        run("paper2", out_dir=out, stop_time_s=0.5, overrides=["controller.beta=0.5"])
    assert {p.name for p in out.iterdir()} == on_disk
    # the instance that failed to initialize is freed, not terminated
    assert not [r for r in caplog.records if "Terminate" in r.getMessage()], caplog.text

    doc = scenario_doc("paper2")
    doc["connections"].append("vehicle.x -> vehicle.curve_radius")
    failed = run(doc, out_dir=out, stop_time_s=0.5)
    assert not failed.complete and "vehicle" in failed.error and "curve_radius" in failed.error
    on_disk = {p.name for p in out.iterdir()}
    assert on_disk == {p.name for p in failed.files}
    assert "results.parquet" not in on_disk and not any(n.endswith(".png") and "INCOMPLETE" not in n for n in on_disk)


def test_a_run_removes_only_files_inside_its_folder_that_the_previous_run_listed(tmp_path):
    """A run.json naming files outside the folder, a sub-folder's file and a file the
    user put there: none of them is removed."""
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    victims = [tmp_path / "victim.txt", out / "sub" / "mine.txt", out / "notes.txt"]
    for victim in victims:
        victim.write_text("keep me")
    (out / "run.json").write_text(json.dumps({"files": ["../victim.txt", "sub/mine.txt", str(victims[0])]}))
    run("paper2", out_dir=out, stop_time_s=0.05, plots=False)
    assert all(victim.read_text() == "keep me" for victim in victims)


# ---- tiny steps ------------------------------------------------------------------------

def test_tiny_steps_warn_with_the_step_count_and_the_expected_time(tmp_path):
    """1 us steps over 60 s are 6e7 communication steps of 5 components, each one
    solver sub-step (every solver_step is longer than 1 us)."""
    from orchestrator.system import SECONDS_PER_COMPONENT_STEP, SECONDS_PER_SOLVER_STEP
    warnings = validate("paper1", step_s=1e-6, stop_time_s=60.0)
    slow = [w for w in warnings if w.startswith("a long run")]
    expected_min = 6e7 * 5 * (SECONDS_PER_COMPONENT_STEP + SECONDS_PER_SOLVER_STEP) / 60
    assert len(slow) == 1, warnings
    assert "6e+07 communication steps" in slow[0] and "3e+08 FMU solver sub-steps" in slow[0]
    assert f"about {expected_min:.3g} minutes" in slow[0]
    assert not [w for w in validate("paper1", stop_time_s=60.0) if w.startswith("a long run")]


def test_the_bar_shows_on_a_run_expected_to_take_seconds_even_with_few_steps(capsys):
    """100 steps expected to take 10 s (solver_step 1e-9 makes each step long)."""
    stepping = SimpleNamespace(n_steps=100, step_s=1e-3, start_s=0.0, k_done=0)
    chunks = []
    run_in_chunks(stepping, lambda s, k0, k1: chunks.append((k0, k1)), 100, True, expected_wall_s=10.0)
    assert "simulating" in capsys.readouterr().err
    assert chunks[0] == (0, 1) and len(chunks) == 100  # a step takes 0.1 s: one per chunk
