"""Coupling with the real FMUs: whole-system snapshots and forks
(orchestrator.snapshot), iterative coupling with rollback (orchestrator.iterative),
input extrapolation (orchestrator.extrapolation) and communication step control
(orchestrator.stepcontrol).

The snapshot tests run paper scenario 1 in full (270 s) with the snapshot at 100 s
(the vehicle slowing on the level, every FMU's state moving), on the native engine
(the default) where the mechanism allows; the other horizons are short to keep the
suite quick.
"""
from __future__ import annotations

import logging

import numpy as np
import pytest

from orchestrator import api, native
from orchestrator.cli import EXIT_BAD_INPUT, main
from orchestrator.errors import ScenarioError
from orchestrator.scenario import read_json, resolve_scenario_path
from orchestrator.stepping import python_steps

STOP_S, SNAPSHOT_S = 270.0, 100.0  # the whole of paper1, saved at 100 s


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """paper1 in full (270 s), saving a snapshot at 100 s on the way."""
    snapshot = tmp_path_factory.mktemp("snapshot") / "paper1_at_100s.snapshot"
    result = api.run("paper1", stop_time_s=STOP_S, plots=False, snapshot_at_s=SNAPSHOT_S, snapshot_file=snapshot)
    assert result.complete, result.error
    return result, snapshot


@pytest.mark.slow
def test_a_restored_run_continues_bit_for_bit(uninterrupted):
    whole, snapshot = uninterrupted
    restored = api.run("paper1", stop_time_s=STOP_S, plots=False, from_snapshot=snapshot)
    assert restored.complete, restored.error
    # the steps after the snapshot only
    assert restored.summary["macro_steps"] == whole.summary["macro_steps"]
    np.testing.assert_array_equal(restored.data.index.values, whole.data.index.values)
    assert list(restored.data.columns) == list(whole.data.columns)
    for column in whole.data.columns:
        np.testing.assert_array_equal(restored.data[column].values, whole.data[column].values, err_msg=column)


@pytest.mark.slow
def test_a_native_snapshot_continues_bit_for_bit_on_either_engine(uninterrupted):
    """The snapshot run and the restored run above stepped on the native engine (the
    default); the same snapshot continued by the Python engine gives the same table, bit
    for bit: the kernel leaves buffers, step counter and rows as the Python loop does."""
    whole, snapshot = uninterrupted
    assert whole.summary["engine"] == "native"
    native = api.run("paper1", stop_time_s=STOP_S, plots=False, from_snapshot=snapshot)
    python = api.run("paper1", stop_time_s=STOP_S, plots=False, from_snapshot=snapshot, engine="python")
    assert native.summary["engine"] == "native" and python.summary["engine"] == "python"
    for restored in (native, python):
        assert restored.complete, restored.error
        np.testing.assert_array_equal(restored.data.index.values, whole.data.index.values)
        np.testing.assert_array_equal(restored.data.values, whole.data.values)


def test_a_fork_with_a_changed_gain_differs_only_after_the_snapshot(uninterrupted):
    """controller.kp_a is tunable: set right after the states are restored."""
    whole, snapshot = uninterrupted
    fork = api.run("paper1", stop_time_s=STOP_S, plots=False, overrides=["controller.kp_a=0.5"],
                   from_snapshot=snapshot)
    assert fork.complete, fork.error
    t = whole.data.index.values
    before = t <= SNAPSHOT_S
    np.testing.assert_array_equal(fork.data.values[before], whole.data.values[before])
    # the torque demand T = k_t*(ff_gain*a_ref + kp_a*(a_ref - a_meas)) + I changes at
    # once with kp_a (a_ref != a_meas while accelerating), so the first row after differs
    first_after = np.flatnonzero(~before)[0]
    assert fork.data["controller.torque_ref"].values[first_after] != whole.data["controller.torque_ref"].values[first_after]


def test_a_fork_may_not_change_a_fixed_parameter(uninterrupted):
    _, snapshot = uninterrupted
    with pytest.raises(ScenarioError, match=r"components\.motor_1\.Rq: Rq = 0\.1128 .* a fixed parameter"):
        api.run("paper1", stop_time_s=STOP_S, plots=False, overrides=["motor_1.Rq=0.1128"], from_snapshot=snapshot)


