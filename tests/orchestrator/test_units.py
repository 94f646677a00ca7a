"""Parts of the orchestrator that need no FMU: scenario structure checks, signal
tables, Gauss-Seidel ordering, summary arithmetic, plotting helpers."""
from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from orchestrator.signals import table_function
from orchestrator.traction.figures import BURCKHARDT_TABLE1, burckhardt_mu, optimal_slip
from orchestrator.results import build_dataframe, write_results
from orchestrator.traction.columns import integrate, median
from orchestrator.traction.kpis import slip_statistics, time_to_standstill
from orchestrator.scenario import (DEFAULT_RECORDING_INTERVAL_S, ScenarioError, builtin_scenarios, check_schema,
                                   load_schema, parse_connection, parse_override, read_json, recording_decimation)
from orchestrator.system import gauss_seidel_order


# -- scenario structure ---------------------------------------------------------------

def minimal() -> dict:
    return {"start_time_s": 0, "stop_time_s": 1, "components": {"a": {"fmu": "PowerSupply"}}}


@pytest.mark.parametrize("mutate, json_path, words", [
    (lambda d: d.update(extra=1), "$.extra", "unknown key 'extra'"),
    (lambda d: d["components"]["a"].update(fmu_file="x"), "$.components.a.fmu_file", "unknown key"),
    (lambda d: d.update(algorithm={"method": "newton"}), "$.algorithm.method", "newton"),
    (lambda d: d.update(algorithm={"step_s": -1}), "$.algorithm.step_s", "-1"),
    (lambda d: d.update(connections=["a.x => b.y"]), "$.connections[0]", "does not match"),
    (lambda d: d.update(signals={"s": {"type": "time_table", "time_s": [0], "values": [1], "to": ["a.u"], "x": 1}}),
     "$.signals.s.x", "unknown key"),
    (lambda d: d.update(signals={"s": {"type": "wave", "to": ["a.u"]}}), "$.signals.s.type", "unknown signal type"),
    (lambda d: d.update(signals={"s": {"type": "constant", "to": ["a.u"]}}), "$.signals.s", "'value' is a required"),
    (lambda d: d.update(recording={"decimation": 0}), "$.recording.decimation", "minimum"),
    (lambda d: d.update(recording={"interval_s": 0}), "$.recording.interval_s", "less than or equal to the minimum"),
    (lambda d: d.update(recording={"interval_s": "0.02"}), "$.recording.interval_s", "is not of type 'number'"),
    (lambda d: d["components"]["a"].update(step_multiple=1.5), "$.components.a.step_multiple", "integer"),
    (lambda d: d.pop("stop_time_s"), "$", "'stop_time_s' is a required property"),
])
def test_schema_errors_name_the_json_path(mutate, json_path, words):
    doc = minimal()
    mutate(doc)
    with pytest.raises(ScenarioError) as info:
        check_schema(doc, "s.json")
    assert info.value.json_path == json_path, str(info.value)
    assert words in info.value.problem, str(info.value)
    assert str(info.value).startswith("s.json: ")


def test_bad_json_names_line(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"start_time_s": 0,\n "stop_time_s": }')
    with pytest.raises(ScenarioError) as info:
        read_json(p)
    assert "line 2" in str(info.value) and str(p) in str(info.value)


def test_builtin_scenarios_match_the_schema():
    names = builtin_scenarios()
    assert {"paper1", "realistic1", "paper2"} <= set(names)
    for name, path in names.items():
        check_schema(read_json(path), path)


@pytest.mark.parametrize("step_s", [1e-3, 5e-4, 1e-4, 2e-5])
def test_the_default_recording_interval_does_not_shrink_with_the_step(step_s):
    """No recording settings: rows every DEFAULT_RECORDING_INTERVAL_S whatever the step,
    so a ten times finer step records as many rows, not ten times as many."""
    decimation = recording_decimation({}, step_s, "s.json")
    assert decimation * step_s == pytest.approx(DEFAULT_RECORDING_INTERVAL_S, rel=1e-9)
    assert recording_decimation({"interval_s": 0.1}, step_s, "s.json") * step_s == pytest.approx(0.1, rel=1e-9)


def test_a_step_longer_than_the_default_interval_records_every_step():
    assert recording_decimation({}, 0.05, "s.json") == 1
    assert recording_decimation({}, 0.03, "s.json") == 1   # 0.02 s is nearer one step than two


def test_decimation_counts_steps_as_before():
    assert recording_decimation({"decimation": 7}, 1e-4, "s.json") == 7


