"""Operating points that exercise each FMU on its own (constant inputs, start values),
shared by the conformance tests and the CS/ME agreement measurement. Chosen so every
model moves through its dynamics within a short stop time: pre-charge in PowerSupply,
current and field loops in MotorGroup, slip and resistance in VehicleDynamics, the
traction loop in SlipController, a timetabled departure and acceleration in Driver,
linear and step tables (time events) in SignalSource, the energy integrals of a loaded
line in TractionNetwork."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Exercise:
    stop_time: float
    step: float
    start_values: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)   # constant inputs, name -> value
    outputs: tuple = ()


EXERCISES = {
    "PowerSupply": Exercise(
        stop_time=1.5, step=1e-3,
        start_values={"v_dc_start": 0.0},
        inputs={"u_line": 750.0, "i_load_1": 0.0, "i_load_2": 0.0},
        outputs=("v_dc", "i_line", "e_line", "p_line"),
    ),
    "MotorGroup": Exercise(
        stop_time=1.0, step=1e-3,
        inputs={"v_dc": 750.0, "omega_m": 30.0, "torque_ref": 1500.0},
        outputs=("torque", "i_a", "i_f", "phi", "e_b", "i_dc"),
    ),
    "VehicleDynamics": Exercise(
        stop_time=2.0, step=1e-3,
        start_values={"v_start": 5.0, "omega_w_start": 5.0 / 0.34},
        inputs={"torque_1": 800.0, "torque_2": 800.0, "f_brake": 0.0, "gradient": 2.0,
                "curve_radius": 0.0, "rail_condition": 1},
        outputs=("v", "x", "omega_w", "slip", "mu", "f_adhesion", "f_resistance"),
    ),
    "SlipController": Exercise(
        stop_time=2.0, step=1e-3,
        # x_vw1 starts off the input so the wheel-speed filter (a_meas) has a transient
        start_values={"x_vw1": -0.5},
        inputs={"v_ref": 6.0, "v": 5.0, "omega_w": 5.0 / 0.34, "torque_max": 3000.0, "rail_condition": 0},
        outputs=("torque_ref", "a_ref", "a_meas", "lambda_opt", "slip_error"),
    ),
    # standing at stop 1 (x = 0, v = 0 within its window), the timetabled departure a
    # time event off the communication grid, then the acceleration ramp towards the
    # 10 m/s limit (v_ref rises at a_accel = 1 m/s2 for 1.5 s)
    "Driver": Exercise(
        stop_time=2.0, step=1e-3,
        start_values={"n_stops": 2, "stop1_x": 0.0, "stop1_dwell": 0.2, "stop1_departure": 0.5005,
                      "stop2_x": 500.0, "stop2_departure": 100.0, "limit1_v": 10.0},
        inputs={"x": 0.0, "v": 0.0},
        outputs=("v_ref", "v_accel"),
    ),
    # channel 1 a linear time table, channel 2 a step time table with breakpoints off
    # the communication grid (time events inside a step), channel 3 a step table over
    # the position input x (constant here, so y3 stays 20)
    "SignalSource": Exercise(
        stop_time=1.0, step=1e-3,
        start_values={
            "ch1_n": 4, "ch1_x1": 0.0, "ch1_x2": 0.3, "ch1_x3": 0.8, "ch1_x4": 1.5,
            "ch1_y1": 0.0, "ch1_y2": 2.0, "ch1_y3": -1.0, "ch1_y4": 4.0,
            "ch2_n": 3, "ch2_interpolation": 1, "ch2_x1": 0.0, "ch2_x2": 0.2505, "ch2_x3": 0.7505,
            "ch2_y1": 1.0, "ch2_y2": 3.0, "ch2_y3": 2.0,
            "ch3_n": 3, "ch3_axis": 1, "ch3_interpolation": 1, "ch3_x1": 0.0, "ch3_x2": 2.0, "ch3_x3": 5.0,
            "ch3_y1": 10.0, "ch3_y2": 20.0, "ch3_y3": 30.0,
        },
        inputs={"x": 3.0},
        outputs=("y1", "y2"),
    ),
    # power mode, a motoring and a regenerating train between the default two 790 V
    # substations 5 km apart: quasi-static outputs are constant, the energy integrals move
    "TractionNetwork": Exercise(
        stop_time=1.0, step=1e-3,
        start_values={"train_mode": 1, "n_trains": 2},
        inputs={"x_1": 1500.0, "p_1": 0.8e6, "x_2": 3500.0, "p_2": -0.3e6},
        outputs=("e_substations", "e_loss_conductors", "e_substation_1", "e_traction"),
    ),
}


def input_signal(ex: Exercise, md) -> np.ndarray | None:
    """Constant inputs as the structured array fmpy.simulate_fmu takes."""
    if not ex.inputs:
        return None
    types = {v.name: v.type for v in md.modelVariables}
    dtype = [("time", np.float64)] + [
        (n, np.float64 if types[n] in ("Real", "Float64") else np.int32) for n in ex.inputs
    ]
    sig = np.zeros(2, dtype=dtype)
    sig["time"] = [0.0, ex.stop_time]
    for n, value in ex.inputs.items():
        sig[n] = value
    return sig
