"""The default solver_step of each FMU (chosen from the model's eigenvalues, see each
parameter's description) gives the results of a ten times smaller step.

Each paper scenario is run with the defaults and, per FMU, again with that FMU's
solver_step (PowerSupply: also solver_step_precharge) divided by ten. Every Real
output of the FMU's components must agree within TOLERANCES, relative to the
largest magnitude the output reaches in the run (at least FLOOR, for outputs that
stay near zero); a Boolean or Integer output (a mode: conducting, reversal_phase)
switches at event times that move with the step, so it may differ at no more than
DISCRETE_SAMPLES recorded samples. PowerSupply's pre-charge, which no paper scenario
runs (they start charged), is checked on the FMU alone.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

import orchestrator
from orchestrator.fmus import fmu_path

#: Components of each FMU in the scenarios.
COMPONENTS = {
    "paper1": {"PowerSupply": ["supply"], "MotorGroup": ["motor_1", "motor_2"],
               "VehicleDynamics": ["vehicle"], "SlipController": ["controller"]},
    "paper2": {"VehicleDynamics": ["vehicle"], "SlipController": ["controller"]},
}

#: Largest |default - fine| / max(max |fine|, FLOOR) over the FMU's Real outputs.
#: Measured: paper1 PowerSupply 9.6e-8 (e_inductor), MotorGroup 1.2e-4 (i_a, 0.034 A
#: around the mode switches), VehicleDynamics 9.3e-9, SlipController 4e-9; paper2
#: VehicleDynamics 4.9e-3 (p_motor) and SlipController 1.8e-3 (torque_ref): the
#: super-twisting slip control at the adhesion peak amplifies any change of the
#: trajectory (libcosim's nanosecond times alone move omega_w by 2e-4 rad/s), and the
#: vehicle's step there is its unchanged 0.25 ms. Bounds about twice to five times the
#: measured values.
TOLERANCES = {
    ("paper1", "PowerSupply"): 5e-7,
    ("paper1", "MotorGroup"): 5e-4,
    ("paper1", "VehicleDynamics"): 5e-8,
    ("paper1", "SlipController"): 2e-8,
    ("paper2", "VehicleDynamics"): 1e-2,
    ("paper2", "SlipController"): 5e-3,
}
FLOOR = 1e-3
#: Measured: 2 samples of 13501 (MotorGroup conducting, as the vehicle comes to rest at
#: 265.3 s in paper1); every other mode output identical.
DISCRETE_SAMPLES = 4


def solver_steps(model: str) -> dict[str, float]:
    """The FMU's solver-step parameters and their defaults."""
    md = read_model_description(str(fmu_path(model)))
    return {v.name: float(v.start) for v in md.modelVariables if v.name.startswith("solver_step")}


def outputs(model: str) -> dict[str, str]:
    """The FMU's outputs and their types."""
    md = read_model_description(str(fmu_path(model)))
    return {v.name: v.type for v in md.modelVariables if v.causality == "output"}


@pytest.fixture(scope="module")
def default_runs():
    return {}


def run_with(scenario: str, overrides: list[str]):
    r = orchestrator.run(scenario, overrides=overrides, plots=False)
    assert r.complete
    return r.data


def differences(coarse, fine, comps, model) -> tuple[dict[str, float], dict[str, int]]:
    """Per Real output its relative difference, per discrete output the number of
    samples at which it differs."""
    real, discrete = {}, {}
    for comp in comps:
        for name, kind in outputs(model).items():
            col = f"{comp}.{name}"
            ref = fine[col].to_numpy(dtype=float)
            got = coarse[col].to_numpy(dtype=float)
            if kind == "Real":
                real[col] = float(np.max(np.abs(got - ref))) / max(float(np.max(np.abs(ref))), FLOOR)
            else:
                discrete[col] = int(np.count_nonzero(got != ref))
    return real, discrete


@pytest.mark.slow
@pytest.mark.parametrize("scenario, model", list(TOLERANCES), ids=[f"{s}-{m}" for s, m in TOLERANCES])
def test_default_solver_step_agrees_with_a_ten_times_smaller_one(scenario, model, default_runs):
    if "MotorGroup" in COMPONENTS[scenario]:
        try:
            fmu_path("MotorGroup")
        except FileNotFoundError as e:
            pytest.skip(f"needs the MotorGroup FMU: {e}")
    if scenario not in default_runs:
        default_runs[scenario] = run_with(scenario, [])
    comps = COMPONENTS[scenario][model]
    fine_steps = [f"{c}.{name}={value / 10}" for c in comps for name, value in solver_steps(model).items()]
    fine = run_with(scenario, fine_steps)
    real, discrete = differences(default_runs[scenario], fine, comps, model)
    worst = max(real, key=real.get)
    assert real[worst] < TOLERANCES[(scenario, model)], f"{worst}: {real[worst]:.3g}"
    assert all(n <= DISCRETE_SAMPLES for n in discrete.values()), discrete


#: The pre-charge case: every Real output within 1e-6 of its range (measured at most
#: 3.9e-7, e_inductor), except e_regen, the integral of max(0, -u_line*i_line), whose
#: integrand has a kink where the ringing line current changes sign, so ode5 is of low
#: order there: measured 1.8e-4 (0.14 J of 768 J).
PRECHARGE_TOLERANCES = {"e_regen": 1e-3}


@pytest.mark.slow
def test_powersupply_precharge_default_step_agrees_with_a_ten_times_smaller_one():
    """Pre-charge from an empty capacitor (v_dc_start = 0), the contactor closing at
    1 s, then a load step of 2 x 400 A at 1.5 s."""
    path = str(fmu_path("PowerSupply"))
    steps = solver_steps("PowerSupply")
    sig = np.array([(0.0, 750.0, 0.0, 0.0), (1.5, 750.0, 0.0, 0.0), (1.5, 750.0, 400.0, 400.0),
                    (3.0, 750.0, 400.0, 400.0)],
                   dtype=[("time", float), ("u_line", float), ("i_load_1", float), ("i_load_2", float)])
    reals = [name for name, kind in outputs("PowerSupply").items() if kind == "Real"]

    def sim(factor):
        start = {"v_dc_start": 0.0, **{name: value * factor for name, value in steps.items()}}
        return simulate_fmu(path, stop_time=3.0, step_size=1e-3, output_interval=1e-3, input=sig,
                            start_values=start, output=reals)

    coarse, fine = sim(1.0), sim(0.1)
    # the pre-charge ran: from 0 V to the line voltage through the charging resistor
    assert fine["v_dc"][0] < 50.0 and fine["v_dc"][1499] > 700.0
    for name in reals:
        scale = max(float(np.max(np.abs(fine[name]))), FLOOR)
        d = float(np.max(np.abs(coarse[name] - fine[name]))) / scale
        assert d < PRECHARGE_TOLERANCES.get(name, 1e-6), f"{name}: {d:.3g}"