@pytest.mark.parametrize("rec, step_s, json_path, words", [
    ({"interval_s": 0.0015}, 1e-3, "$.recording.interval_s", "0.0015 s is not a whole multiple of the step 0.001 s"),
    ({"interval_s": 5e-4}, 1e-3, "$.recording.interval_s", "not a whole multiple"),   # shorter than a step
    ({"interval_s": 0.02, "decimation": 20}, 1e-3, "$.recording.decimation", "not both"),
])
def test_a_recording_interval_off_the_step_grid_names_its_json_path(rec, step_s, json_path, words):
    with pytest.raises(ScenarioError) as info:
        recording_decimation(rec, step_s, "s.json")
    assert info.value.json_path == json_path and words in info.value.problem, str(info.value)


def test_the_shipped_scenarios_record_on_a_time_interval():
    """A finer --step must not multiply their rows: each gives interval_s, none a
    decimation."""
    for name, path in builtin_scenarios().items():
        rec = read_json(path).get("recording", {})
        assert "decimation" not in rec, name


def test_schema_is_valid_json_schema():
    import jsonschema
    jsonschema.Draft202012Validator.check_schema(load_schema())


def test_parse_connection_and_override():
    src, dst = parse_connection(" supply.v_dc ->motor_1.v_dc ", "f", "$.c[0]")
    assert (str(src), str(dst)) == ("supply.v_dc", "motor_1.v_dc")
    with pytest.raises(ScenarioError):
        parse_connection("supply.v_dc motor_1.v_dc", "f", "$.c[0]")
    assert parse_override("motor_1.Rq=0.1128") == ("motor_1", "Rq", 0.1128)
    assert parse_override("vehicle.adhesion=per_unit") == ("vehicle", "adhesion", "per_unit")
    assert parse_override("ps.receptive_line=false") == ("ps", "receptive_line", False)
    with pytest.raises(ValueError):
        parse_override("nodot=1")


# -- signal tables --------------------------------------------------------------------

def test_linear_table_interpolates_and_holds_outside():
    f = table_function([0.0, 10.0, 20.0], [0.0, 5.0, 5.0], "linear")
    assert f(-1.0) == 0.0
    assert f(5.0) == pytest.approx(2.5)
    assert f(10.0) == pytest.approx(5.0)
    assert f(15.0) == pytest.approx(5.0)
    assert f(99.0) == 5.0


def test_step_table_holds_value_from_its_time():
    f = table_function([0.0, 10.0, 20.0], [0, 1, 2], "step")
    assert [f(t) for t in (-1, 0, 9.999, 10, 15, 20, 30)] == [0, 0, 0, 1, 1, 2, 2]


def test_linear_table_with_a_jump():
    f = table_function([0.0, 1.0, 1.0, 2.0], [0.0, 1.0, 3.0, 3.0], "linear")
    assert f(0.5) == pytest.approx(0.5)
    assert f(1.0) == pytest.approx(3.0)
    assert f(1.5) == pytest.approx(3.0)


# -- ordering -----------------------------------------------------------------------------

def test_order_follows_feedthrough_chain():
    # c needs b's output directly, b needs a's: a, b, c whatever the declaration order
    order, warnings = gauss_seidel_order(["c", "b", "a"], [("a", "b", True), ("b", "c", True)])
    assert order == ["a", "b", "c"] and warnings == []


def test_order_breaks_a_loop_of_state_outputs_without_warning():
    # a -> b -> a, neither input feeds through: a loop of integrators, no algebraic loop
    order, warnings = gauss_seidel_order(["a", "b"], [("a", "b", False), ("b", "a", False)])
    assert sorted(order) == ["a", "b"] and warnings == []


def test_order_respects_feedthrough_inside_a_loop():
    # loop a -> b -> c -> a; only c's input from b feeds through: b before c
    order, warnings = gauss_seidel_order(["c", "a", "b"], [("a", "b", False), ("b", "c", True), ("c", "a", False)])
    assert order.index("b") < order.index("c") and warnings == []


def test_order_warns_on_algebraic_loop():
    order, warnings = gauss_seidel_order(["a", "b"], [("a", "b", True), ("b", "a", True)])
    assert sorted(order) == ["a", "b"]
    assert warnings and "algebraic loop" in warnings[0]


