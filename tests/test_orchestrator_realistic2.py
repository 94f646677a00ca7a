"""realistic2: the super-twisting slip control of scenario 2 (Eq 19-21) driving the
real drive: two MotorGroups on the PowerSupply, the torque limited to what a group
can give (torque_max) and to the rated 150 kW per group, per-unit adhesion
(docs/design.md, decision 4), 0.5 % initial creep, dry -> wet (10 s) -> low (20 s).
Expected values from Eq 12 and Eq 20 with Table 1's per-unit curve, computed here."""
from __future__ import annotations

import math

import numpy as np
import pytest

import orchestrator

#: Table 1 Burckhardt parameters, per-unit variant: alpha2, alpha3 times 100
PER_UNIT = {0: (0.4048, 201.48, 7.51), 1: (0.1417, 201.48, 2.63), 2: (0.0405, 201.47, 0.75)}
WINDOWS = {0: (0.0, 10.0), 1: (10.0, 20.0), 2: (20.0, 30.0)}
P_RATED = 150e3        # W per group (two 75 kW motors)
NG, R0 = 6.92, 0.34
#: stated in the README: settling time and band of the slip around lambda*
SETTLE_S, SLIP_BAND = 3.0, 0.02
POWER_MARGIN = 0.01    # the 20 Hz current loop lags the falling power limit


def lambda_star(a1, a2, a3):
    """Eq 20."""
    return (math.log(a1 * a2) - math.log(a3)) / a2


@pytest.fixture(scope="module")
def realistic2(tmp_path_factory):
    return orchestrator.run("realistic2", out_dir=tmp_path_factory.mktemp("realistic2"), plots=False)


def window(result, cond, settle_s):
    t0, t1 = WINDOWS[cond]
    d = result.data
    return d[(d.index >= t0 + settle_s) & (d.index < t1)]


def test_realistic2_runs_complete(realistic2):
    assert realistic2.complete, realistic2.error
    assert realistic2.data.index[-1] == pytest.approx(30.0)


def test_motor_power_stays_within_the_rating(realistic2):
    d = realistic2.data
    for m in ("motor_1", "motor_2"):
        assert d[f"{m}.p_mech"].max() <= P_RATED * (1 + POWER_MARGIN)
    # and the vehicle stays a tram: no runaway (paper2 reaches 34 m/s)
    assert d["vehicle.v"].max() < 20.0


@pytest.mark.parametrize("cond", [0, 1, 2], ids=["dry", "wet", "low"])
def test_slip_held_at_lambda_star_or_the_drive_at_its_rating(realistic2, cond):
    """After SETTLE_S in each window either the slip is within SLIP_BAND of the
    per-unit lambda* (the adhesion limits the torque) or the groups give their rated
    power with the slip below lambda* (the drive limits it). Dry and wet rail: the
    rated power is less than the adhesion allows at these speeds; low rail: the slip
    controller holds lambda*."""
    lam = lambda_star(*PER_UNIT[cond])
    w = window(realistic2, cond, SETTLE_S)
    assert w["controller.lambda_opt"].to_numpy() == pytest.approx(lam, rel=1e-9)
    slip = w["vehicle.slip"].to_numpy()
    at_lambda = np.abs(slip - lam) <= SLIP_BAND * lam
    power = w["motor_1.torque"].to_numpy() * w["vehicle.omega_m"].to_numpy()
    at_rating = (power >= P_RATED * (1 - POWER_MARGIN)) & (slip < lam)
    assert np.all(at_lambda | at_rating)
    if cond == 2:
        assert np.all(at_lambda)


def test_low_rail_adhesion_is_the_peak_of_the_curve(realistic2):
    """On low rail the slip sits at lambda*, so mu is the curve's peak mu(lambda*) (Eq 12)."""
    a1, a2, a3 = PER_UNIT[2]
    lam = lambda_star(a1, a2, a3)
    mu_peak = a1 * (1 - math.exp(-a2 * lam)) - a3 * lam
    w = window(realistic2, 2, SETTLE_S)
    assert w["vehicle.mu"].to_numpy() == pytest.approx(mu_peak, rel=1e-3)
