"""Checks before anything runs: each bad scenario gives one clear error naming the file,
the JSON path and the problem, and writes nothing. Uses the built-in PowerSupply FMU
(two instances of it are enough to build every wrong connection)."""
from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import orchestrator
from orchestrator import ScenarioError, fmu_path
from orchestrator.cli import main as cli_main


def two_supplies() -> dict:
    """A valid scenario: supply_b's line voltage is supply_a's capacitor voltage."""
    return {
        "start_time_s": 0.0,
        "stop_time_s": 0.01,
        "components": {
            "supply_a": {"fmu": "PowerSupply"},
            "supply_b": {"fmu": "PowerSupply", "parameters": {"R1": 0.2}},
        },
        "connections": ["supply_a.v_dc -> supply_b.u_line"],
        "signals": {
            "line": {"type": "constant", "value": 750.0, "unit": "V", "to": ["supply_a.u_line"]},
            "load": {"type": "constant", "value": 10.0, "to": ["supply_a.i_load_1", "supply_a.i_load_2",
                                                               "supply_b.i_load_1", "supply_b.i_load_2"]},
        },
        "algorithm": {"step_s": 0.001},
        "recording": {"interval_s": 0.001},  # every step: the charge balance integrates over the 1 ms rows
    }


def write(tmp_path: Path, doc: dict, name: str = "scenario.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def expect_error(tmp_path: Path, doc: dict, json_path: str, *words: str) -> ScenarioError:
    """run() must raise ScenarioError naming file, JSON path and problem, writing nothing."""
    path = write(tmp_path, doc)
    out = tmp_path / "out"
    with pytest.raises(ScenarioError) as info:
        orchestrator.run(path, out_dir=out)
    err = info.value
    assert err.file == str(path)
    assert err.json_path == json_path, str(err)
    text = str(err)
    assert str(path) in text and json_path in text
    for w in words:
        assert w in text, text
    assert not out.exists(), "a failed check must not write any output"
    return err


#: Table 1: filter capacitor C [F], line inductance L1 [H]
C_FILTER, L1 = 18.8e-3, 1e-3


def test_valid_scenario_runs(tmp_path):
    """The valid scenario runs with its parameters applied and the connection fed:
    supply_b's line resistance is its R1 = 0.2 Ohm (supply_a keeps Table 1's 0.1 Ohm);
    the stored energies are C v_dc^2/2 and L1 i_line^2/2; the charge into each filter
    capacitor, C (v_dc(t) - v_dc(0)), is the integral of i_line minus the 2 x 10 A load
    (Eq 17; trapezoid over the 1 ms rows, measured within 3.5e-3, tolerance 1e-2), and
    supply_b, fed by a capacitor whose voltage falls, loses more charge than supply_a."""
    result = orchestrator.run(write(tmp_path, two_supplies()), out_dir=tmp_path / "out")
    assert result.complete
    assert (tmp_path / "out" / "results.parquet").is_file()
    assert result.warnings == []
    d = result.data
    t = d.index.to_numpy()
    assert t == pytest.approx([0.001 * k for k in range(11)], abs=1e-12)
    charge = {}
    for name, r1 in (("supply_a", 0.1), ("supply_b", 0.2)):
        v_dc, i_line = d[f"{name}.v_dc"].to_numpy(), d[f"{name}.i_line"].to_numpy()
        assert d[f"{name}.r_line"].to_numpy() == pytest.approx(r1, rel=1e-12)
        assert d[f"{name}.e_capacitor"].to_numpy() == pytest.approx(0.5 * C_FILTER * v_dc ** 2, rel=1e-12)
        assert d[f"{name}.e_inductor"].to_numpy() == pytest.approx(0.5 * L1 * i_line ** 2, rel=1e-12, abs=1e-12)
        charge[name] = C_FILTER * (v_dc[-1] - v_dc[0])
        assert charge[name] == pytest.approx(np.trapezoid(i_line - 20.0, t), rel=1e-2), name
    assert charge["supply_b"] < charge["supply_a"] < 0.0


def test_unknown_top_level_key(tmp_path):
    doc = two_supplies()
    doc["stop_tme_s"] = 3
    expect_error(tmp_path, doc, "$.stop_tme_s", "unknown key")


def test_unknown_component_key(tmp_path):
    doc = two_supplies()
    doc["components"]["supply_b"]["paramters"] = {"R1": 0.2}
    expect_error(tmp_path, doc, "$.components.supply_b.paramters", "unknown key")


def test_unknown_signal_key(tmp_path):
    doc = two_supplies()
    doc["signals"]["line"]["interp"] = "step"
    expect_error(tmp_path, doc, "$.signals.line.interp", "unknown key")


def test_missing_fmu_file(tmp_path):
    doc = two_supplies()
    doc["components"]["supply_b"]["fmu"] = "vendor/NoSuch.fmu"
    expect_error(tmp_path, doc, "$.components.supply_b.fmu", "NoSuch.fmu", "not found")


def test_unknown_variable_in_connection(tmp_path):
    doc = two_supplies()
    doc["connections"] = ["supply_a.v_dcc -> supply_b.u_line"]
    expect_error(tmp_path, doc, "$.connections[0]", "no variable 'v_dcc'")


def test_unknown_component_in_connection(tmp_path):
    doc = two_supplies()
    doc["connections"] = ["supply_c.v_dc -> supply_b.u_line"]
    expect_error(tmp_path, doc, "$.connections[0]", "unknown component 'supply_c'")


def test_unknown_parameter(tmp_path):
    doc = two_supplies()
    doc["components"]["supply_b"]["parameters"] = {"R99": 1.0}
    expect_error(tmp_path, doc, "$.components.supply_b.parameters.R99", "no variable 'R99'")


def test_start_value_given_as_parameter(tmp_path):
    doc = two_supplies()
    doc["components"]["supply_b"]["parameters"] = {"e_line": 0.0}
    expect_error(tmp_path, doc, "$.components.supply_b.parameters.e_line", "not a parameter", "start_values")


def test_calculated_state_cannot_be_given_a_start_value(tmp_path):
    """v_dc starts at the parameter v_dc_start (initial="calculated"): setting it is refused."""
    doc = two_supplies()
    doc["components"]["supply_b"]["start_values"] = {"v_dc": 0.0}
    expect_error(tmp_path, doc, "$.components.supply_b.start_values.v_dc", "cannot be set", "initial calculated")


def test_unknown_variable_in_signal_target(tmp_path):
    doc = two_supplies()
    doc["signals"]["load"]["to"][1] = "supply_a.i_load_3"
    expect_error(tmp_path, doc, "$.signals.load.to[1]", "no variable 'i_load_3'")


def test_unknown_recorded_variable(tmp_path):
    doc = two_supplies()
    doc["recording"] = {"variables": ["supply_a.v_dc", "supply_b.nothing"]}
    expect_error(tmp_path, doc, "$.recording.variables[1]", "no variable 'nothing'")


def test_output_to_output(tmp_path):
    doc = two_supplies()
    doc["connections"].append("supply_a.i_line -> supply_b.i_line")
    expect_error(tmp_path, doc, "$.connections[1]", "connects two outputs")


def test_input_to_input(tmp_path):
    doc = two_supplies()
    doc["connections"].append("supply_a.i_load_1 -> supply_b.i_load_1")
    expect_error(tmp_path, doc, "$.connections[1]", "connects two inputs")


def test_input_fed_twice_by_connections(tmp_path):
    doc = two_supplies()
    doc["connections"].append("supply_b.v_dc -> supply_b.u_line")
    expect_error(tmp_path, doc, "$.connections[1]", "supply_b.u_line", "fed twice")


def test_input_fed_by_connection_and_signal(tmp_path):
    doc = two_supplies()
    doc["signals"]["line"]["to"].append("supply_b.u_line")
    expect_error(tmp_path, doc, "$.signals.line.to[1]", "supply_b.u_line", "fed twice", "$.connections[0]")


def test_type_mismatch_in_connection(tmp_path):
    doc = two_supplies()
    doc["connections"].append("supply_a.contactor_closed -> supply_b.i_load_1")
    doc["signals"]["load"]["to"].remove("supply_b.i_load_1")
    expect_error(tmp_path, doc, "$.connections[1]", "type mismatch", "Boolean", "Real")


def test_type_mismatch_in_parameter_value(tmp_path):
    doc = two_supplies()
    doc["components"]["supply_b"]["parameters"] = {"R1": "small"}
    expect_error(tmp_path, doc, "$.components.supply_b.parameters.R1", "type mismatch")


def test_unit_mismatch_in_connection(tmp_path):
    doc = two_supplies()
    doc["connections"].append("supply_a.i_line -> supply_b.i_load_1")
    doc["connections"][0] = "supply_a.i_line -> supply_b.u_line"
    doc["signals"]["load"]["to"].remove("supply_b.i_load_1")
    expect_error(tmp_path, doc, "$.connections[0]", "unit mismatch", "'A'", "'V'")


def test_unit_mismatch_of_signal(tmp_path):
    doc = two_supplies()
    doc["signals"]["line"]["unit"] = "kV"
    expect_error(tmp_path, doc, "$.signals.line.to[0]", "unit mismatch", "'kV'", "'V'")


def _rewrite_fmu(src: Path, dst: Path, edit_xml=None, drop_binaries=False) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if drop_binaries and item.filename.startswith("binaries/"):
                continue
            if item.filename == "modelDescription.xml" and edit_xml:
                data = edit_xml(data.decode()).encode()
            zout.writestr(item, data)
    return dst


def test_fmu_not_fmi2_or_3(tmp_path):
    _rewrite_fmu(fmu_path("PowerSupply"), tmp_path / "Old.fmu",
                 edit_xml=lambda x: x.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))
    doc = two_supplies()
    doc["components"]["supply_b"]["fmu"] = "Old.fmu"
    expect_error(tmp_path, doc, "$.components.supply_b.fmu", "FMI 1.0", "2.0 and 3.0")


