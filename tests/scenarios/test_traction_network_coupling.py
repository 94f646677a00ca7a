"""TractionNetwork coupled to paper scenario 1's vehicle (orchestrator/scenarios/network/
paper1_on_line.json) at a 1 ms exchange step: the network's Thevenin equivalent per train
(u_oc, r_th, i_min) feeds PowerSupply (u_line, r_source, i_line_min), which takes its line
current against it.

The hard case is the scenario alone: its braking train on a line of diode rectifiers with
no other train, where no regenerated current can flow; the pantograph side must then rise
to what the braking chopper holds (v_chopper_on 880 V to v_chopper_full 900 V) without
oscillating. With a neighbour drawing 400 A the line takes up to that much of it."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import orchestrator

SCENARIO = Path(orchestrator.__file__).resolve().parent / "scenarios" / "network" / "paper1_on_line.json"
NEIGHBOUR_A = 400.0                  # the scenario's neighbour_current signal
V_CHOPPER = (880.0, 900.0)           # PowerSupply.v_chopper_on, v_chopper_full (defaults)
BRAKING = (230.0, 264.0)             # paper scenario 1 brakes from 225 s to standstill at 265 s


@pytest.fixture(scope="module")
def alone(tmp_path_factory):
    return orchestrator.run(SCENARIO, out_dir=tmp_path_factory.mktemp("alone"), plots=False)


@pytest.fixture(scope="module")
def with_neighbour(tmp_path_factory):
    return orchestrator.run(SCENARIO, out_dir=tmp_path_factory.mktemp("neighbour"), plots=False,
                            overrides=["network.n_trains=2"])


def window(result, t0, t1):
    d = result.data
    return d[(d.index >= t0) & (d.index <= t1)]


@pytest.mark.slow
def test_braking_alone_on_a_blocked_line_is_held_by_the_chopper(alone):
    assert alone.complete, alone.error
    d = window(alone, *BRAKING)
    # the rectifiers block and nothing else draws: the line can take no current
    assert (d["network.i_min_1"] == 0.0).all()
    assert d["supply.i_line"].min() >= -0.01
    # nothing returned over the run: the hold at i_line_min = 0 relaxes an overshoot of a
    # sub-step with the line's time constant L1/(R1 + r_th), a few J against the MJ burnt
    assert alone["supply.e_regen"].iloc[-1] < 1e-5 * alone["supply.e_brake_resistor"].iloc[-1]
    # the DC link rises to the chopper's band and stays there: no oscillation (once in the
    # band it never leaves it, and it moves monotonically but for the braking demand's
    # own changes: fewer than 20 turning points in 34 s of 20 ms samples)
    v = d["supply.v_dc"].to_numpy()
    assert V_CHOPPER[0] - 1.0 <= v.min() and v.max() <= V_CHOPPER[1]
    turns = int(np.sum(np.diff(np.sign(np.diff(v))) != 0))
    assert turns < 20, turns
    assert alone["supply.e_brake_resistor"].iloc[-1] > 1e6


@pytest.mark.slow
def test_a_motoring_neighbour_takes_the_regenerated_current(alone, with_neighbour):
    assert with_neighbour.complete, with_neighbour.error
    d = window(with_neighbour, *BRAKING)
    # the line takes at most what the neighbour draws
    assert d["network.i_min_1"].to_numpy() == pytest.approx(np.full(len(d), -NEIGHBOUR_A), abs=1e-9)
    assert d["supply.i_line"].min() >= -NEIGHBOUR_A - 0.5
    # paper 1's braking regenerates less than the neighbour's 400 A, so the line takes
    # all of it: the chopper never conducts, the DC link stays below it, and the energy
    # the train burnt alone is returned instead
    assert d["supply.i_line"].min() > -NEIGHBOUR_A
    assert d["supply.v_dc"].max() < V_CHOPPER[0]
    burnt_alone = alone["supply.e_brake_resistor"].iloc[-1]
    assert with_neighbour["supply.e_brake_resistor"].iloc[-1] < 1e-3 * burnt_alone
    assert with_neighbour["supply.e_regen"].iloc[-1] > 0.5 * burnt_alone


@pytest.mark.slow
def test_motoring_follows_the_thevenin_equivalent(alone):
    """While motoring, the network's pantograph voltage for the current PowerSupply draws
    is its Thevenin equivalent's: u_1 = u_oc_1 - r_th_1 i_line (the network is linear at
    fixed diode states), and r_th_1 is R_eq of two 0.033 Ohm substations 5 km apart seen
    from the train's position (0.149 Ohm/km)."""
    d = window(alone, 5.0, 60.0)
    u = d["network.u_1"].to_numpy()
    i = d["network.i_line_1"].to_numpy()
    assert u == pytest.approx(d["network.u_oc_1"].to_numpy() - d["network.r_th_1"].to_numpy() * i, abs=1e-6)
    x_km = d["vehicle.x"].to_numpy() / 1000.0
    r = 0.149
    r_eq = (0.033 + r * x_km) * (0.033 + r * (5.0 - x_km)) / (2 * 0.033 + r * 5.0)
    # the network sees the position of the previous exchange: within 1 ms of travel
    assert d["network.r_th_1"].to_numpy() == pytest.approx(r_eq, rel=1e-4)
