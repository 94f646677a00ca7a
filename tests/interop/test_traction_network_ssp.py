"""TractionNetwork alone in libcosim through a System Structure Package: a scenario of the
network with two trains in power mode whose positions and powers are signal tables
(exported as a SignalSource component of the package, orchestrator/ssp/writer.py) is
written as an .ssp and run in libcosim (tools/agreement/ssp_runners.py, its own process) as it
is. Both masters step the same FMUs with the same values (a Jacobi scheme at the same
step, the tables in SignalSource in both), so the outputs agree to rounding; the run goes
through motoring, the traction limitation (1.2 MW), regeneration with blocked rectifiers
and the clamp, and back."""
from __future__ import annotations

import numpy as np
import pytest

from orchestrator import run
from orchestrator.api import export_ssp
from orchestrator.ssp import load_ssp

from tools.agreement import run_tool

STEP = 0.01
SCENARIO = {
    "name": "network_alone", "description": "TractionNetwork alone, two trains in power mode",
    "start_time_s": 0.0, "stop_time_s": 4.0,
    "components": {"network": {"fmu": "TractionNetwork", "parameters": {"train_mode": 1, "n_trains": 2}}},
    "connections": [],
    "signals": {
        "x1": {"type": "time_table", "unit": "m", "interpolation": "linear", "time_s": [0, 4],
               "values": [500.0, 4500.0], "to": ["network.x_1"]},
        "p1": {"type": "time_table", "unit": "W", "interpolation": "step", "time_s": [0, 1, 2, 3],
               "values": [0.8e6, 1.2e6, -0.5e6, 0.3e6], "to": ["network.p_1"]},
        "x2": {"type": "constant", "unit": "m", "value": 3000.0, "to": ["network.x_2"]},
        "p2": {"type": "time_table", "unit": "W", "interpolation": "linear", "time_s": [0, 4],
               "values": [-0.9e6, 0.6e6], "to": ["network.p_2"]}},
    "algorithm": {"method": "jacobi", "step_s": STEP},
    "recording": {"variables": "outputs", "decimation": 1},
}
OBSERVE = ["network.u_1", "network.u_2", "network.p_line_1", "network.p_brake_resistor_2",
           "network.i_substation_1", "network.e_substations"]


def test_network_alone_in_libcosim_via_ssp(tmp_path):
    ssp = export_ssp(SCENARIO, tmp_path / "network_alone.ssp")
    reference = run(load_ssp(ssp, signal_sources="fmu"), plots=False)
    assert reference.complete, reference.error
    res, log = run_tool("libcosim", {"ssp": str(ssp), "step_s": STEP, "stop_s": 4.0, "observe": OBSERVE,
                                     "sample_every": 1})
    assert res is not None and res["ok"], log[-2000:]
    assert "[error]" not in log and "[fatal]" not in log, log[-2000:]
    t = np.array(res["time"])
    d = reference.data
    assert (d["network.converged"] == 1).all()
    for name in OBSERVE:
        r = np.interp(t, d.index.values, d[name].values)
        got = np.array(res["values"][name])
        assert np.max(np.abs(got - r)) <= 1e-9 * np.max(np.abs(r)), name
    # the run went through the cases it is meant to: limitation, clamp with the resistor
    assert d["network.u_1"].min() < 650.0 and d["network.u_1"].max() >= 900.0
    assert d["network.p_brake_resistor_2"].max() > 1e5