def test_run_from_a_snapshot_on_the_command_line(uninterrupted, tmp_path, capsys):
    _, snapshot = uninterrupted
    assert main(["run", "paper1", "--stop", "102", "--from", str(snapshot), "--out", str(tmp_path / "fork"),
                 "--no-plots", "-q"]) == 0
    assert main(["run", "paper1", "--from", str(tmp_path / "missing.snapshot"), "-q", "--no-plots",
                 "--out", str(tmp_path / "x")]) == EXIT_BAD_INPUT
    assert "missing.snapshot: --from: no such snapshot file" in capsys.readouterr().err


def test_the_iterative_methods_reach_the_same_coupled_solution():
    """Iterated to convergence, a step's coupling values no longer depend on the pass
    order: jacobi-iterative and gauss-seidel-iterative agree to the iteration
    tolerance (scaled by the fixed-point contraction), while plain Jacobi and
    Gauss-Seidel differ by the one-step lag of the order."""
    tolerance, stop = 1e-9, 3.0
    runs = {m: api.run({**_paper1_with_iteration(tolerance), "stop_time_s": stop}, algorithm=m, plots=False)
            for m in ("jacobi", "gauss-seidel", "jacobi-iterative", "gauss-seidel-iterative")}
    for method in ("jacobi-iterative", "gauss-seidel-iterative"):
        stats = runs[method].summary["coupling"]["iteration"]
        assert stats["steps_not_converged"] == 0 and stats["passes_per_step"] >= 2
    columns = ["supply.v_dc", "motor_1.i_a", "vehicle.omega_m"]

    def largest_difference(a, b):
        return max(float(np.max(np.abs(runs[a].data[c] - runs[b].data[c]) / np.maximum(1.0, np.abs(runs[b].data[c]))))
                   for c in columns)
    plain = largest_difference("jacobi", "gauss-seidel")
    iterated = largest_difference("jacobi-iterative", "gauss-seidel-iterative")
    assert iterated < 100 * tolerance < plain


def _paper1_with_iteration(tolerance: float) -> dict:
    """The paper1 document with an iteration tolerance (its FMUs are built-in names)."""
    doc = read_json(resolve_scenario_path("paper1"))
    doc["algorithm"] = {**doc.get("algorithm", {}), "iteration": {"tolerance": tolerance, "max_iterations": 50}}
    return doc


# ---------------------------------------------------------------------------------
# input extrapolation (orchestrator.extrapolation, fmi2SetRealInputDerivatives)


def _on_grid(data):
    """The table with its times rounded to 1e-9 s, so runs at different steps share rows
    (t = k*h is not exact in binary)."""
    return data.set_axis(np.round(data.index.values, 9), axis=0)


def _ramp_supply(step_s: float, extrapolation: str) -> dict:
    """PowerSupply alone, its load current a ramp i_load_1 = 200 A/s * t (a signal)."""
    return {"name": "ramp", "start_time_s": 0.0, "stop_time_s": 1.0,
            "components": {"supply": {"fmu": "PowerSupply"}},
            "signals": {"load": {"type": "time_table", "interpolation": "linear", "time_s": [0, 1],
                                 "values": [0, 200], "to": ["supply.i_load_1"]}},
            "algorithm": {"method": "jacobi", "step_s": step_s, "extrapolation": extrapolation}}


