"""The master against a hand-written reference (tests/support/reference_loop.py: the FMUs driven
directly through fmpy's FMU2Slave in one plain loop): paper2's vehicle and controller
over 405 base steps of 1 ms, Gauss-Seidel in each order, Jacobi, and the controller at
step multiple 10. Both engines (native kernel and Python loop) must give the reference's
numbers to round-off; the reversed Gauss-Seidel order and the single-rate run must not
(the differences are shown to be many orders of magnitude above round-off), so a master
that steps in another order or ignores step_multiple fails here."""
from __future__ import annotations

import json

import numpy as np
import pytest

import orchestrator
from orchestrator.api import prepare
from orchestrator.master import Master
from orchestrator.scenario import builtin_scenarios

from tests.support.reference_loop import ReferenceComponent, run_reference

STEP_S = 1e-3
#: not a multiple of 10: the controller's last step at multiple 10 is 5 base steps long
N_STEPS = 405
MULTIPLE = 10
COLUMNS = ("vehicle.v", "vehicle.omega_w", "vehicle.slip", "controller.torque_ref")
#: the orchestrator and the reference make the same FMI calls with the same numbers, so
#: they agree bit for bit (measured: 0.0 on every column, both engines, every case
#: below); 1e-12 of each signal's largest value allows for round-off only
ROUND_OFF = 1e-12
#: the reversed Gauss-Seidel order moves the columns by 2.2e-7 (v), 1.6e-5 (omega_w),
#: 3.2e-5 (slip), 7.0e-3 (torque) of their largest values (measured with run_reference
#: over these 405 steps): required at least 1e4 times ROUND_OFF
DISTINCT = 1e4 * ROUND_OFF
PAPER2_CONNECTIONS = ["controller.torque_ref -> vehicle.torque_1", "controller.torque_ref -> vehicle.torque_2",
                      "vehicle.v -> controller.v", "vehicle.omega_w -> controller.omega_w"]


def paper2_doc(method: str, order: list[str] | None, multiple: int) -> dict:
    """paper2 for N_STEPS base steps (dry rail throughout), every step recorded."""
    doc = json.loads(builtin_scenarios()["paper2"].read_text())
    doc["stop_time_s"] = N_STEPS * STEP_S
    doc["components"]["controller"]["step_multiple"] = multiple
    doc["algorithm"] = {"method": method, "step_s": STEP_S}
    if order is not None:
        doc["algorithm"]["order"] = order
    doc["recording"] = {"variables": "outputs", "decimation": 1}
    doc["plots"] = []
    return doc


def paper2_reference(method: str, order: list[str], multiple: int):
    doc = json.loads(builtin_scenarios()["paper2"].read_text())
    components = {name: ReferenceComponent(c["fmu"], c.get("parameters", {}), c.get("step_multiple", 1))
                  for name, c in doc["components"].items()}
    components["controller"].step_multiple = multiple
    assert doc["connections"] == PAPER2_CONNECTIONS  # the reference wires what the scenario wires
    rail = doc["signals"]["rail"]
    assert rail["time_s"][1] > N_STEPS * STEP_S  # dry rail over the whole reference run
    constants = {target: rail["values"][0] for target in rail["to"]}
    return run_reference(components, PAPER2_CONNECTIONS, constants, order, method, STEP_S, N_STEPS)


def run_orchestrator(method: str, order: list[str] | None, multiple: int, engine: str):
    result = orchestrator.run(paper2_doc(method, order, multiple), engine=engine, plots=False)
    assert result.complete, result.error
    assert result.summary["engine"] == engine
    assert len(result.data) == N_STEPS + 1
    return result


def relative_difference(result_column: np.ndarray, reference_column: np.ndarray) -> float:
    return float(np.max(np.abs(result_column - reference_column)) / np.max(np.abs(reference_column)))


