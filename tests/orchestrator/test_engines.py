"""The native engine (the compiled stepping kernel, orchestrator.native) against the
reference Python engine: the same system stepped by both gives identical results, bit
for bit, for every shipped scenario under Jacobi and Gauss-Seidel, for the FMI 3.0
builds of the FMUs, for multi-rate stepping (with a truncated last step), and when a
run stops (an FMU error, a NaN), where both name the same component, call and time
and keep the same rows."""
from __future__ import annotations

import copy
import ctypes
import json
import logging

import numpy as np
import pytest

import orchestrator
from orchestrator import fmu_path, native
from orchestrator.api import prepare
from orchestrator.master import Master
from orchestrator.results import RunData
from orchestrator.scenario import builtin_scenarios
from orchestrator.stepping import python_steps

ALGORITHMS = ("jacobi", "gauss-seidel")


def scenario_doc(name: str) -> dict:
    return json.loads(builtin_scenarios()[name].read_text())


def run_engine(scenario, engine: str, **options) -> RunData:
    """One run of a scenario (name or document) on one engine."""
    system = prepare(copy.deepcopy(scenario) if isinstance(scenario, dict) else scenario, **options)
    return Master(system).run(engine=engine)


def run_both(scenario, **options) -> tuple[RunData, RunData]:
    python = run_engine(scenario, "python", **options)
    compiled = run_engine(scenario, "native", **options)
    assert python.engine == "python"
    assert compiled.engine == "native", "the native engine fell back to Python"
    return python, compiled


def assert_identical(python: RunData, compiled: RunData) -> None:
    """Same steps, same rows, and every recorded column the same bytes (so -0.0 vs 0.0
    or a last-bit difference fails too)."""
    assert compiled.complete == python.complete
    assert compiled.error == python.error
    assert compiled.steps_done == python.steps_done
    assert compiled.time_s.tobytes() == python.time_s.tobytes()
    assert list(compiled.columns) == list(python.columns)
    for name, column in python.columns.items():
        other = compiled.columns[name]
        assert other.dtype == column.dtype, name
        assert np.array_equal(other, column), f"{name}: first difference at row {np.flatnonzero(other != column)[:1]}"
        assert other.tobytes() == column.tobytes(), name


# -- the shipped scenarios, both algorithms: their opening seconds, and in full ------------

#: Each shipped scenario's opening seconds hold what its kernel path has to agree on:
#: the pre-charge and the contactor closing after about 1 s with the drive starting
#: (paper1, realistic1), the dry-to-wet rail change at 10 s (paper2), the slip
#: controller's dry-to-wet change at 5 s (realistic2). The full-length runs below are
#: the slow tier.
OPENING_S = {"paper1": 4.0, "paper2": 11.0, "realistic1": 4.0, "realistic2": 6.0}


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("scenario", sorted(OPENING_S))
def test_shipped_scenario_opening_identical_on_both_engines(scenario, algorithm):
    stop = OPENING_S[scenario]
    python, compiled = run_both(scenario, algorithm=algorithm, stop_time_s=stop)
    assert python.complete, python.error
    assert python.steps_done == prepare(scenario, stop_time_s=stop).scenario.n_steps
    assert_identical(python, compiled)


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("scenario", ["paper1", "paper2", "realistic1"])
def test_shipped_scenario_identical_on_both_engines(scenario, algorithm):
    python, compiled = run_both(scenario, algorithm=algorithm)
    assert python.complete, python.error
    assert python.steps_done == prepare(scenario).scenario.n_steps
    assert_identical(python, compiled)


# -- FMI 3.0 ------------------------------------------------------------------------------

def fmi3_paper1(stop_time_s: float) -> dict:
    """Paper scenario 1 with every component's FMI 3.0 build, recording a few
    variables that are not outputs (read only on record steps)."""
    doc = scenario_doc("paper1")
    for comp in doc["components"].values():
        comp["fmu"] = str(fmu_path(comp["fmu"], fmi_version=3))
    doc["stop_time_s"] = stop_time_s
    doc["recording"] = {"variables": ["vehicle.v", "vehicle.slip", "vehicle.der_v", "vehicle.n",
                                      "supply.contactor_closed", "supply.v_dc", "motor_1.i_a",
                                      "motor_1.braking", "motor_1.reversal_phase", "motor_2.x_current",
                                      "controller.torque_ref", "controller.holding"],
                        "decimation": 7}
    return doc


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_fmi3_builds_identical_on_both_engines(algorithm):
    python, compiled = run_both(fmi3_paper1(20.0), algorithm=algorithm)
    assert python.complete, python.error
    # Boolean, Integer and extra (non-output) columns took part
    assert {"supply.contactor_closed", "motor_1.reversal_phase", "vehicle.der_v", "vehicle.n"} <= set(python.columns)
    assert python.columns["supply.contactor_closed"].max() == 1  # the contactor closed during the run
    assert_identical(python, compiled)