def test_an_extrapolated_input_follows_the_ramp_inside_the_step():
    """With its slope, the ramp reaches the FMU as the same function of time at any
    communication step: the run at 1e-2 s (10 solver sub-steps per step) equals the
    one at 1e-3 s (one sub-step each) on the common rows to rounding. Held constant
    instead, the input is a staircase 2 A high at 1e-2 s."""
    fine = _on_grid(api.run(_ramp_supply(1e-3, "linear"), plots=False).data)
    coarse = _on_grid(api.run(_ramp_supply(1e-2, "linear"), plots=False).data)
    held = _on_grid(api.run(_ramp_supply(1e-2, "none"), plots=False).data)
    rows = coarse.index.intersection(fine.index)
    assert len(rows) == len(coarse)
    for column in ("supply.v_dc", "supply.i_line", "supply.e_line"):
        scale = float(np.max(np.abs(fine[column])))
        extrapolated = float(np.max(np.abs(coarse.loc[rows, column] - fine.loc[rows, column])))
        staircase = float(np.max(np.abs(held.loc[rows, column] - fine.loc[rows, column])))
        assert extrapolated <= 1e-9 * scale, column
        assert staircase > 1e4 * max(extrapolated, 1e-12 * scale), column


@pytest.mark.parametrize("algorithm, reason", [
    ({"method": "jacobi-iterative"}, "jacobi-iterative repeats each step from saved FMU states"),
    ({"extrapolation": "linear"}, "input extrapolation"),
    ({"step_control": {"method": "error", "tolerance": 1e-3}}, "step control"),
])
def test_what_the_kernel_does_not_do_runs_on_the_python_engine_with_one_log_line(algorithm, reason, caplog):
    doc = _ramp_supply(1e-2, "none")
    doc["algorithm"].update(algorithm)
    with caplog.at_level(logging.INFO, logger="orchestrator.master"):
        result = api.run(doc, plots=False)  # engine="native", the default
    assert result.complete, result.error
    assert result.summary["engine"] == "python"
    lines = [r.getMessage() for r in caplog.records if r.name == "orchestrator.master" and "engine" in r.getMessage()]
    assert len(lines) == 1 and reason in lines[0] and "Python engine" in lines[0], lines


def test_the_native_engine_refuses_a_stepping_with_input_slopes():
    """Built directly over an extrapolating Stepping, NativeEngine would skip the
    slopes: it refuses instead. An engine function is used for extrapolation."""
    calls = []

    def checking_engine(stepping, k_begin, k_end):
        with pytest.raises(ValueError, match="cannot step this run: input extrapolation"):
            native.NativeEngine(stepping)
        calls.append((k_begin, k_end))
        python_steps(stepping, k_begin, k_end)

    result = api.run(_ramp_supply(1e-2, "linear"), plots=False, engine=checking_engine)
    assert result.complete, result.error
    assert calls == [(0, 100)] and result.summary["engine"] == "checking_engine"


def test_extrapolation_is_not_combined_with_iteration():
    doc = _ramp_supply(1e-2, "linear")
    doc["algorithm"]["method"] = "gauss-seidel-iterative"
    with pytest.raises(ScenarioError, match=r"\$\.algorithm\.extrapolation: .* not combined with input extrapolation"):
        api.run(doc, plots=False)


def _paper1_doc(stop_s: float, method: str, step_s: float, extrapolation: str) -> dict:
    doc = read_json(resolve_scenario_path("paper1"))
    doc["stop_time_s"] = stop_s
    doc["algorithm"] = {**doc.get("algorithm", {}), "method": method, "step_s": step_s, "extrapolation": extrapolation}
    return doc


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_extrapolation_makes_paper1_at_1ms_three_times_closer_to_10us(method):
    """The first second of paper scenario 1 (pre-charge, contactor, current rise): the
    largest deviation of v_dc, i_a and the vehicle speed from a 1e-5 s run (inputs held)
    at a 1e-3 s step, with extrapolation at least 3 times smaller than without."""
    stop, columns = 1.0, ["supply.v_dc", "motor_1.i_a", "vehicle.v"]
    reference = _on_grid(api.run(_paper1_doc(stop, "gauss-seidel", 1e-5, "none"), plots=False).data)
    errors = {}
    for extrapolation in ("none", "linear"):
        data = _on_grid(api.run(_paper1_doc(stop, method, 1e-3, extrapolation), plots=False).data)
        rows = data.index.intersection(reference.index)
        assert len(rows) == len(data)
        errors[extrapolation] = {c: float(np.max(np.abs(data.loc[rows, c] - reference.loc[rows, c]))) for c in columns}
    for column in columns:
        assert errors["linear"][column] * 3 <= errors["none"][column], (column, errors)