def test_fmu_without_usable_interface(tmp_path):
    _rewrite_fmu(fmu_path("PowerSupply"), tmp_path / "NoBinary.fmu", drop_binaries=True)
    doc = two_supplies()
    doc["components"]["supply_b"]["fmu"] = "NoBinary.fmu"
    expect_error(tmp_path, doc, "$.components.supply_b.fmu", "no interface the master can drive")


def test_not_an_fmu(tmp_path):
    (tmp_path / "junk.fmu").write_text("not a zip")
    doc = two_supplies()
    doc["components"]["supply_b"]["fmu"] = "junk.fmu"
    expect_error(tmp_path, doc, "$.components.supply_b.fmu", "not a readable FMU")


def test_type_mismatch_in_start_value(tmp_path):
    doc = two_supplies()
    doc["components"]["supply_a"]["start_values"] = {"e_line": "full"}
    expect_error(tmp_path, doc, "$.components.supply_a.start_values.e_line", "type mismatch")


def test_unconnected_inputs_are_a_warning(tmp_path, caplog):
    doc = two_supplies()
    doc["signals"]["load"]["to"] = ["supply_a.i_load_1", "supply_b.i_load_1"]
    warnings = orchestrator.validate(write(tmp_path, doc))
    assert len(warnings) == 1
    assert "unconnected inputs" in warnings[0]
    assert "supply_a.i_load_2" in warnings[0] and "supply_b.i_load_2" in warnings[0]
    assert "unconnected inputs" in caplog.text
    # the contract's optional inputs (a supply network's Thevenin equivalent) are no mistake
    assert "r_source" not in warnings[0] and "i_line_min" not in warnings[0]