def test_order_traction_system_shape():
    # supply (v_dc state) -> motors (i_dc = duty*i_a, feedthrough from v_dc) -> supply (state)
    names = ["controller", "supply", "motor_1", "vehicle"]
    edges = [("supply", "motor_1", True), ("motor_1", "supply", False), ("motor_1", "vehicle", False),
             ("vehicle", "motor_1", False), ("vehicle", "controller", True), ("controller", "motor_1", False)]
    order, warnings = gauss_seidel_order(names, edges)
    assert order.index("supply") < order.index("motor_1")
    assert order.index("vehicle") < order.index("controller")
    assert warnings == []


# -- summary arithmetic ---------------------------------------------------------------------

def test_trapezoid_integral_exact_for_linear():
    t = np.linspace(0.0, 2.0, 11)
    assert integrate(t, 3.0 * t) == pytest.approx(6.0)


@pytest.mark.parametrize("n", [1, 2, 7, 10, 3001])
def test_median_is_numpys(n):
    """The summary's median (lambda_opt per rail condition) is np.median's number, for
    odd and even lengths, bit for bit."""
    y = np.random.default_rng(n).normal(size=n) * 1e3
    assert median(y) == float(np.median(y))
    assert median(np.full(n, 1.18)) == 1.18


def test_time_to_standstill():
    t = np.linspace(0, 10, 101)
    v = np.where(t < 5, t, np.maximum(0.0, 10 - 2 * (t - 5) * 1.0 - 5))  # up to 5, then down to 0 at 7.5
    assert time_to_standstill(t, v) == pytest.approx(7.5, abs=0.11)
    assert time_to_standstill(t, np.zeros_like(t)) is None
    assert time_to_standstill(t, t) is None  # never stops


def test_slip_statistics_per_condition():
    t = np.arange(0.0, 30.0, 0.5)
    cond = np.where(t < 10, 0, np.where(t < 20, 1, 2))
    slip = 0.1 * (cond + 1)
    columns = {"veh.slip": slip, "veh.mu": 0.2 - 0.05 * cond, "veh.rail_condition": cond,
               "ctl.lambda_opt": 1.18 + 0 * t}
    s = slip_statistics(t, columns, "veh", "ctl")
    assert list(s) == ["dry", "wet", "low"]
    assert s["wet"]["slip_mean"] == pytest.approx(0.2)
    assert s["low"]["mu_end"] == pytest.approx(0.1)
    assert s["dry"]["duration_s"] == pytest.approx(10.0)
    assert s["dry"]["lambda_opt"] == pytest.approx(1.18)


#: a two-row table: the times and one column
TWO_ROWS = (np.array([0.0, 0.1]), {"a.x": np.array([1.0, 2.0])})


def test_incomplete_results_are_marked(tmp_path):
    write_results(tmp_path, *TWO_ROWS, {"complete": True}, csv=True)
    assert (tmp_path / "results.csv").is_file() and (tmp_path / "results.parquet").is_file()
    files = write_results(tmp_path, *TWO_ROWS, {"complete": False, "error": "vehicle: v at t = 0.1 s: value is nan"},
                          csv=True)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["INCOMPLETE", "results.INCOMPLETE.csv", "results.INCOMPLETE.parquet", "summary.json"]
    assert json.loads((tmp_path / "summary.json").read_text())["complete"] is False
    assert "value is nan" in (tmp_path / "INCOMPLETE").read_text()
    assert len(files) == 4