@pytest.fixture(scope="module")
def references():
    """The reference runs, computed once: (method, order, multiple) -> ReferenceRun."""
    cases = [("gauss-seidel", ("vehicle", "controller"), 1), ("gauss-seidel", ("controller", "vehicle"), 1),
             ("gauss-seidel", ("vehicle", "controller"), MULTIPLE), ("jacobi", ("vehicle", "controller"), 1),
             ("jacobi", ("vehicle", "controller"), MULTIPLE)]
    return {case: paper2_reference(case[0], list(case[1]), case[2]) for case in cases}


ENGINES = ["native", "python"]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("order", [("vehicle", "controller"), ("controller", "vehicle")],
                         ids=["vehicle-first", "controller-first"])
def test_gauss_seidel_in_the_stated_order_is_the_reference(references, order, engine):
    """The order the scenario states ($.algorithm.order) is the order the components
    step in: the run equals the reference of that order to round-off and is far from
    the reference of the reversed order."""
    result = run_orchestrator("gauss-seidel", list(order), 1, engine)
    same = references[("gauss-seidel", order, 1)]
    reversed_order = references[("gauss-seidel", order[::-1], 1)]
    for col in COLUMNS:
        x = result.data[col].to_numpy()
        assert relative_difference(x, same.columns[col]) <= ROUND_OFF, col
        assert relative_difference(x, reversed_order.columns[col]) > DISTINCT, col


def test_paper2_default_order_steps_the_vehicle_first(references):
    """paper2 states no order: the connection graph's order (vehicle, controller) is
    the one stepped."""
    result = run_orchestrator("gauss-seidel", None, 1, "native")
    for col in COLUMNS:
        assert relative_difference(result.data[col].to_numpy(),
                                   references[("gauss-seidel", ("vehicle", "controller"), 1)].columns[col]) <= ROUND_OFF


@pytest.mark.parametrize("engine", ENGINES)
def test_jacobi_is_the_reference(references, engine):
    """Jacobi: both components step from the values at t_k. It differs from both
    Gauss-Seidel orders (the vehicle sees the torque one step older than in
    vehicle-first Gauss-Seidel)."""
    result = run_orchestrator("jacobi", None, 1, engine)
    reference = references[("jacobi", ("vehicle", "controller"), 1)]
    gauss_seidel = references[("gauss-seidel", ("vehicle", "controller"), 1)]
    for col in COLUMNS:
        x = result.data[col].to_numpy()
        assert relative_difference(x, reference.columns[col]) <= ROUND_OFF, col
        assert relative_difference(x, gauss_seidel.columns[col]) > DISTINCT, col


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_multi_rate_controller_is_a_sample_and_hold(references, method, engine):
    """The controller at step multiple 10: it steps at k = 0, 10, ..., 400 (the last
    step 5 base steps long) with the inputs of that base step held, and publishes its
    outputs right after its step. So its torque is constant over the rows 10 j + 1 to
    10 j + 10 and changes only at rows 10 j + 1; the values it was given are the
    vehicle's at the row its step starts from (Gauss-Seidel, vehicle first: after the
    vehicle's step k, row k + 1; Jacobi: row k); and the run equals the hand-written
    sample-and-hold to round-off while it differs from the single-rate run by more than
    half the single-rate torque's swing within one block, which a held output cannot
    follow."""
    order = ("vehicle", "controller")
    result = run_orchestrator(method, list(order) if method == "gauss-seidel" else None, MULTIPLE, engine)
    reference = references[(method, order, MULTIPLE)]
    single_rate = references[(method, order, 1)]
    data = result.data
    for col in COLUMNS:
        assert relative_difference(data[col].to_numpy(), reference.columns[col]) <= ROUND_OFF, col

    torque = data["controller.torque_ref"].to_numpy()
    blocks = torque[1:N_STEPS + 1 - N_STEPS % MULTIPLE].reshape(-1, MULTIPLE)
    assert np.all(blocks == blocks[:, :1]), "torque_ref changes between the controller's steps"
    assert np.all(torque[N_STEPS + 1 - N_STEPS % MULTIPLE:] == torque[-1])  # the last, short step
    assert np.all(np.diff(blocks[:, 0]) != 0.0), "torque_ref does not change at every controller step"

    steps = reference.inputs_set["controller"]
    assert [k for k, _ in steps] == list(range(0, N_STEPS, MULTIPLE))
    row_offset = 1 if method == "gauss-seidel" else 0
    for k, given in steps:
        assert given["v"] == data["vehicle.v"].iloc[k + row_offset], k
        assert given["omega_w"] == data["vehicle.omega_w"].iloc[k + row_offset], k

    single_torque = single_rate.columns["controller.torque_ref"]
    single_blocks = single_torque[1:N_STEPS + 1 - N_STEPS % MULTIPLE].reshape(-1, MULTIPLE)
    half_swing = 0.5 * np.max(single_blocks.max(axis=1) - single_blocks.min(axis=1))
    assert half_swing > DISTINCT * np.max(np.abs(single_torque))
    assert np.max(np.abs(torque - single_torque)) >= half_swing
    assert relative_difference(torque, single_torque) > DISTINCT


