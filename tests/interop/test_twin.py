"""A component swapped for one from another toolchain.

A twin of VehicleDynamics written in Python (``tools/agreement/twins/vehicle_dynamics_twin.py``)
is built here with PyPI ``pythonfmu`` into a temporary folder. It has the C FMU's
variable names, start values and defaults and integrates the same equations (Eq 1 to
12) with the same fixed-step Dormand-Prince ode5 at the same internal step
(solver_step = 2.5e-4 s), so the two agree up to floating-point rounding:

* alone in fmpy, for the same inputs, the two FMUs agree to TOL_ALONE (relative to
  each signal's largest magnitude);
* in paper scenario 2 under the orchestrator, swapping the vehicle for the twin by
  changing ONE line of the scenario (the component's ``"fmu"``) gives the C FMU's
  v, omega_w and slip to TOL_SWAP over the 30 s.

TOL_ALONE allows rounding differences between a C compiler and CPython only (e.g.
fused multiply-add on another platform); a changed equation or parameter is orders of
magnitude larger (Jw = 148.4304 instead of Table 1's 148.304 gives 1.4e-4 on slip).
TOL_SWAP is larger because the super-twisting controller chatters on its sliding
surface: any perturbation, even 1e-14 relative in v(0) of the C FMU alone, comes out
as about 1.3e-6 (omega_w) and 2.5e-6 (slip) relative difference, whatever its size.
TOL_SWAP = 2e-5 is eight times that floor; the Jw change above gives 6e-5 there.
(The ode5 truncation error at 2.5e-4 s is so small that a doubled internal step is
below both the chattering floor and TOL_ALONE; the interface test checks that the
twin's solver_step default is the C model's.)
"""
from __future__ import annotations

import difflib
import math
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

import orchestrator
from orchestrator.fmus import fmu_path
from orchestrator.scenario import SCENARIO_DIR

from tools.agreement import ORIGINAL_LINE, SWAPPED_LINE, build_twin, twin_comparison

TWIN_SOURCE = Path(__file__).resolve().parents[2] / "tools" / "agreement" / "twins" / "vehicle_dynamics_twin.py"

#: Relative agreement (to the signal's max |value|) of the twin and the C FMU run alone.
TOL_ALONE = 1e-9
#: Relative agreement of v, omega_w, slip in paper scenario 2 with the twin swapped in.
TOL_SWAP = 2e-5

#: The interface contract (docs/design.md#interface-contract) and the parameters the scenarios set.
CONTRACT_INPUTS = ["torque_1", "torque_2", "f_brake", "gradient", "curve_radius", "rail_condition"]
CONTRACT_OUTPUTS = ["v", "x", "a", "omega_w", "omega_m", "slip", "slip_norm", "mu", "f_adhesion",
                    "f_resistance", "f_roll", "f_aero", "f_grad", "f_curve", "f_traction"]
SCENARIO_PARAMETERS = ["adhesion_variant", "normal_load_option", "v_slip_min", "solver_step"]

# ---- Table 1 and Eq 4, 6 to 9, 12, 20 (expected values computed here) ----------------
R0, NG = 0.34, 6.92
K0, K1, K2 = 1203.4, 21.9086, 5.184
M_STC = 20000.0 + 32000.0 + 2 * 3 * (2 * 214.0 + 157.0 + 57.0) + 3 * 2500.0 + (120.0 + 60.0) * 4
G = 9.81
TABLE1 = {0: (0.4048, 2.0148, 0.0751), 1: (0.1417, 2.0148, 0.0263), 2: (0.0405, 2.0147, 0.0075)}


def lambda_star(a1, a2, a3):
    """Eq 20."""
    return math.log(a1 * a2 / a3) / a2


def resistance(V, grad_permille=0.0, R=0.0, v_stiction=0.01):
    """Eq 2 with Eq 6 to 9 and docs/design.md, decisions 5 to 7 -> (f_roll, f_aero, f_grad, f_curve)."""
    s = math.tanh(V / v_stiction)
    f_curve = 0.0
    if R > 0:
        cr1, cr2 = (650.0, 55.0) if R >= 350.0 else (500.0, 30.0)
        f_curve = cr1 / (R - cr2) * M_STC * G / 1000.0 * s
    return K0 * s + K1 * V, K2 * V * abs(V), M_STC * G * math.sin(math.atan(grad_permille / 1000.0)), f_curve