# -- multi-rate -------------------------------------------------------------------------

def multi_rate_paper1() -> dict:
    """Motors every 2, controller every 5 base steps, over 10003 steps: the last step
    of each is shorter than its multiple, and the last row is off the decimation grid."""
    doc = scenario_doc("paper1")
    doc["components"]["motor_1"]["step_multiple"] = 2
    doc["components"]["motor_2"]["step_multiple"] = 2
    doc["components"]["controller"]["step_multiple"] = 5
    doc["stop_time_s"] = 10.003
    doc["recording"] = {"variables": "outputs", "decimation": 20}
    return doc


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_multi_rate_identical_on_both_engines(algorithm):
    doc = multi_rate_paper1()
    python, compiled = run_both(doc, algorithm=algorithm)
    assert python.complete, python.error
    assert python.steps_done == 10003 and python.time_s[-1] == pytest.approx(10.003)
    assert_identical(python, compiled)


# -- a run that stops inside a chunk ------------------------------------------------------

def coasting(signals: dict, fmi_version: int = 2, stop: float = 2.0) -> dict:
    return {
        "start_time_s": 0.0, "stop_time_s": stop,
        "components": {"vehicle": {"fmu": str(fmu_path("VehicleDynamics", fmi_version)),
                                   "parameters": {"v_start": 5.0, "omega_w_start": 14.7}}},
        "signals": signals,
        "algorithm": {"step_s": 0.001},
        "recording": {"decimation": 10},
    }


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_error_reported_alike_by_both_engines(fmi_version):
    """A curve radius the FMU rejects (20 m), fed by a signal from t = 0.7 s: the run
    stops in the middle of the kernel's first chunk; both engines name the component,
    the call, the time and the FMU's message alike and keep the same rows."""
    doc = coasting({"curve": {"type": "time_table", "interpolation": "step", "time_s": [0, 0.7],
                              "values": [0, 20], "to": ["vehicle.curve_radius"]}}, fmi_version)
    python, compiled = run_both(doc)
    assert not python.complete
    assert python.error.startswith("vehicle: ") and "t = 0.7 s" in python.error and "curve_radius" in python.error
    assert python.steps_done == 700
    assert_identical(python, compiled)


def run_with_nan_injected(engine_name: str, k_inject: int) -> RunData:
    """The coasting vehicle with step_multiple 5, its exchanged output `v` set to NaN
    after base step k_inject - 1: the vehicle does not step again before k_inject + 4,
    so the value stays NaN in the exchange buffer (FMUs refuse NaN themselves, and the
    scenario check refuses it in a signal table, so the master's own NaN/inf check is
    reached only this way)."""
    doc = coasting({"load": {"type": "constant", "value": 0.0, "to": ["vehicle.f_brake"]}})
    doc["components"]["vehicle"]["step_multiple"] = 5
    doc["connections"] = []
    system = prepare(doc)
    master = Master(system)
    engines = {}

    def injecting(stepping, k_begin, k_end):
        engine = engines.setdefault("engine", native.NativeEngine(stepping) if engine_name == "native"
                                    else python_steps)
        if k_begin < k_inject < k_end:
            engine(stepping, k_begin, k_inject)
            k_begin = k_inject
        if k_begin == k_inject:
            slot = master.layout.slot_names["real"].index("vehicle.v")
            stepping.buffers["real"][slot] = float("nan")
        engine(stepping, k_begin, k_end)
    return master.run(engine=injecting)


def test_nan_reported_alike_by_both_engines():
    python, compiled = run_with_nan_injected("python", 502), run_with_nan_injected("native", 502)
    assert not python.complete
    # found at the end of base step 502 (the vehicle steps at 500 and 505), t = 0.503 s
    assert python.error == "vehicle: v at t = 0.503 s: value is nan (not finite)", python.error
    assert python.steps_done == 502
    assert_identical(python, compiled)


# -- chunks: the engines leave a Stepping alike ------------------------------------------