def test_bad_override_names_the_option(tmp_path):
    path = write(tmp_path, two_supplies())
    with pytest.raises(ScenarioError) as info:
        orchestrator.run(path, out_dir=tmp_path / "out", overrides=["supply_b.R77=1"])
    assert "--set supply_b.R77" in str(info.value)
    assert not (tmp_path / "out").exists()


def test_cli_validate_exit_codes(tmp_path, capsys):
    good = write(tmp_path, two_supplies(), "good.json")
    assert cli_main(["validate", str(good)]) == 0
    doc = two_supplies()
    doc["connections"].append("supply_a.i_line -> supply_b.i_line")
    bad = write(tmp_path, doc, "bad.json")
    assert cli_main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "$.connections[1]" in err and "connects two outputs" in err


def test_cli_run_bad_scenario_writes_nothing(tmp_path, capsys):
    doc = two_supplies()
    doc["components"]["supply_b"]["fmu"] = "missing.fmu"
    bad = write(tmp_path, doc, "bad.json")
    out = tmp_path / "out"
    assert cli_main(["run", str(bad), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_copied_fmu_swaps_in(tmp_path):
    """A component pointing to another .fmu file (a copy) runs unchanged."""
    shutil.copy(fmu_path("PowerSupply"), tmp_path / "VendorSupply.fmu")
    base = orchestrator.run(write(tmp_path, two_supplies(), "a.json"))
    doc = two_supplies()
    doc["components"]["supply_b"]["fmu"] = "VendorSupply.fmu"
    swapped = orchestrator.run(write(tmp_path, doc, "b.json"))
    assert swapped.complete
    assert swapped.data.equals(base.data)