def _log_message(component, instance_name, status, category, message):
    """A logger of our own for fmpy: fmpy forwards every FMU's messages to the Python
    logger registered last, and the one orchestrator.run registers is freed when the run
    ends (a later FMU that logs through fmpy's defaults then crashes the process)."""
    FMU_LOG.append((status, (message or b"").decode("utf-8", "replace")))


FMU_LOG: list[tuple[int, str]] = []


@pytest.fixture(scope="session")
def twin_fmu() -> Path:
    """The twin, built with ``pythonfmu build -f ... -d DIR`` into a temporary folder."""
    fmu, output = build_twin()
    assert fmu is not None, f"pythonfmu build failed:\n{output}"
    return fmu


def test_twin_is_a_pythonfmu_fmu_with_the_same_model_identifier(twin_fmu):
    md = fmpy.read_model_description(str(twin_fmu))
    assert md.generationTool.startswith("PythonFMU")
    assert md.coSimulation.modelIdentifier == "VehicleDynamics"
    assert md.modelExchange is None  # pythonfmu builds Co-Simulation only
    assert validate_fmu(str(twin_fmu)) == []


def test_twin_has_the_c_fmus_interface(twin_fmu):
    """Every input, parameter, calculated parameter and output of the C FMU exists in the
    twin with the same causality, variability, initial, type, unit and start value."""
    c = {v.name: v for v in fmpy.read_model_description(str(fmu_path("VehicleDynamics"))).modelVariables}
    t = {v.name: v for v in fmpy.read_model_description(str(twin_fmu)).modelVariables}
    for name in CONTRACT_INPUTS + CONTRACT_OUTPUTS + SCENARIO_PARAMETERS:
        assert name in c and name in t, name
    for name, v in c.items():
        if v.causality not in ("input", "output", "parameter", "calculatedParameter"):
            continue
        assert name in t, f"twin lacks {name}"
        w = t[name]
        assert (w.causality, w.variability, w.initial, w.type, w.unit) == \
               (v.causality, v.variability, v.initial, v.type, v.unit), name
        if v.start is not None:
            assert float(w.start) == float(v.start), name
    c_sv = {v.name for v in fmpy.read_model_description(str(fmu_path("VehicleDynamics"))).modelVariables
            if v.causality == "parameter"}
    assert {n for n, v in t.items() if v.causality == "parameter"} == c_sv


ALONE_CASES = {
    # the brief's case: constant torques, wet rail, start 5 m/s (rolling without slip)
    "wet_constant_torque": dict(v_start=5.0, omega_w_start=5.0 / R0, torque_1=500.0, torque_2=500.0, rail_condition=1),
    # per-unit adhesion on low rail, gradient, curve and brake
    "per_unit_low_grade_curve_brake": dict(v_start=5.0, omega_w_start=5.0 / R0, torque_1=200.0, torque_2=200.0,
                                           rail_condition=2, adhesion_variant=1, v_slip_min=1.0,
                                           gradient=2.0, curve_radius=300.0, f_brake=2000.0),
    # rigid option with the literal Eq 11 load, downhill, large-radius curve
    "rigid_literal_load": dict(v_start=5.0, omega_w_start=14.0, torque_1=800.0, torque_2=800.0, rail_condition=0,
                               dynamics_option=1, normal_load_option=1, gradient=-5.0, curve_radius=500.0),
}
ALONE_OUTPUTS = CONTRACT_OUTPUTS + ["e_motor_in", "e_slip", "e_kinetic", "e_loss", "lambda_opt"]