def test_a_restored_run_with_extrapolation_continues_bit_for_bit(tmp_path):
    """The slopes' history (the last communicated values) is part of the snapshot."""
    doc, snapshot = _paper1_doc(4.0, "gauss-seidel", 1e-3, "linear"), tmp_path / "at2.snapshot"
    whole = api.run(doc, plots=False, snapshot_at_s=2.0, snapshot_file=snapshot)
    restored = api.run(doc, plots=False, from_snapshot=snapshot)
    assert whole.complete and restored.complete
    np.testing.assert_array_equal(restored.data.values, whole.data.values)


# ---------------------------------------------------------------------------------
# communication step control (orchestrator.stepcontrol)

BONDS = [["supply.v_dc", "motor_1.i_dc"], ["supply.v_dc", "motor_2.i_dc"],
         ["motor_1.torque", "vehicle.omega_m"], ["motor_2.torque", "vehicle.omega_m"]]


def _controlled(stop_s: float, control: dict) -> dict:
    doc = _paper1_doc(stop_s, "gauss-seidel", 1e-3, "none")
    doc["algorithm"]["step_control"] = {"max_step_s": 0.02, **control}
    return doc


@pytest.fixture(scope="module")
def fixed_1e4_10s():
    return _on_grid(api.run(_paper1_doc(10.0, "gauss-seidel", 1e-4, "none"), plots=False).data)


@pytest.mark.parametrize("control, limits", [
    # stated agreement with the fixed 1e-4 s run over the first 10 s: v_dc [V], i_a [A], v [m/s]
    ({"method": "energy", "tolerance": 0.01, "bonds": BONDS}, (0.05, 2.0, 1e-3)),
    ({"method": "error", "tolerance": 1e-2}, (0.1, 1.0, 1e-3)),
])
def test_step_control_agrees_with_the_fixed_1e4_run_at_a_fraction_of_its_steps(fixed_1e4_10s, control, limits):
    result = api.run(_controlled(10.0, control), plots=False)
    assert result.complete, result.error
    stats = result.summary["coupling"]["step_control"]
    assert stats["largest_accepted_measure"] <= 1.0
    # the energy residual of every bond met the tolerance at every step; step doubling
    # cannot resolve a jump of an output (a mode switch) and takes it at the smallest step
    assert stats["steps_forced_at_min_step"] <= (0 if control["method"] == "energy" else 5)
    if control["method"] == "energy":
        assert set(stats["energy_residual_J"]) == {f"{e} x {f}" for e, f in BONDS}
    data = _on_grid(result.data)
    assert list(data.index) == list(fixed_1e4_10s.index)  # the recording grid, 0.02 s at either step
    for column, limit in zip(["supply.v_dc", "motor_1.i_a", "vehicle.v"], limits):
        deviation = float(np.max(np.abs(data[column] - fixed_1e4_10s.loc[data.index, column])))
        assert deviation <= limit, (column, deviation)
    # a tenth of the fixed run's 100 000 steps per component, all attempts counted
    assert stats["fmu_steps_per_component"] <= 10_000


@pytest.mark.slow
def test_error_control_shrinks_the_step_at_the_field_reversal_and_grows_it_in_cruise():
    """paper1 to 232 s: cruise at 8.3 m/s from 50 to 65 s, and its one field reversal,
    for the final braking from 225 s (motor_1.reversal_phase leaves 0; the reversal
    waits for a braking demand past the deadband that lasts reversal_delay; the
    smaller braking of 65-145 s is the mechanical brake's, docs/design.md, decision 26)."""
    result = api.run(_controlled(232.0, {"method": "error", "tolerance": 1e-2}), plots=False)
    assert result.complete, result.error
    data = result.data
    step, phase = data["master.step_s"], data["motor_1.reversal_phase"]
    reversal = phase.index[(phase.values != 0) & (phase.index.values > 1.0)][0]
    # the sequence: armature current to zero, the field reversed, the current re-established
    # as the field returns (docs/design.md, decisions 18 and 20): about 3 s in paper1
    near_reversal = step[(step.index > reversal - 0.2) & (step.index < reversal + 3.0)]
    cruise = step[(step.index >= 50) & (step.index < 65)]
    assert near_reversal.min() <= cruise.median() / 10
    assert cruise.median() >= 10 * 1e-3  # grown to ten times the initial 1e-3 s step


