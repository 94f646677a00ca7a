"""realistic2: the super-twisting slip control of scenario 2 (Eq 19-21) driving the
real drive: two MotorGroups on the PowerSupply, the torque limited to what a group
can give (torque_max) and to the rated 150 kW per group, per-unit adhesion
(docs/design.md, decision 4), 0.5 % initial creep at 1.5 m/s, dry (0-5 s) -> wet
(5-10 s) -> low (10-20 s). Expected values from Eq 12 and Eq 20 with Table 1's
per-unit curve, decision 1's normal load and the drive's static limit
(orchestrator/traction/drive_limits.py), computed here."""
from __future__ import annotations

import math

import numpy as np
import pytest

import orchestrator
from orchestrator.traction.drive_limits import DriveParameters, motoring_limit

#: Table 1 Burckhardt parameters, per-unit variant: alpha2, alpha3 times 100
PER_UNIT = {0: (0.4048, 201.48, 7.51), 1: (0.1417, 201.48, 2.63), 2: (0.0405, 201.47, 0.75)}
WINDOWS = {0: (0.0, 5.0), 1: (5.0, 10.0), 2: (10.0, 20.0)}
P_RATED = 150e3        # W per group (two 75 kW motors)
NG, R0, BM = 6.92, 0.34, 2.0
JEQV = 6.8144          # kg.m2, after Eq 10 with Table 1
M_STC = 64072.0        # kg, Eq 4 with Table 1
K0, K1, K2 = 1203.4, 21.9086, 5.184  # Eq 6, 7
N_DRIVEN = 4 / 6 * M_STC * 9.81      # decision 1: 4 motored axles of 6
V_DC = 750.0
#: stated in docs/scenarios.md: after SETTLE_S[cond] in each adhesion-limited window the slip
#: is within SLIP_BAND of the per-unit lambda*. Wet: the Eq 19 torque has risen on dry
#: to near the wet peak's and reaches it from below; low: the wheel first spins up past
#: lambda* (the wet torque is 3.4 times the low peak's) and comes back.
SETTLE_S = {1: 2.5, 2: 5.0}
SLIP_BAND = 0.01
POWER_MARGIN = 0.01    # the 20 Hz current loop lags the falling power limit


def lambda_star(a1, a2, a3):
    """Eq 20."""
    return (math.log(a1 * a2) - math.log(a3)) / a2


def mu_star(cond):
    """Eq 12 at Eq 20's lambda*: the peak of the per-unit curve."""
    a1, a2, a3 = PER_UNIT[cond]
    lam = lambda_star(a1, a2, a3)
    return a1 * (1 - math.exp(-a2 * lam)) - a3 * lam


def group_power_at_peak(cond, v):
    """Per-group motor power holding the slip at lambda* at speed v: the shaft torque
    of Eq 10 at constant slip, (F_a r0/ng + Bm omega_w + Jeqv ng domega_w/dt)/2 with
    F_a = mu* N and the vehicle accelerating at (F_a - F_R)/m_stc, times ng*omega_w."""
    lam = lambda_star(*PER_UNIT[cond])
    f_a = mu_star(cond) * N_DRIVEN
    omega_w = (1 + lam) * v / R0
    accel = (f_a - (K0 + K1 * v + K2 * v * v)) / M_STC
    torque = (f_a * R0 / NG + BM * omega_w + JEQV * NG * (1 + lam) * accel / R0) / 2
    return torque * NG * omega_w


@pytest.fixture(scope="module")
def realistic2(tmp_path_factory):
    return orchestrator.run("realistic2", out_dir=tmp_path_factory.mktemp("realistic2"), plots=False)


def window(result, cond, settle_s):
    t0, t1 = WINDOWS[cond]
    d = result.data
    return d[(d.index >= t0 + settle_s) & (d.index < t1)]


def test_realistic2_runs_complete(realistic2):
    assert realistic2.complete, realistic2.error
    assert realistic2.data.index[-1] == pytest.approx(20.0)


def test_motor_power_stays_within_the_rating(realistic2):
    d = realistic2.data
    for m in ("motor_1", "motor_2"):
        assert d[f"{m}.p_mech"].max() <= P_RATED * (1 + POWER_MARGIN)
    # and the vehicle stays a tram: no runaway (paper2 reaches 34 m/s)
    assert d["vehicle.v"].max() < 10.0


def test_the_windows_are_adhesion_limited_on_wet_and_low_rail(realistic2):
    """The design of the scenario (decision 25): on wet and low rail the rated power
    exceeds what holding lambda* asks at every speed the vehicle reaches in the
    window, and so does the drive's torque limit; on dry rail no speed qualifies, the
    drive's largest torque gives less than the dry peak mu* N at the rim."""
    p = DriveParameters(Rq=0.1128)
    for cond in (1, 2):
        w = window(realistic2, cond, 0.0)
        v_top = w["vehicle.v"].max()
        assert group_power_at_peak(cond, v_top) < P_RATED
        omega_m = NG * (1 + lambda_star(*PER_UNIT[cond])) * v_top / R0
        assert motoring_limit(p, omega_m, V_DC).torque > group_power_at_peak(cond, v_top) / omega_m
    largest = max(motoring_limit(p, NG * v / R0, V_DC).torque for v in np.linspace(0.1, 30.0, 300))
    assert 2 * largest * NG / R0 < mu_star(0) * N_DRIVEN


@pytest.mark.parametrize("cond", [1, 2], ids=["wet", "low"])
def test_slip_held_at_lambda_star(realistic2, cond):
    """After SETTLE_S in the window the slip is within SLIP_BAND of the per-unit
    lambda* of Eq 20 (the adhesion limits the torque), and mu is the curve's peak
    mu(lambda*) of Eq 12."""
    lam = lambda_star(*PER_UNIT[cond])
    w = window(realistic2, cond, SETTLE_S[cond])
    assert w["controller.lambda_opt"].to_numpy() == pytest.approx(lam, rel=1e-9)
    slip = w["vehicle.slip"].to_numpy()
    assert np.max(np.abs(slip - lam)) <= SLIP_BAND * lam
    assert w["vehicle.mu"].to_numpy() == pytest.approx(mu_star(cond), rel=1e-3)


def test_dry_rail_slip_stays_below_lambda_star(realistic2):
    """Dry rail (0-5 s): the slip stays below lambda*, the torque below the drive's
    limit and the rating; the Eq 19 torque rises from zero through the window."""
    lam = lambda_star(*PER_UNIT[0])
    w = window(realistic2, 0, 0.0)
    assert np.all(w["vehicle.slip"].to_numpy() < lam)
    torque = w["motor_1.torque"].to_numpy()
    assert np.all(torque < w["motor_1.torque_max"].to_numpy())
    assert np.all(w["motor_1.p_mech"].to_numpy() < P_RATED)
    assert torque[-1] > 2 * torque[len(torque) // 10]