@pytest.mark.parametrize("case", list(ALONE_CASES), ids=list(ALONE_CASES))
def test_twin_alone_agrees_with_c_fmu(twin_fmu, case):
    """5 s in fmpy, communication step 0.01 s (40 ode5 sub-steps of 2.5e-4 s in both)."""
    sv = ALONE_CASES[case]
    kw = dict(start_time=0.0, stop_time=5.0, step_size=0.01, output_interval=0.01, start_values=sv,
              output=ALONE_OUTPUTS, fmi_type="CoSimulation")
    ref = fmpy.simulate_fmu(str(fmu_path("VehicleDynamics")), logger=_log_message, **kw)
    twin = fmpy.simulate_fmu(str(twin_fmu), logger=_log_message, **kw)
    assert len(twin) == len(ref) == 501
    # the initial outputs follow the equations (Eq 6 to 9) in both
    roll, aero, grad, curve = resistance(sv["v_start"], sv.get("gradient", 0.0), sv.get("curve_radius", 0.0))
    for res in (ref, twin):
        assert res["v"][0] == sv["v_start"] and res["omega_w"][0] == sv["omega_w_start"]
        assert res["f_roll"][0] == pytest.approx(roll, rel=1e-12)
        assert res["f_aero"][0] == pytest.approx(aero, rel=1e-12)
        assert res["f_grad"][0] == pytest.approx(grad, rel=1e-12, abs=1e-9)
        assert res["f_curve"][0] == pytest.approx(curve, rel=1e-12, abs=1e-9)
        eta = 0.98 if sv.get("dynamics_option") == 1 else 1.0   # gear efficiency in the rigid option only
        assert res["f_traction"][0] == pytest.approx((sv["torque_1"] + sv["torque_2"]) * NG * eta / R0, rel=1e-12)
    # the vehicle moved: a non-trivial run
    assert abs(ref["v"][-1] - sv["v_start"]) > 0.1
    worst = {}
    for name in ALONE_OUTPUTS:
        scale = max(np.max(np.abs(ref[name])), 1e-12)
        worst[name] = float(np.max(np.abs(twin[name] - ref[name])) / scale)
    bad = {k: d for k, d in worst.items() if not d <= TOL_ALONE}
    assert not bad, f"twin differs from the C FMU beyond {TOL_ALONE}: {bad}"


# ---- paper scenario 2 with the vehicle swapped by one line ---------------------------

@pytest.fixture(scope="module")
def paper2_runs(twin_fmu):
    """Paper scenario 2 as shipped, and the same file with one line changed."""
    measured = twin_comparison(twin_fmu)  # the figures of docs/interop.md (tools/docs_numbers.py)
    original = measured.original
    assert original.count(ORIGINAL_LINE) == 1, "the vehicle's fmu line of paper2.json changed"
    swapped = measured.scenario.read_text()
    changed = [ln for ln in difflib.unified_diff(original.splitlines(), swapped.splitlines(), lineterm="", n=0)
               if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    system = orchestrator.api.prepare(measured.scenario)
    return dict(changed=changed, system=system, ref=measured.ref, twin=measured.twin, agreement=measured.agreement)


def test_the_swap_is_one_line_and_loads_the_twin(paper2_runs):
    original_line = next(ln for ln in (SCENARIO_DIR / "paper2.json").read_text().splitlines()
                         if ORIGINAL_LINE in ln)
    assert paper2_runs["changed"] == ["-" + original_line,
                                      "+" + original_line.replace(ORIGINAL_LINE, SWAPPED_LINE)]
    vehicle = paper2_runs["system"].components["vehicle"]
    assert vehicle.md.generationTool.startswith("PythonFMU")
    assert vehicle.interface == "cs"


def test_paper2_with_the_twin_gives_the_c_fmus_results(paper2_runs):
    ref, twin = paper2_runs["ref"], paper2_runs["twin"]
    assert ref.complete, ref.error
    assert twin.complete, twin.error
    assert twin.data.index[-1] == pytest.approx(30.0)
    assert np.array_equal(twin.data.index.to_numpy(), ref.data.index.to_numpy())
    assert set(paper2_runs["agreement"]) == {"vehicle.v", "vehicle.omega_w", "vehicle.slip"}
    for col, diff in paper2_runs["agreement"].items():
        assert diff <= TOL_SWAP, f"{col}: max relative difference {diff:.3g} > {TOL_SWAP}"
    # the rail condition reached the twin: its lambda_opt is Eq 20 of each window's condition
    d = twin.data
    for cond, (t0, t1) in {0: (0, 10), 1: (10, 20), 2: (20, 30)}.items():
        w = d[(d.index >= t0 + 0.1) & (d.index < t1)]
        assert np.allclose(w["vehicle.lambda_opt"], lambda_star(*TABLE1[cond]), rtol=1e-12, atol=0)