def test_the_csv_is_written_only_when_asked(tmp_path):
    files = write_results(tmp_path, *TWO_ROWS, {"complete": True})
    assert sorted(p.name for p in files) == ["results.parquet", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.parquet", "summary.json"]


def test_parquet_and_csv_read_back_to_the_same_table(tmp_path):
    """Every double, boolean and integer as written (int32 as the master records the
    FMUs' integers and booleans), time first in the CSV, the Parquet file read back by
    pandas as the Result's DataFrame (indexed by time_s, each dtype kept, written by
    pyarrow as it writes that DataFrame); a NaN stays a NaN (a null, an empty CSV field)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(7)
    t = np.arange(50) * 0.02
    recorded = np.column_stack([np.cumsum(rng.normal(size=50)), np.arange(50) % 7])  # a column is a strided view
    columns = {"a.x": rng.normal(size=50) * 10.0 ** rng.integers(-300, 300, size=50), "a.y": recorded[:, 0],
               "b.on": np.arange(50) % 3 == 0, "b.n": np.arange(50, dtype=np.int64) - 25,
               "b.k": (np.arange(50) % 5).astype(np.int32)}
    recorded[3, 0] = np.nan
    write_results(tmp_path, t, columns, {"complete": True}, csv=True)
    df = build_dataframe(t, columns)
    assert np.isnan(df["a.y"].iloc[3]) and df["b.k"].dtype == np.int32
    parquet = pd.read_parquet(tmp_path / "results.parquet")
    pd.testing.assert_frame_equal(parquet, df, check_exact=True)
    written = pq.read_table(tmp_path / "results.parquet")
    as_pyarrow_writes_it = pa.Table.from_pandas(df, preserve_index=True)
    assert written.schema.remove_metadata() == as_pyarrow_writes_it.schema.remove_metadata()
    assert written.column("a.y").null_count == 1
    assert written.replace_schema_metadata(None).equals(as_pyarrow_writes_it.replace_schema_metadata(None))
    assert (tmp_path / "results.csv").read_text().splitlines()[0].replace('"', "") == "time_s,a.x,a.y,b.on,b.n,b.k"
    assert (tmp_path / "results.csv").read_text().splitlines()[4].split(",")[2] == ""  # the NaN of a.y at row 3
    csv = pd.read_csv(tmp_path / "results.csv", index_col="time_s", dtype={"b.k": np.int32})
    pd.testing.assert_frame_equal(csv, df, check_exact=True)


def test_summary_json_has_no_nan(tmp_path):
    write_results(tmp_path, np.array([0.0]), {"a.x": np.array([1.0])},
                  {"complete": True, "value": float("nan"), "nested": {"v": np.float64(np.inf)}})
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["value"] is None and s["nested"]["v"] is None


# -- Burckhardt helpers (Eq 12, Eq 20) ------------------------------------------------------

def test_optimal_slip_is_the_maximum_of_eq12():
    for a in BURCKHARDT_TABLE1.values():
        lam_star = optimal_slip(*a)
        lam = np.linspace(0.01, 3.0, 30001)
        assert lam[np.argmax(burckhardt_mu(lam, *a))] == pytest.approx(lam_star, abs=2e-4)
    # docs/design.md, decision 4: lambda* about 1.18 for all three conditions
    assert optimal_slip(*BURCKHARDT_TABLE1["dry"]) == pytest.approx(1.18, abs=0.01)
    a1, a2, a3 = BURCKHARDT_TABLE1["dry"]
    assert burckhardt_mu(np.array([-0.5]), *a)[0] < 0
    assert math.isclose(float(burckhardt_mu(np.array([50.0]), a1, a2, a3)[0]), 0.0)


def test_algebraic_loops_are_found_per_variable():
    """A component-level cycle is not a loop unless the feedthrough chains close at the
    level of variables (paper 1: controller.torque_max -> torque_ref -> motor -> i_dc,
    while motor.torque_max does not depend on torque_ref)."""
    from types import SimpleNamespace as NS

    from orchestrator.system import algebraic_loops

    def conn(a, b):
        return NS(source=NS(ref=a), target=NS(ref=b))

    comps = {
        "ctrl": NS(name="ctrl", feedthrough={"torque_ref": {"torque_max"}}),
        "motor": NS(name="motor", feedthrough={"i_dc": {"torque_ref"}, "torque_max": set()}),
    }
    conns = [conn("ctrl.torque_ref", "motor.torque_ref"), conn("motor.torque_max", "ctrl.torque_max")]
    assert algebraic_loops(comps, conns) == []
    comps["motor"].feedthrough["torque_max"] = {"torque_ref"}
    loops = algebraic_loops(comps, conns)
    assert len(loops) == 1
    assert set(loops[0]) == {"ctrl.torque_max", "ctrl.torque_ref", "motor.torque_ref", "motor.torque_max"}


@pytest.mark.slow
def test_fmu_logging_after_a_run_does_not_crash_the_process():
    """fmpy's C logger proxy keeps one process-wide pointer to the Python callback:
    an FMU logging through fmpy after a run (here: a rejected parameter relation)
    must reach a live callback, not a freed one (that was a segfault)."""
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    code = textwrap.dedent('''
        import gc, fmpy, orchestrator
        from fmpy.fmi1 import FMICallException
        from orchestrator.fmus import fmu_path
        r = orchestrator.run("paper2", stop_time_s=0.05)
        del r; gc.collect()
        try:
            fmpy.simulate_fmu(str(fmu_path("SlipController")), stop_time=0.1, start_values={"alpha": 0.7})
        except FMICallException as e:
            print("raised", e)
    ''')
    repo = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"process died ({r.returncode}): {r.stderr[-1500:]}"
    assert "raised fmi2ExitInitializationMode failed" in r.stdout