def test_engines_take_turns_on_one_run():
    """One run whose chunks of 97 base steps (off the decimation grid) go alternately to
    the native and the Python engine gives the Python engine's result: the native
    engine leaves the buffers, k_done and row as the Python engine does, and takes up
    a Stepping the Python engine advanced."""
    engines = {}

    def alternating(stepping, k_begin, k_end):
        compiled = engines.setdefault("native", native.NativeEngine(stepping))
        for turn, k in enumerate(range(k_begin, k_end, 97)):
            engine = compiled if turn % 2 == 0 else python_steps
            engine(stepping, k, min(k + 97, k_end))
            assert stepping.k_done == min(k + 97, k_end)

    python = run_engine("paper2", "python", stop_time_s=3.0)
    taking_turns = Master(prepare("paper2", stop_time_s=3.0)).run(engine=alternating)
    assert taking_turns.engine == "alternating" and taking_turns.complete, taking_turns.error
    assert_identical(python, taking_turns)


# -- what the kernel does not step, the Python engine does -----------------------------

def test_model_exchange_component_falls_back_to_python(caplog):
    doc = scenario_doc("paper2")
    doc["components"]["vehicle"]["interface"] = "model-exchange"
    doc["components"]["vehicle"]["solver_step_s"] = 2.5e-4
    doc["stop_time_s"] = 0.2
    with caplog.at_level(logging.INFO, logger="orchestrator.master"):
        data = run_engine(doc, "native")
    assert data.complete, data.error
    assert data.engine == "python"
    lines = [r.getMessage() for r in caplog.records if r.name == "orchestrator.master" and "engine" in r.getMessage()]
    assert len(lines) == 1 and "vehicle" in lines[0] and "Model Exchange" in lines[0]


def test_unknown_engine_is_a_clear_error():
    with pytest.raises(ValueError, match=r"engine must be 'native' or 'python' \(or an engine function\), not 'fortran'"):
        orchestrator.run("paper2", stop_time_s=0.1, engine="fortran")


def test_cli_engine_option(tmp_path):
    from orchestrator.cli import main
    for engine in ("python", "native"):
        out = tmp_path / engine
        assert main(["run", "paper2", "--stop", "0.5", "--out", str(out), "--quiet", "--no-plots", "--csv",
                     "--engine", engine]) == 0
        assert json.loads((out / "summary.json").read_text())["engine"] == engine
    a = (tmp_path / "python" / "results.csv").read_text()
    b = (tmp_path / "native" / "results.csv").read_text()
    assert a == b


def test_native_timing_measures_do_step():
    """With timing, the kernel's doStep time is a positive part of the loop's time."""
    system = prepare("paper2", stop_time_s=2.0)
    data = Master(system).run(engine="native", timing=True)
    assert data.engine == "native" and data.complete
    assert 0.0 < data.fmu_step_time_s < data.loop_time_s
    parts = data.timing_breakdown_s
    assert parts["doStep"] == data.fmu_step_time_s
    assert parts["set/get"] > 0.0 and parts["clock"] > 0.0
    assert sum(parts.values()) < data.loop_time_s


def test_warning_status_inside_a_chunk_is_logged_and_the_run_goes_on(monkeypatch, caplog):
    """An FMU whose doStep returns Warning (the vehicle's, wrapped to do so for
    0.1 s <= t < 0.2 s, 100 steps inside one chunk): the kernel goes on, the run is
    the same as the Python engine's, and the first KERNEL_MAX_WARNINGS warnings are
    logged as the Python engine logs them, the rest counted in one line."""
    do_step_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
    keep_alive = []
    build_plan = native.NativeEngine.__init__

    def build_plan_with_warnings(self, *args, **kwargs):
        build_plan(self, *args, **kwargs)
        index = self.names.index("vehicle")
        component = self._components[index]
        real_do_step = do_step_type(component.do_step)

        def do_step(instance, t, h, no_prior_state):
            status = real_do_step(instance, t, h, no_prior_state)
            return 1 if 0.1 - 1e-9 <= t < 0.2 - 1e-9 else status
        wrapped = do_step_type(do_step)
        keep_alive.append(wrapped)
        component.do_step = ctypes.cast(wrapped, ctypes.c_void_p).value

    doc = scenario_doc("paper2")
    doc["stop_time_s"] = 0.5
    python = run_engine(doc, "python")
    monkeypatch.setattr(native.NativeEngine, "__init__", build_plan_with_warnings)
    with caplog.at_level(logging.WARNING):
        compiled = run_engine(doc, "native")
    assert compiled.engine == "native" and compiled.complete
    assert_identical(python, compiled)
    lines = [r.getMessage() for r in caplog.records if r.name == "orchestrator.fmu.vehicle"]
    assert len(lines) == native.MAX_WARNINGS
    assert lines[0] == "fmi2DoStep returned Warning at t = 0.1 s"
    dropped = [r.getMessage() for r in caplog.records if r.name == "orchestrator.native"]
    assert dropped == [f"{100 - native.MAX_WARNINGS} more Warning statuses in this stretch of the run "
                       "were not logged one by one"]
