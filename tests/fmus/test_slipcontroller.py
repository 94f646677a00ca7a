"""Physics and bad-input tests of the SlipController FMU on its own (no orchestrator).

Expected values are computed here from the paper's equations (Uyulan et al. 2017:
Eq 5, 10, 11, 12, 19, 20, 21) and Table 1, never copied from a run of the FMU. Plants
that the controller needs (wheelset, vehicle) are integrated here in Python.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from orchestrator.fmus import fmu_path

# ---- Table 1 ---------------------------------------------------------------------
N_WS, M_BOGIE, L_SETS = 2, 3, 4
NG = 6.92
G = 9.81
MR, MW, MX, MVB, MB, MPASS, MBR, MG = 120.0, 214.0, 157.0, 32000.0, 2500.0, 20000.0, 57.0, 60.0
RR, R0 = 0.121, 0.34
JW, JG, JBR, JX = 148.304, 0.014, 0.0022, 9.0746
K0, K1, K2 = 1203.4, 21.9086, 5.184
BM = 2.0
BURCKHARDT = {  # rail_condition: (alpha1, alpha2, alpha3), Table 1
    0: (0.4048, 2.0148, 0.0751),
    1: (0.1417, 2.0148, 0.0263),
    2: (0.0405, 2.0147, 0.0075),
}
GAMMA1, GAMMA2, ALPHA, BETA = 400.0, 80.0, 0.6, 0.2

# Derived (text after Eq 3 and Eq 10, Eq 4)
JM = 0.5 * MR * RR**2 * L_SETS
JEQV = JM + JG + (JW + JBR + JX) / NG**2
M_STC = MPASS + MVB + N_WS * M_BOGIE * (2 * MW + MX + MBR) + 3 * MB + (MR + MG) * L_SETS
# No-slip limit of the two-DOF model (docs/design.md, decision 2): (m_stc + Jeqv*ng^2/r0^2)*a = Te*ng/r0 - F
M_LOOP = M_STC + JEQV * NG**2 / R0**2
F_NORMAL = L_SETS / (N_WS * M_BOGIE) * M_STC * G  # decision 1


def lambda_star(a1, a2, a3):
    """Eq 20."""
    return (math.log(a1 * a2) - math.log(a3)) / a2


def mu_burckhardt(a1, a2, a3, lam):
    """Eq 12, clamped at 0 (decision 4), odd."""
    s = abs(lam)
    mu = max(0.0, a1 * (1 - math.exp(-a2 * s)) - a3 * s)
    return math.copysign(mu, lam) if lam != 0 else 0.0


def f_resistance(v):
    """Eq 6 + Eq 7 on straight level track, moving forward."""
    return K0 + K1 * v + K2 * v * v


# ---- FMU driver ------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmu():
    path = fmu_path("SlipController")
    md = read_model_description(path)
    unzip = extract(path)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    starts = {v.name: v.start for v in md.modelVariables}
    yield md, unzip, vrs, starts


class Controller:
    """A SlipController Co-Simulation instance stepped from Python."""

    def __init__(self, fmu, params=None, inputs=None, name="sc"):
        md, unzip, self.vrs, _ = fmu
        self.md = md
        self.types = {v.name: v.type for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        for k, val in {**(params or {}), **(inputs or {})}.items():
            self.set(k, val)
        self.s.exitInitializationMode()
        self.t = 0.0

    def set(self, name, value):
        vr = [self.vrs[name]]
        if self.types[name] == "Integer":
            self.s.setInteger(vr, [int(value)])
        elif self.types[name] == "Boolean":
            self.s.setBoolean(vr, [bool(value)])
        else:
            self.s.setReal(vr, [float(value)])

    def get(self, name):
        vr = [self.vrs[name]]
        if self.types[name] == "Boolean":
            return self.s.getBoolean(vr)[0]
        if self.types[name] == "Integer":
            return self.s.getInteger(vr)[0]
        return self.s.getReal(vr)[0]

    def step(self, dt, **inputs):
        for k, val in inputs.items():
            self.set(k, val)
        self.s.doStep(currentCommunicationPoint=self.t, communicationStepSize=dt)
        self.t += dt

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


# ---- parameters and Eq 20 ----------------------------------------------------------
def test_defaults_are_table1(fmu):
    _, _, _, starts = fmu
    s = {k: float(v) for k, v in starts.items()
         if v is not None and k not in ("blending", "holding", "slip_limit_to_torque_max")}
    assert starts["slip_limit_to_torque_max"] in ("false", False, 0)   # decision 15: torque_max ignored in mode 1
    assert s["Jeqv"] == pytest.approx(JEQV, rel=1e-12)
    assert JEQV == pytest.approx(6.8144, abs=1e-4)
    assert s["m_stc"] == pytest.approx(M_STC, rel=1e-12) and M_STC == 64072.0
    assert s["r0"] == R0 and s["ng"] == NG
    assert (s["gamma1"], s["gamma2"], s["alpha"], s["beta"]) == (GAMMA1, GAMMA2, ALPHA, BETA)
    for cond, name in ((0, "dry"), (1, "wet"), (2, "low")):
        assert tuple(s[f"a{i}_{name}"] for i in (1, 2, 3)) == BURCKHARDT[cond]
    assert s["torque_max"] >= 1e12  # unconnected = no limit


@pytest.mark.parametrize("variant", [0, 1])
@pytest.mark.parametrize("cond", [0, 1, 2])
def test_lambda_opt_eq20(fmu, cond, variant):
    a1, a2, a3 = BURCKHARDT[cond]
    if variant == 1:  # per-unit: alpha2, alpha3 times 100 (decision 4)
        a2, a3 = 100 * a2, 100 * a3
    lam = lambda_star(a1, a2, a3)
    c = Controller(fmu, params={"adhesion_variant": variant}, inputs={"rail_condition": cond})
    c.step(1e-3)
    assert c.get("lambda_opt") == pytest.approx(lam, rel=1e-12)
    assert c.get("mu_opt") == pytest.approx(mu_burckhardt(a1, a2, a3, lam), rel=1e-12)
    # the numbers of docs/design.md, decision 4
    assert lam == pytest.approx(1.18 if variant == 0 else 0.0118, rel=0.01)
    c.close()


def test_lambda_opt_follows_rail_condition_during_run(fmu):
    c = Controller(fmu, params={"control_mode": 1}, inputs={"v": 10.0, "omega_w": 60.0})
    for cond in (0, 1, 2, 0):
        c.step(1e-3, rail_condition=cond)
        assert c.get("lambda_opt") == pytest.approx(lambda_star(*BURCKHARDT[cond]), rel=1e-12)
    c.close()


# ---- Eq 21 and Eq 5 -------------------------------------------------------------------
@pytest.mark.parametrize("v, omega_w", [(10.5, 50.0), (10.0, 80.0), (3.0, 5.0), (20.0, 130.0)])
def test_slip_error_eq21_and_slip_eq5(fmu, v, omega_w):
    lam = lambda_star(*BURCKHARDT[0])
    e = omega_w - (1 + lam) * v / R0  # Eq 21
    c = Controller(fmu, params={"control_mode": 1}, inputs={"v": v, "omega_w": omega_w})
    assert c.get("slip_error") == pytest.approx(e, rel=1e-12)
    assert c.get("slip") == pytest.approx((R0 * omega_w - v) / v, rel=1e-12)  # Eq 5
    assert c.get("omega_w_opt") == pytest.approx((1 + lam) * v / R0, rel=1e-12)
    c.close()


@pytest.mark.parametrize("v, omega_w", [(10.5, 50.0), (10.0, 80.0)])
def test_slip_error_is_positive_when_the_slip_exceeds_its_optimum(fmu, v, omega_w):
    """Eq 21's sign as the controller reports it: e > 0 exactly when its slip (Eq 5)
    exceeds lambda* (the first point is below, the second above)."""
    c = Controller(fmu, params={"control_mode": 1}, inputs={"v": v, "omega_w": omega_w})
    above = (R0 * omega_w - v) / v > lambda_star(*BURCKHARDT[0])
    assert (c.get("slip_error") > 0) == above
    assert (c.get("slip") > c.get("lambda_opt")) == above
    c.close()


# ---- Eq 19 ---------------------------------------------------------------------------
@pytest.mark.parametrize("e", [2.0, -3.0, 0.01])
def test_eq19_torque_for_constant_error(fmu, e):
    """Constant e: Te(0) = -Jeqv*gamma1*|e|^alpha*sign(e); the integral term grows as
    -Jeqv*gamma2*|e|^beta*sign(e)*t. torque_ref is Te/2 per group."""
    lam = lambda_star(*BURCKHARDT[0])
    v = 10.0
    omega_w = e + (1 + lam) * v / R0
    c = Controller(fmu, params={"control_mode": 1}, inputs={"v": v, "omega_w": omega_w})
    sgn = math.copysign(1.0, e)
    te0 = -JEQV * GAMMA1 * abs(e) ** ALPHA * sgn
    assert c.get("slip_error") == pytest.approx(e, rel=1e-9)
    assert c.get("torque_wheelset") == pytest.approx(te0, rel=1e-12)
    assert c.get("torque_ref") == pytest.approx(te0 / 2, rel=1e-12)
    assert c.get("f_brake_ref") == 0.0
    for k in range(1, 6):
        c.step(0.1)
        t = 0.1 * k
        integral = -JEQV * GAMMA2 * abs(e) ** BETA * sgn * t
        assert c.get("int_st") == pytest.approx(integral, rel=1e-9)
        assert c.get("torque_ref") == pytest.approx((te0 + integral) / 2, rel=1e-9)
    c.close()


def test_eq19_unsaturated_by_default_and_optional_limit(fmu):
    """Decision 15: the Eq 19 torque is applied unsaturated (torque_max is ignored in
    control_mode 1); slip_torque_limit limits it, with conditional integration."""
    lam = lambda_star(*BURCKHARDT[0])
    e = -17.0
    inputs = {"v": 10.5, "omega_w": e + (1 + lam) * 10.5 / R0, "torque_max": 100.0}
    c = Controller(fmu, params={"control_mode": 1}, inputs=inputs)
    assert c.get("torque_ref") == pytest.approx(JEQV * GAMMA1 * 17.0**ALPHA / 2, rel=1e-12)
    c.close()
    c = Controller(fmu, params={"control_mode": 1, "slip_torque_limit": 3000.0}, inputs=inputs)
    for _ in range(10):
        c.step(0.1)
        assert c.get("torque_ref") == pytest.approx(3000.0, rel=1e-12)
    # the integral stops where the unsaturated torque first passes the limit:
    # Jeqv*gamma1*|e|^alpha (= 11 kN.m) alone is already above 6 kN.m, so it never starts
    assert c.get("int_st") == 0.0
    c.close()


def wheelset_cosim(fmu, cond, t_end, dt=1e-3, v0=10.5, w0=50.0):
    """Scenario-2 plant in Python: Eq 10 (decision 2), Eq 11 with the normal load of
    decision 1, Eq 12 (Table 1), Eq 6/7 resistance; the FMU's torque is held over each
    communication step; RK4 with 4 sub-steps."""
    a1, a2, a3 = BURCKHARDT[cond]

    def deriv(x, te):
        w, v = x
        slip = (R0 * w - v) / max(abs(v), 0.1)  # Eq 5, decision 3
        fa = mu_burckhardt(a1, a2, a3, slip) * F_NORMAL  # Eq 11/12
        dw = (te - BM * w - fa * R0 / NG) / (JEQV * NG)  # Eq 10
        dv = (fa - f_resistance(v)) / M_STC
        return np.array([dw, dv])

    c = Controller(fmu, params={"control_mode": 1}, inputs={"rail_condition": cond, "v": v0, "omega_w": w0})
    x = np.array([w0, v0])
    hist = []
    n = int(round(t_end / dt))
    h = dt / 4
    for k in range(n):
        te = 2.0 * c.get("torque_ref")
        for _ in range(4):
            k1 = deriv(x, te)
            k2 = deriv(x + h / 2 * k1, te)
            k3 = deriv(x + h / 2 * k2, te)
            k4 = deriv(x + h * k3, te)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        c.step(dt, omega_w=x[0], v=x[1])
        hist.append((c.t, (R0 * x[0] - x[1]) / x[1], c.get("slip_error"), c.get("slip"), te))
    c.close()
    return np.array(hist)


@pytest.mark.slow
@pytest.mark.parametrize("cond, t_settle, tol", [(1, 6.0, 1e-3), (2, 3.0, 1e-3), (0, 10.0, 5e-3)])
def test_super_twisting_converges_to_lambda_opt(fmu, cond, t_settle, tol):
    """Scenario 2 start (V = 10.5 m/s, omega_w = 50 rad/s: slip 0.62, below lambda*):
    the wheel is driven up to the optimal slip of Eq 20 and held there. Dry rail is the
    slowest: the integral of Eq 19 must build up the 6.6 kN.m that the dry adhesion
    peak (mu* = 0.279) needs, at Jeqv*gamma2*|e|^beta = about 0.7 kN.m/s."""
    lam = lambda_star(*BURCKHARDT[cond])
    h = wheelset_cosim(fmu, cond, t_settle)
    t, slip, e, slip_out = h[:, 0], h[:, 1], h[:, 2], h[:, 3]
    assert slip[0] == pytest.approx(0.62, abs=0.01)
    assert h[0, 4] > 0  # traction torque to spin the wheel up
    np.testing.assert_allclose(slip_out, slip, rtol=1e-12)
    # converged: the last second stays within tol of lambda*
    last = t > t_settle - 1.0
    assert np.max(np.abs(slip[last] - lam)) < tol * lam
    assert np.max(np.abs(e[last])) < (0.5 if cond == 0 else 0.05)
    # and it approaches from below (no overshoot beyond the tolerance)
    assert np.max(slip) < lam * (1 + 1e-3)


# ---- profile tracking ------------------------------------------------------------------
def vehicle_cosim(fmu, profile, t_end, torque_max=None, dt=5e-3, params=None, v0=0.0, drive=None, feed_back=True):
    """Rigid (no-slip) vehicle in Python, the no-slip limit of decision 2:
    M_LOOP*dV/dt = 2*torque*ng/r0 - F_R - f_brake, omega_w = V/r0. The torque is
    torque_ref, or with drive given drive(torque_ref), the torque a drive gives for the
    request, which is then fed back as torque_achieved (as MotorGroup.torque is) unless
    feed_back is false (the input left unconnected)."""
    inputs = {"v_ref": profile(0.0), "v": v0, "omega_w": v0 / R0}
    if torque_max is not None:
        inputs["torque_max"] = torque_max
    if drive is not None and feed_back:
        inputs["torque_achieved"] = 0.0
    c = Controller(fmu, params=params or {}, inputs=inputs)
    v = v0
    rows = []
    for k in range(int(round(t_end / dt))):
        tq, fb = c.get("torque_ref"), c.get("f_brake_ref")
        if drive is not None:
            tq = drive(tq)

        def dv(vv):
            f_brake = fb * math.tanh(vv / 0.01)
            f_res = math.tanh(vv / 0.01) * K0 + K1 * vv + K2 * vv * abs(vv)
            return (2 * tq * NG / R0 - f_res - f_brake) / M_LOOP

        for _ in range(5):
            h = dt / 5
            k1 = dv(v); k2 = dv(v + h / 2 * k1); k3 = dv(v + h / 2 * k2); k4 = dv(v + h * k3)
            v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = (k + 1) * dt
        fed_back = {"torque_achieved": tq} if drive is not None and feed_back else {}
        c.step(dt, v_ref=profile(t), v=v, omega_w=v / R0, **fed_back)
        rows.append((t, v, profile(t), c.get("torque_ref"), c.get("f_brake_ref"), c.get("a_ref"),
                     c.get("a_meas"), c.get("blending"), c.get("holding"), c.get("int_accel")))
    c.close()
    return np.array(rows, dtype=float)


def ramp_profile(t):
    """0.5 m/s2 for 10 s, 5 s at 5 m/s, -0.5 m/s2 to standstill, then 0."""
    if t < 10:
        return 0.5 * t
    if t < 15:
        return 5.0
    return max(0.0, 5.0 - 0.5 * (t - 15))


def test_profile_tracking_traction_and_braking(fmu):
    r = vehicle_cosim(fmu, ramp_profile, 30.0)
    t, v, vref, tq, fb, aref, ameas, blend, hold, integral = r.T
    acc = (t > 4) & (t < 10)
    brk = (t > 19) & (t < 24.5)
    cruise = (t > 13) & (t < 15)
    # torque sign follows the acceleration demand
    assert np.all(tq[acc] > 0) and np.all(tq[brk] < 0)
    assert np.all(aref[acc] > 0) and np.all(aref[brk] < 0)
    # the speed profile is tracked, a_ref is the profile slope
    assert np.max(np.abs(v[acc | brk | cruise] - vref[acc | brk | cruise])) < 0.1
    np.testing.assert_allclose(aref[(t > 6) & (t < 10)], 0.5, atol=0.02)
    np.testing.assert_allclose(aref[(t > 21) & (t < 25)], -0.5, atol=0.02)
    np.testing.assert_allclose(ameas[(t > 6) & (t < 10)], 0.5, atol=0.02)
    # steady acceleration: torque per group from Newton, (M_LOOP*a + F_R)*r0/(2*ng)
    for tt in (8.0, 9.5):
        i = np.argmin(abs(t - tt))
        expect = (M_LOOP * 0.5 + f_resistance(v[i])) * R0 / (2 * NG)
        assert tq[i] == pytest.approx(expect, rel=0.02)
    i = np.argmin(abs(t - 23.0))  # braking: electric, the resistance helps
    assert tq[i] == pytest.approx((-M_LOOP * 0.5 + f_resistance(v[i])) * R0 / (2 * NG), rel=0.02)
    # cruise: torque balances the resistance
    i = np.argmin(abs(t - 14.9))
    assert tq[i] == pytest.approx(f_resistance(v[i]) * R0 / (2 * NG), rel=0.1)
    # no mechanical brake while the electric brake suffices
    assert np.all(fb[(t > 0.5) & (t < 24.5)] == 0.0) and not blend.any()
    # standstill at the end: held by the mechanical brake, no torque
    end = t > 28
    assert np.all(hold[end] == 1) and np.all(fb[end] == 3.0e4) and np.all(tq[end] == 0.0)
    assert np.all(np.abs(v[end]) < 0.1)
    # held at the start too, released once v_ref rises
    assert hold[0] == 1 and np.all(hold[acc] == 0)


def test_brake_blending(fmu):
    """Braking at -1 m/s2 from 10 m/s with the electric brake limited to 500 N.m per
    group: the electric torque is held at -torque_max and the mechanical brake gives
    the rest, M_LOOP*1 - F_R - 2*500*ng/r0 (end of section 2.2)."""
    tmax = 500.0

    def profile(t):
        return max(0.0, 10.0 - 1.0 * t)

    r = vehicle_cosim(fmu, profile, 9.0, torque_max=tmax, v0=10.0)
    t, v, vref, tq, fb, aref, ameas, blend, hold, integral = r.T
    mid = (t > 3) & (t < 8.5)
    assert np.all(tq[mid] == -tmax)
    assert np.all(fb[mid] > 0) and np.all(blend[mid] == 1)
    for tt in (4.0, 6.0, 8.0):
        i = np.argmin(abs(t - tt))
        expect = M_LOOP * 1.0 - f_resistance(v[i]) - 2 * tmax * NG / R0
        assert fb[i] == pytest.approx(expect, rel=0.03)
    assert np.max(np.abs(v[mid] - vref[mid])) < 0.1
    np.testing.assert_allclose(ameas[mid], -1.0, atol=0.03)
    # the same braking without a torque limit is all electric
    r = vehicle_cosim(fmu, profile, 9.0, v0=10.0)
    t, v, vref, tq, fb, aref, ameas, blend, hold, integral = r.T
    mid = (t > 3) & (t < 8.5)
    assert np.all(fb[mid] == 0.0) and not blend[mid].any()
    i = np.argmin(abs(t - 6.0))
    assert tq[i] == pytest.approx((-M_LOOP + f_resistance(v[i])) * R0 / (2 * NG), rel=0.03)


@pytest.mark.parametrize("a_ref0, tmax", [(-1.0, 500.0), (0.5, 1e12), (-0.2, 1e12)])
def test_torque_and_brake_law_at_start(fmu, a_ref0, tmax):
    """The control law itself, at t = 0 with the reference filter started at a_ref0 and
    a_meas = 0, int_accel = 0: per-group demand T = k_t*(ff_gain*a_ref + kp_a*(a_ref - a_meas))
    with k_t = M_LOOP*r0/(2*ng) (Newton, no-slip limit of decision 2), kp_a = 0.3; the
    electric part is clamped to +-torque_max and the rest is the brake force
    (-torque_max - T)*2*ng/r0."""
    kt = M_LOOP * R0 / (2 * NG)
    c = Controller(fmu, params={"x_aref": a_ref0},
                   inputs={"v_ref": 10.0, "v": 10.0, "omega_w": 10.0 / R0, "torque_max": tmax})
    demand = kt * (1.0 * a_ref0 + 0.3 * a_ref0)
    assert c.get("a_ref") == a_ref0 and c.get("a_meas") == 0.0
    assert c.get("torque_demand") == pytest.approx(demand, rel=1e-12)
    assert c.get("torque_ref") == pytest.approx(max(-tmax, min(tmax, demand)), rel=1e-12)
    assert c.get("f_brake_ref") == pytest.approx(max(0.0, (-tmax - demand) * 2 * NG / R0), rel=1e-12)
    assert c.get("blending") == (demand < -tmax)
    assert c.get("torque_wheelset") == pytest.approx(2 * c.get("torque_ref"), rel=1e-15)
    c.close()


TORQUE_DEADBAND = 150.0  # N.m per group, MotorGroup's default (docs/design.md, decision 22)


@pytest.mark.parametrize("achieved, tmax", [(0.0, 1e12), (-40.0, 1e12), (25.0, 1e12), (-50.0, 50.0), (None, 1e12)])
def test_brake_law_on_the_achieved_electric_torque(fmu, achieved, tmax):
    """Blending on the achieved electric effort (docs/design.md, decision 26), at t = 0
    with a_ref = -0.05 m/s2, a_meas = 0: the per-group braking demand
    T = k_t*(1 + kp_a)*a_ref = -107 N.m lies inside the drive's 150 N.m deadband. The
    request to the drive stays clamp(T, +-torque_max); the mechanical brake gives what
    the motors do not: (-T - max(0, -torque_achieved))*2*ng/r0 (a motor still giving
    traction torque gives no braking); unconnected (None), the electric torque is taken
    to be torque_ref, the split-range blending at -torque_max."""
    kt = M_LOOP * R0 / (2 * NG)
    demand = kt * (1.0 + 0.3) * -0.05
    assert -TORQUE_DEADBAND < demand < 0.0
    inputs = {"v_ref": 10.0, "v": 10.0, "omega_w": 10.0 / R0, "torque_max": tmax}
    if achieved is not None:
        inputs["torque_achieved"] = achieved
    c = Controller(fmu, params={"x_aref": -0.05}, inputs=inputs)
    request = max(-tmax, min(tmax, demand))
    electric = max(0.0, -(request if achieved is None else achieved))
    assert c.get("torque_demand") == pytest.approx(demand, rel=1e-12)
    assert c.get("torque_ref") == pytest.approx(request, rel=1e-12)
    assert c.get("f_brake_ref") == pytest.approx((-demand - electric) * 2 * NG / R0, rel=1e-12)
    c.close()


def test_mechanical_brake_is_capped_at_f_brake_max(fmu):
    """a_ref = -1.5 m/s2 with no electric braking achieved: the demand,
    k_t*1.3*1.5*2*ng/r0 = 130 kN at the rim, is more than f_brake_max = 120 kN."""
    kt = M_LOOP * R0 / (2 * NG)
    assert kt * 1.3 * 1.5 * 2 * NG / R0 > 1.2e5
    c = Controller(fmu, params={"x_aref": -1.5},
                   inputs={"v_ref": 10.0, "v": 10.0, "omega_w": 10.0 / R0, "torque_achieved": 0.0})
    assert c.get("f_brake_ref") == pytest.approx(1.2e5, rel=1e-12)
    c.close()


def no_electric_braking(torque_ref):
    """A drive whose field stays in the motoring direction for a braking request inside
    its deadband: it gives the traction asked for and no braking torque."""
    return max(0.0, torque_ref)


def test_braking_inside_the_deadband_is_mechanical_without_windup(fmu):
    """Slowing at -0.1 m/s2 from 10 m/s: the braking effort this asks beyond the running
    resistance, (M_LOOP*0.1 - F_R)*r0/(2*ng) = 115 N.m per group at 10 m/s, is inside the
    deadband, so the drive gives none of it (torque_achieved = 0). The mechanical brake
    gives all of it, f = M_LOOP*0.1 - F_R(V), the speed follows the profile, and the
    acceleration PI's integral holds the running resistance F_R*r0/(2*ng) (the torque
    the feed-forward does not cover) instead of winding up. The same drive with
    torque_achieved unconnected (the controller believes its request is given) gets no
    braking: the vehicle only coasts and the integral winds past the deadband."""
    def profile(t):
        return max(0.0, 10.0 - 0.1 * t)

    assert (M_LOOP * 0.1 - f_resistance(10.0)) * R0 / (2 * NG) < TORQUE_DEADBAND
    r = vehicle_cosim(fmu, profile, 20.0, v0=10.0, drive=no_electric_braking)
    t, v, vref, tq, fb, aref, ameas, blend, hold, integral = r.T
    mid = (t > 5.0) & (t < 20.0)  # the reference filters and the speed loop have settled
    assert np.all(tq[mid] < 0.0) and np.all(tq[mid] > -TORQUE_DEADBAND)  # the request, left inside the deadband
    np.testing.assert_allclose(fb[mid], M_LOOP * 0.1 - f_resistance(v[mid]), rtol=0.01)
    assert np.max(np.abs(v[mid] - vref[mid])) < 0.02
    np.testing.assert_allclose(integral[mid], f_resistance(v[mid]) * R0 / (2 * NG), rtol=0.01)
    assert not blend.any()

    r = vehicle_cosim(fmu, profile, 20.0, v0=10.0, drive=no_electric_braking, feed_back=False)
    t, v, vref, tq, fb, aref, ameas, blend, hold, integral = r.T
    assert np.all(fb == 0.0)
    assert v[-1] - vref[-1] > 0.3
    assert integral[-1] < -TORQUE_DEADBAND


def test_traction_limited_by_torque_max(fmu):
    """A traction demand above torque_max is limited to it (with anti-windup: the
    torque leaves the limit as soon as the demand drops below it)."""
    r = vehicle_cosim(fmu, lambda t: min(1.0 * t, 3.0), 12.0, torque_max=1000.0)
    t, v, vref, tq, fb, aref, ameas, blend, hold, integral = r.T
    assert np.all(tq[(t > 0.5) & (t < 2.5)] == 1000.0)
    # a = (2*1000*ng/r0 - F_R)/M_LOOP, slower than the 1 m/s2 asked
    i = np.argmin(abs(t - 2.0))
    assert ameas[i] == pytest.approx((2000 * NG / R0 - f_resistance(v[i])) / M_LOOP, rel=0.05)
    assert np.all(fb[t > 0.1] == 0.0)
    assert abs(v[-1] - 3.0) < 0.05  # reaches the speed without a large overshoot
    assert np.max(v) < 3.3


def test_traction_demand_reaches_a_drive_that_can_give_nothing_now(fmu):
    """At standstill after an electric stop the drive's field is still set for braking:
    it can give no torque (torque_max = 0) until it sees a traction request and reverses
    its field (docs/design.md, decisions 22 and 28). The request is then the demand
    itself, not 0, while the PI waits; a drive that can give some torque still gets the
    demand within it."""
    for tmax in (0.0, 100.0):
        c = Controller(fmu, inputs={"v_ref": 1.0, "v": 0.0, "omega_w": 0.0, "torque_max": tmax})
        for _ in range(500):
            c.step(1e-3)
        demand, request = c.get("torque_demand"), c.get("torque_ref")
        # the demand: at least the mass feedforward of the acceleration asked
        assert demand > M_LOOP * R0 / (2 * NG) * 0.5 * c.get("a_ref")
        assert request == (demand if tmax == 0.0 else tmax)
        assert c.get("f_brake_ref") == 0.0
        # the PI waits for a drive that cannot answer (no windup); against a limit it
        # is held back by the anti-windup
        if tmax == 0.0:
            assert c.get("int_accel") == 0.0
        else:
            assert c.get("int_accel") < 0.0
        c.close()


# ---- bad input ---------------------------------------------------------------------------
def _init_fails(fmu, params, inputs=None):
    with pytest.raises(FMICallException):
        Controller(fmu, params=params, inputs=inputs)


def test_bad_alpha_beta_relation_rejected(fmu):
    # each alone is in range, together they violate 1 - 2*alpha + beta = 0
    _init_fails(fmu, {"alpha": 0.7})
    _init_fails(fmu, {"beta": 0.3})
    # a consistent pair is accepted in either order, and used
    for params in ({"alpha": 0.7, "beta": 0.4}, {"beta": 0.4, "alpha": 0.7}):
        c = Controller(fmu, params={"control_mode": 1, **params}, inputs={"v": 10.0, "omega_w": 100.0})
        e = 100.0 - (1 + lambda_star(*BURCKHARDT[0])) * 10.0 / R0
        assert c.get("torque_ref") == pytest.approx(-JEQV * GAMMA1 * e**0.7 / 2, rel=1e-12)
        c.close()


@pytest.mark.parametrize("name, value", [
    ("alpha", 1.0), ("alpha", 0.45), ("beta", -0.1), ("beta", 1.0),
    ("gamma1", -400.0), ("gamma2", -80.0), ("gamma1", 0.0), ("gamma2", 0.0),
    ("kp_a", -1.0), ("ki_a", -1.0), ("tau_meas", 0.0), ("Jeqv", -1.0), ("r0", 0.0),
])
def test_bad_parameter_rejected(fmu, name, value):
    md, unzip, vrs, _ = fmu
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="SlipController", instanceName="bad")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.setReal([vrs[name]], [value])
    # rejected without effect: the instance still initializes and steps with Table 1
    s.exitInitializationMode()
    s.doStep(0.0, 1e-3)
    assert s.getReal([vrs["gamma1"], vrs["alpha"]]) == [GAMMA1, ALPHA]
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("name, value", [("rail_condition", 3), ("rail_condition", -1),
                                         ("control_mode", 3), ("adhesion_variant", 2)])
def test_bad_integer_rejected(fmu, name, value):
    md, unzip, vrs, _ = fmu
    c = Controller(fmu, params={"control_mode": 1}, inputs={"v": 10.0, "omega_w": 50.0})
    if name == "rail_condition":
        c.step(1e-3)
        with pytest.raises(FMICallException):
            c.s.setInteger([vrs[name]], [value])
        c.step(1e-3)  # survives, keeps the last good value
        assert c.get("rail_condition") == 0
        assert c.get("lambda_opt") == pytest.approx(lambda_star(*BURCKHARDT[0]), rel=1e-12)
    else:
        with pytest.raises(FMICallException):  # fixed parameter after initialization
            c.s.setInteger([vrs[name]], [0])
    c.close()
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="SlipController", instanceName="bad")
    s.instantiate()
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.setInteger([vrs[name]], [value])
    s.freeInstance()


def test_bad_inputs_rejected(fmu):
    md, unzip, vrs, _ = fmu
    c = Controller(fmu, inputs={"v_ref": 1.0})
    for name, value in (("torque_max", -1.0), ("v", float("nan")), ("omega_w", float("inf"))):
        with pytest.raises(FMICallException):
            c.s.setReal([vrs[name]], [value])
    c.step(1e-2)
    assert math.isfinite(c.get("torque_ref"))
    c.close()


# ---- the same physics through Model Exchange ------------------------------------------
def test_eq19_model_exchange(fmu):
    """Eq 19 with constant e through Model Exchange (CVode): int_st = -Jeqv*gamma2*|e|^beta*t."""
    import fmpy

    lam = lambda_star(*BURCKHARDT[1])
    e, v = -1.5, 8.0
    w = e + (1 + lam) * v / R0
    r = fmpy.simulate_fmu(fmu_path("SlipController"), fmi_type="ModelExchange", stop_time=2.0,
                          output_interval=0.5, start_values={"control_mode": 1, "rail_condition": 1,
                                                             "v": v, "omega_w": w},
                          output=["int_st", "torque_ref", "slip_error"])
    t = r["time"]
    integral = JEQV * GAMMA2 * abs(e) ** BETA * t  # e < 0: the integral term pushes torque up
    np.testing.assert_allclose(r["slip_error"], e, rtol=1e-9)
    np.testing.assert_allclose(r["int_st"], integral, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(r["torque_ref"], (JEQV * GAMMA1 * abs(e) ** ALPHA + integral) / 2, rtol=1e-6)


def test_mode_switches_in_cs_and_me(fmu):
    """Open-loop inputs (vehicle following v_ref 0.3 s late): the standstill hold releases
    when v_ref reaches v_release (0.01 m/s at 0.5 m/s2: t = 0.02 s) and blending starts in
    both interfaces at the same time; v_ref = 0.5*t, then -0.8 m/s2 from t = 8.31 s with
    torque_max = 300 N.m."""
    import fmpy

    t = np.linspace(0, 12, 1201)
    vref = np.clip(np.minimum(0.5 * t, 6 - 0.8 * (t - 6)), 0, None)
    vv = np.clip(np.minimum(0.5 * (t - 0.3), 6 - 0.8 * (t - 6.3)), 0, None)
    sig = np.array(list(zip(t, vref, vv, vv / R0, np.full_like(t, 300.0))),
                   dtype=[("time", float), ("v_ref", float), ("v", float), ("omega_w", float),
                          ("torque_max", float)])
    out = ["holding", "blending", "torque_ref", "f_brake_ref"]
    res = {k: fmpy.simulate_fmu(fmu_path("SlipController"), fmi_type=k, input=sig, output=out, stop_time=12.0,
                                output_interval=0.01, start_values={"rail_condition": 0})
           for k in ("CoSimulation", "ModelExchange")}
    for r in res.values():
        tt, hold, blend = r["time"], r["holding"].astype(int), r["blending"].astype(int)
        # CS sees the sampled input: the crossing at 0.02 s shows in the output of 0.04 s
        assert hold[0] == 1 and tt[np.argmax(hold == 0)] == pytest.approx(0.03, abs=0.0101)
        t_blend = tt[np.argmax(blend == 1)]
        assert 8.31 < t_blend < 9.0
        on = (tt > t_blend + 0.05) & (tt < 11.5)
        np.testing.assert_array_equal(r["torque_ref"][on], -300.0)
        assert np.all(r["f_brake_ref"][on] > 0)
    tb = [r["time"][np.argmax(r["blending"].astype(int) == 1)] for r in res.values()]
    assert tb[0] == pytest.approx(tb[1], abs=0.02)


# ---- control_mode 2: profile tracking with slip protection ----------------------------------
def wheelset_profile_cosim(fmu, mode, cond, profile, t_end, v0, dt=1e-3):
    """Two-DOF plant of decision 2 (Eq 10 to 12, Table 1) driven by the profile loop."""
    a1, a2, a3 = BURCKHARDT[cond]

    def deriv(x, te):
        w, v = x
        slip = (R0 * w - v) / max(abs(v), 0.1)
        fa = mu_burckhardt(a1, a2, a3, slip) * F_NORMAL
        return np.array([(te - BM * w - fa * R0 / NG) / (JEQV * NG), (fa - f_resistance(v)) / M_STC])

    c = Controller(fmu, params={"control_mode": mode},
                   inputs={"rail_condition": cond, "v_ref": profile(0.0), "v": v0, "omega_w": v0 / R0})
    x = np.array([v0 / R0, v0])
    rows = []
    h = dt / 4
    for k in range(int(round(t_end / dt))):
        te = 2.0 * c.get("torque_ref")
        for _ in range(4):
            k1 = deriv(x, te); k2 = deriv(x + h / 2 * k1, te)
            k3 = deriv(x + h / 2 * k2, te); k4 = deriv(x + h * k3, te)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        c.step(dt, v_ref=profile(c.t + dt), v=x[1], omega_w=x[0])
        rows.append((c.t, x[1], (R0 * x[0] - x[1]) / x[1], deriv(x, te)[1], te))
    c.close()
    return np.array(rows)


@pytest.mark.slow
def test_slip_protection_on_low_adhesion(fmu):
    """Low-adhesion rail (mu* = 0.0279): the profile asks 0.5 m/s2 from 5 m/s, more than
    the adhesion allows, (mu*F_normal - F_R)/m_stc = 0.16 m/s2. The wheel-speed-based
    a_meas hides the spin-up, so without protection (mode 0) the wheel slips past
    lambda* and on down the falling side of the curve; with it (mode 2) the slip is held
    at lambda* of Eq 20 and the vehicle gets the peak adhesion."""
    a1, a2, a3 = BURCKHARDT[2]
    lam = lambda_star(a1, a2, a3)
    mu_star = mu_burckhardt(a1, a2, a3, lam)

    def profile(t):
        return 5.0 + 0.5 * t

    r_unprotected = wheelset_profile_cosim(fmu, 0, 2, profile, 12.0, 5.0)
    r = wheelset_profile_cosim(fmu, 2, 2, profile, 12.0, 5.0)
    assert r_unprotected[-1, 2] > 1.5 * lam  # spinning
    t, v, slip, a, te = r.T
    np.testing.assert_allclose(slip[t < 4.0], r_unprotected[t < 4.0, 2], rtol=1e-12)  # idle below lambda*
    last = t > 11.0
    np.testing.assert_allclose(slip[last], lam, rtol=0.01)
    a_peak = (mu_star * F_NORMAL - f_resistance(v[last])) / M_STC  # 2-DOF vehicle equation at mu*
    np.testing.assert_allclose(a[last], a_peak, rtol=0.01)
    assert np.all(te[last] > 0)
    assert v[-1] > r_unprotected[-1, 1] + 0.05  # more traction than the spinning wheel gives