# ---------------------------------------------------------------------------------
# iterative coupling and step control take the same pass (orchestrator.stepping)


@pytest.mark.parametrize("method, order, multiple", [
    ("gauss-seidel", ("vehicle", "controller"), 1), ("gauss-seidel", ("controller", "vehicle"), 1),
    ("gauss-seidel", ("vehicle", "controller"), MULTIPLE), ("jacobi", ("vehicle", "controller"), 1),
    ("jacobi", ("vehicle", "controller"), MULTIPLE)])
def test_an_iterative_method_limited_to_one_pass_is_the_reference(references, method, order, multiple):
    """jacobi-iterative and gauss-seidel-iterative stopped after their first pass (one
    iteration: below the two a scenario may ask for, set on the checked system to
    isolate the pass) step as the plain method does, in the stated order and with the
    controller's sample-and-hold: the reference of that case to round-off."""
    system = prepare(paper2_doc(f"{method}-iterative", list(order) if method == "gauss-seidel" else None, multiple))
    system.scenario.max_iterations = 1
    data = Master(system).run()
    assert data.complete, data.error
    assert data.engine == "python" and data.coupling["iteration"]["passes"] == N_STEPS
    reference = references[(method, order, multiple)]
    for col in COLUMNS:
        assert relative_difference(data.columns[col], reference.columns[col]) <= ROUND_OFF, col


@pytest.mark.parametrize("method, order", [
    ("gauss-seidel", ("vehicle", "controller")), ("gauss-seidel", ("controller", "vehicle")),
    ("jacobi", ("vehicle", "controller"))])
def test_step_control_held_at_the_base_step_is_the_reference(references, method, order):
    """Step control with min_step_s = max_step_s = the base step (the energy method
    over the torque-speed bond, with a tolerance every step meets) accepts every step
    at that size: it steps as the plain method does, the reference to round-off (its
    communication points are sums of its steps, t + h, not k h: measured 2e-16 of each
    column's largest value, against 2.2e-7 and more for the reversed order)."""
    doc = paper2_doc(method, list(order) if method == "gauss-seidel" else None, 1)
    doc["algorithm"]["step_control"] = {"method": "energy", "tolerance": 1e9, "min_step_s": STEP_S,
                                        "max_step_s": STEP_S,
                                        "bonds": [["controller.torque_ref", "vehicle.omega_w"]]}
    result = orchestrator.run(doc, engine="python", plots=False)
    assert result.complete, result.error
    stats = result.summary["coupling"]["step_control"]
    assert (stats["steps_taken"], stats["steps_rejected"], stats["steps_forced_at_min_step"]) == (N_STEPS, 0, 0)
    assert len(result.data) == N_STEPS + 1
    reference = references[(method, order, 1)]
    for col in COLUMNS:
        assert relative_difference(result.data[col].to_numpy(), reference.columns[col]) <= ROUND_OFF, col