def test_error_control_shrinks_the_step_at_the_contactor_closing():
    """paper1 from an empty filter capacitor (supply.v_dc_start = 0): it charges through
    the pre-charge resistor, then the main contactor closes (t_precharge, about 1 s) and
    the line current steps and rings in the L1-C filter; the step shrinks there and
    grows back once the ringing has died out."""
    result = api.run(_controlled(4.0, {"method": "error", "tolerance": 1e-2}),
                     overrides=["supply.v_dc_start=0"], plots=False)
    assert result.complete, result.error
    data = result.data
    step, closed = data["master.step_s"], data["supply.contactor_closed"]
    closing = closed.index[np.flatnonzero(np.diff(closed.values) != 0) + 1][0]
    assert 0.9 < closing < 1.2
    near_closing = step[(step.index > closing - 0.05) & (step.index < closing + 0.05)]
    before = step[(step.index >= closing - 0.5) & (step.index < closing - 0.1)]
    after = step[step.index >= 3.0]
    assert near_closing.min() <= before.median() / 10
    assert after.median() >= 10 * near_closing.min()


# ---------------------------------------------------------------------------------
# a study forked from one warmed-up state


def test_a_study_forks_its_runs_from_one_snapshot(tmp_path):
    """paper1 warmed up to 2 s once; three runs to 3 s with kp_a varied fork from it.
    The run with the snapshot's own kp_a (0.1, the scenario's) is the uninterrupted
    run's result; every run's final speed equals a direct fork's."""
    from orchestrator import study

    snapshot = tmp_path / "warm.snapshot"
    whole = api.run("paper1", stop_time_s=3.0, plots=False, snapshot_at_s=2.0, snapshot_file=snapshot)
    spec = {"scenario": "paper1", "stop_time_s": 3.0, "from_snapshot": str(snapshot),
            "vary": {"grid": {"controller.kp_a": [0.1, 0.3, 0.5]}}, "kpis": ["final(vehicle.v)"]}
    table = study(spec, out_dir=tmp_path / "study", workers=0, progress=False, plots=False)
    assert list(table["status"]) == ["ok"] * 3
    by_gain = dict(zip(table["controller.kp_a"], table["final(vehicle.v)"]))
    assert by_gain[0.1] == float(whole.data["vehicle.v"].iloc[-1])
    fork = api.run("paper1", stop_time_s=3.0, plots=False, overrides=["controller.kp_a=0.5"], from_snapshot=snapshot)
    assert by_gain[0.5] == float(fork.data["vehicle.v"].iloc[-1]) != by_gain[0.1]


def test_a_study_that_varies_a_fixed_parameter_from_a_snapshot_is_refused(tmp_path):
    from orchestrator.studies import load_study

    snapshot = tmp_path / "warm.snapshot"
    api.run("paper1", stop_time_s=1.0, plots=False, snapshot_at_s=1.0, snapshot_file=snapshot)
    spec = {"scenario": "paper1", "stop_time_s": 2.0, "from_snapshot": str(snapshot),
            "vary": {"grid": {"motor_1.Rq": [0.2, 0.3]}}, "kpis": ["final(vehicle.v)"]}
    with pytest.raises(ScenarioError, match=r"\$\.from_snapshot \(components\.motor_1\.Rq\).*fixed parameter"):
        load_study(spec)


def test_a_bond_that_is_not_an_output_is_refused():
    doc = _controlled(1.0, {"method": "energy", "tolerance": 0.01, "bonds": [["supply.v_dc", "motor_1.v_dc"]]})
    with pytest.raises(ScenarioError, match=r"step_control\.bonds\[0\]: motor_1\.v_dc is not a Real output"):
        api.run(doc, plots=False)
