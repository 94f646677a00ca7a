"""Physics of the VehicleDynamics FMU alone (through fmpy), against the paper's
equations (Uyulan et al. 2017, Eq 1 to 12, Eq 20) and Table 1, and its
model-specific bad-input cases. Expected values are computed here from the
equations, never taken from a run of the FMU."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from tests.support.fmu_exercise import Loaded
from orchestrator.fmus import fmu_path

# ---- Table 1 (mechanical) and the Burckhardt/Roeckl parameters --------------------
n, m, l = 2, 3, 4
eta, ng, g = 0.98, 6.92, 9.81
mr, mw, mx, mvb = 120.0, 214.0, 157.0, 32000.0
mb1 = mb2 = mb3 = 2500.0
mpass, mbr, mg = 20000.0, 57.0, 60.0
rr, r0 = 0.121, 0.34
Jw, Jg, Jbr, Jx = 148.304, 0.014, 0.0022, 9.0746
k0, k1, k2 = 1203.4, 21.9086, 5.184
Bm = 2.0
BURCKHARDT = {0: (0.4048, 2.0148, 0.0751), 1: (0.1417, 2.0148, 0.0263), 2: (0.0405, 2.0147, 0.0075)}
V_STICTION = 0.01  # default regularisation band of decision 7

# Eq 4 (the paper's "mmotor" is the motor mass mr).
M_STC = mpass + mvb + n * m * (2 * mw + mx + mbr) + (mb1 + mb2 + mb3) + (mr + mg) * l
# Text after Eq 3 and after Eq 10.
JM = 0.5 * mr * rr**2 * l
JEQV = JM + Jg + (Jw + Jbr + Jx) / ng**2
# Eq 3 at slip 0.
M_DYN = eta * ng**2 * JM / r0**2 + Jw / r0**2 + M_STC
# Decision 1: the l motored of n*m axles carry their share of the weight.
N_LOAD = l / (n * m) * M_STC * g


def mu_eq12(lam, a1, a2, a3):
    """Burckhardt Eq 12, odd in the slip, clamped at 0 beyond its zero crossing."""
    s = abs(lam)
    mu = max(0.0, a1 * (1 - math.exp(-a2 * s)) - a3 * s)
    return math.copysign(mu, lam) if lam != 0 else 0.0


def lambda_opt_eq20(a1, a2, a3):
    return (math.log(a1 * a2) - math.log(a3)) / a2


def f_res(V, grad=0.0, R=0.0):
    """Eq 2 with Eq 6 to 9 and decisions 5 to 7 (V well outside the stiction band)."""
    sgn = math.tanh(V / V_STICTION)
    roll = k0 * sgn + k1 * V
    aero = k2 * V * abs(V)
    fg = M_STC * g * math.sin(math.atan(grad / 1000))
    fc = 0.0
    if R > 0:
        cr1, cr2 = (650.0, 55.0) if R >= 350 else (500.0, 30.0)
        fc = cr1 / (R - cr2) * M_STC * g / 1000 * sgn
    return roll + aero + fg + fc


# ---- driving the FMU ---------------------------------------------------------------

@pytest.fixture(scope="module")
def fmu():
    f = Loaded(fmu_path("VehicleDynamics"))
    yield f
    f.cleanup()


class Run:
    """One Co-Simulation instance, values by name."""

    def __init__(self, fmu: Loaded, values: dict | None = None, name: str = "vd"):
        self.fmu = fmu
        self.s = fmu.slave(name)
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        fmu.set_values(self.s, values or {})
        self.s.exitInitializationMode()
        self.t = 0.0

    def __getitem__(self, name):
        return self.s.getReal([self.fmu.vr(name)])[0]

    def get(self, *names):
        return dict(zip(names, self.s.getReal([self.fmu.vr(n_) for n_ in names])))

    def set(self, **values):
        self.fmu.set_values(self.s, values)

    def advance(self, duration, h=0.01, record=()):
        rows = []
        for _ in range(int(round(duration / h))):
            self.s.doStep(self.t, h)
            self.t += h
            if record:
                rows.append([self.t] + self.s.getReal([self.fmu.vr(n_) for n_ in record]))
        return np.array(rows)

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


@pytest.fixture
def run(fmu):
    runs = []

    def make(**values):
        r = Run(fmu, values, name=f"vd{len(runs)}")
        runs.append(r)
        return r

    yield make
    for r in runs:
        r.close()


# ---- masses and inertias (Eq 3, Eq 4, Eq 10) ---------------------------------------

def test_masses_and_inertias_eq3_eq4(run):
    r = run()
    got = r.get("m_stc", "Jm", "Jeqv", "m_dyn", "f_normal")
    assert M_STC == pytest.approx(64072.0, abs=1e-9)           # Eq 4 with Table 1
    assert got["m_stc"] == pytest.approx(M_STC, rel=1e-12)
    assert got["Jm"] == pytest.approx(JM, rel=1e-12)           # 3.514 kg.m2
    assert got["Jeqv"] == pytest.approx(JEQV, rel=1e-12)       # 6.814 kg.m2
    assert got["m_dyn"] == pytest.approx(M_DYN, rel=1e-12)     # 66781 kg
    assert got["f_normal"] == pytest.approx(N_LOAD, rel=1e-12)


def test_normal_load_eq11_literal_option(run):
    r = run(normal_load_option=1)
    assert r["f_normal"] == pytest.approx(M_STC * g * l, rel=1e-12)


def test_no_slip_limit_reproduces_m_dyn(run):
    """Decision 2: with small creep (per-unit adhesion at 10 m/s), the two-DOF model
    accelerates like one body of mass m_stc + Jeqv*ng^2/r0^2, within 0.2 % of m_dyn."""
    V0 = 10.0
    Te = 2000.0
    r = run(adhesion_variant=1, v_slip_min=1.0, v_start=V0, omega_w_start=V0 / r0 * 1.0006,
            torque_1=Te / 2, torque_2=Te / 2)
    r.advance(1.0)
    s = r.get("v", "omega_w", "a", "slip")
    assert abs(s["slip"]) < 2e-3
    drive = (Te - Bm * s["omega_w"]) * ng / r0  # rim force of Eq 10 without inertia
    m_eff = (drive - f_res(s["v"])) / s["a"]
    assert m_eff == pytest.approx(M_STC + JEQV * ng**2 / r0**2, rel=5e-4)
    assert abs(m_eff / M_DYN - 1) < 2e-3
    assert abs(M_DYN / M_STC - 1) > 2e-2  # the rotating masses do matter (4 %)


def test_rigid_option_follows_eq1(run):
    """dynamics_option 1: m_dyn*dV/dt = Te*ng*eta/r0 - F_R (Eq 1, Eq 14)."""
    V0, Te = 5.0, 3000.0
    r = run(dynamics_option=1, v_start=V0, omega_w_start=V0 / r0, torque_1=Te / 2, torque_2=Te / 2,
            gradient=2.0)

    def rhs(V):
        return (Te * ng * eta / r0 - f_res(V, grad=2.0)) / M_DYN

    assert r["a"] == pytest.approx(rhs(V0), rel=1e-9)
    assert r["f_traction"] == pytest.approx(Te * ng * eta / r0, rel=1e-12)
    r.advance(10.0, h=0.05)
    # Eq 1 integrated here (RK4) for 10 s.
    V, h = V0, 1e-3
    for _ in range(10000):
        q1 = rhs(V); q2 = rhs(V + h / 2 * q1); q3 = rhs(V + h / 2 * q2); q4 = rhs(V + h * q3)
        V += h / 6 * (q1 + 2 * q2 + 2 * q3 + q4)
    assert r["v"] == pytest.approx(V, rel=1e-6)
    assert r["omega_w"] == pytest.approx(V / r0, rel=1e-6)
    assert abs(r["slip"]) < 1e-6


@pytest.mark.parametrize("torque_1, torque_2", [(2500.0, 500.0), (500.0, 2500.0), (3000.0, 0.0), (0.0, 3000.0)])
def test_the_two_groups_torques_add_whatever_the_split(run, torque_1, torque_2):
    """Eq 10 and Eq 14 take the total Te = torque_1 + torque_2: the two motor groups
    need not give the same torque (one limited or cut out); the rigid option's
    acceleration (Eq 1) and the two-DOF rim force follow the sum."""
    V0, Te = 5.0, torque_1 + torque_2
    rigid = run(dynamics_option=1, v_start=V0, omega_w_start=V0 / r0, torque_1=torque_1, torque_2=torque_2)
    assert rigid["torque_total"] == pytest.approx(Te, rel=1e-15)
    assert rigid["a"] == pytest.approx((Te * ng * eta / r0 - f_res(V0)) / M_DYN, rel=1e-9)
    two_dof = run(v_start=V0, omega_w_start=V0 / r0, torque_1=torque_1, torque_2=torque_2)
    assert two_dof["f_traction"] == pytest.approx(Te * ng / r0, rel=1e-12)
    assert two_dof["p_motor"] == pytest.approx(Te * ng * V0 / r0, rel=1e-12)


# ---- resistances (Eq 2, Eq 6 to 9) -------------------------------------------------

@pytest.mark.parametrize("V", [5.0, 15.0])
def test_coasting_deceleration(run, V):
    """Zero torque, no slip at t = 0: a = -(k0 + k1*V + k2*V^2)/m_stc. Once the
    wheelset has settled it decelerates with the vehicle: the rotating inertia and the
    drive friction join in, a = -(F_R + Bm*omega_w*ng/r0)/(m_stc + Jeqv*ng^2/r0^2)."""
    r = run(v_start=V, omega_w_start=V / r0)
    a0 = -(k0 + k1 * V + k2 * V**2) / M_STC
    assert r["a"] == pytest.approx(a0, rel=1e-9)
    assert r["f_resistance"] == pytest.approx(k0 + k1 * V + k2 * V**2, rel=1e-12)
    assert r["f_roll"] == pytest.approx(k0 + k1 * V, rel=1e-12)
    assert r["f_aero"] == pytest.approx(k2 * V**2, rel=1e-12)
    r.advance(2.0)
    s = r.get("v", "omega_w", "a")
    a_settled = -(f_res(s["v"]) + Bm * s["omega_w"] * ng / r0) / (M_STC + JEQV * ng**2 / r0**2)
    assert s["a"] == pytest.approx(a_settled, rel=5e-3)
    # the speed fell by the integral of that deceleration (the creep transient that
    # takes a from a0 to a_settled lasts about 0.1 s)
    assert s["v"] == pytest.approx(V + 2.0 * a_settled, abs=0.1 * abs(a_settled))


def test_resistances_oppose_reverse_motion(run):
    """Decision 7 and Eq 7: backwards, rolling and aerodynamic resistance change sign."""
    V = -5.0
    r = run(v_start=V, omega_w_start=V / r0)
    got = r.get("f_roll", "f_aero", "f_resistance", "a")
    assert got["f_roll"] == pytest.approx(-(k0 + k1 * 5.0), rel=1e-12)
    assert got["f_aero"] == pytest.approx(-k2 * 25.0, rel=1e-12)
    assert got["a"] == pytest.approx((k0 + k1 * 5.0 + k2 * 25.0) / M_STC, rel=1e-9)


@pytest.mark.parametrize("grad", [2.0, -35.0])
def test_gradient_force(run, grad):
    """Decision 5: F_grad = m_stc*g*sin(atan(grad/1000)), uphill positive."""
    V = 8.0
    r = run(v_start=V, omega_w_start=V / r0, gradient=grad)
    expected = M_STC * g * math.sin(math.atan(grad / 1000))
    assert r["f_grad"] == pytest.approx(expected, rel=1e-12)  # 1257 N for 2 per mille
    assert r["f_resistance"] == pytest.approx(k0 + k1 * V + k2 * V**2 + expected, rel=1e-12)
    assert r["a"] == pytest.approx(-(k0 + k1 * V + k2 * V**2 + expected) / M_STC, rel=1e-9)


@pytest.mark.parametrize("R, cr1, cr2", [(60.0, 500.0, 30.0), (349.0, 500.0, 30.0),
                                         (350.0, 650.0, 55.0), (1000.0, 650.0, 55.0)])
def test_curve_force(run, R, cr1, cr2):
    """Eq 9 (Roeckl) in N per kN of weight: F_curve = Cr1/(R - Cr2)*m_stc*g/1000,
    Cr1/Cr2 = 500/30 below 350 m and 650/55 from 350 m; it opposes the motion."""
    V = 6.0
    expected = cr1 / (R - cr2) * M_STC * g / 1000  # 10476 N at R = 60 m
    r = run(v_start=V, omega_w_start=V / r0, curve_radius=R)
    assert r["f_curve"] == pytest.approx(expected, rel=1e-12)
    back = run(v_start=-V, omega_w_start=-V / r0, curve_radius=R)
    assert back["f_curve"] == pytest.approx(-expected, rel=1e-12)
    straight = run(v_start=V, omega_w_start=V / r0, curve_radius=0.0)
    assert straight["f_curve"] == 0.0


# ---- adhesion (Eq 5, 12, 20, 22) ---------------------------------------------------

@pytest.mark.parametrize("rail", [0, 1, 2])
def test_lambda_opt_and_mu_opt_eq20(run, rail):
    a1, a2, a3 = BURCKHARDT[rail]
    lam = lambda_opt_eq20(a1, a2, a3)
    mu_star = a1 * (1 - math.exp(-a2 * lam)) - a3 * lam
    r = run(rail_condition=rail)
    assert r["lambda_opt"] == pytest.approx(lam, rel=1e-12)
    assert r["mu_opt"] == pytest.approx(mu_star, rel=1e-12)
    # docs/design.md, decision 4: about 1.18 for all three, peaks 0.279, 0.0975, 0.0279
    assert lam == pytest.approx(1.18, abs=0.02)
    assert mu_star == pytest.approx({0: 0.279, 1: 0.0975, 2: 0.0279}[rail], rel=5e-3)
    pu = run(rail_condition=rail, adhesion_variant=1)
    assert pu["lambda_opt"] == pytest.approx(lam / 100, rel=1e-12)
    assert pu["mu_opt"] == pytest.approx(mu_star, rel=1e-12)


@pytest.mark.parametrize("lam", [0.05, 0.5, 1.18, 3.0, 12.0, -0.3])
def test_adhesion_curve_eq12_and_slip_eq5(run, lam):
    V = 10.0
    w = V * (1 + lam) / r0  # Eq 5: lambda = (r0*omega_w - V)/V
    r = run(v_start=V, omega_w_start=w)
    s = r.get("slip", "mu", "f_adhesion", "slip_norm")
    assert s["slip"] == pytest.approx(lam, rel=1e-9)
    mu = mu_eq12(lam, *BURCKHARDT[0])
    assert s["mu"] == pytest.approx(mu, rel=1e-9, abs=1e-15)
    assert s["f_adhesion"] == pytest.approx(mu * N_LOAD, rel=1e-9, abs=1e-9)
    # Eq 22: driving 1 - V/(omega_w*r0), braking |omega_w*r0/V - 1|
    lam22 = 1 - V / (w * r0) if w * r0 > V else abs(w * r0 / V - 1)
    assert s["slip_norm"] == pytest.approx(lam22, rel=1e-9)
    if lam == 12.0:
        assert s["mu"] == 0.0  # beyond the zero crossing (lambda about 5.4) clamped


def test_slip_denominator_regularised_at_standstill(run):
    """Decision 3: lambda = (r0*omega_w - V)/max(|V|, 0.1 m/s)."""
    r = run(v_start=0.0, omega_w_start=0.02 / r0)
    assert r["slip"] == pytest.approx(0.02 / 0.1, rel=1e-9)
    r2 = run(v_start=-4.0, omega_w_start=-4.4 / r0)  # reverse, wheel spinning backwards faster
    assert r2["slip"] == pytest.approx(-0.4 / 4.0, rel=1e-9)
    assert r2["f_adhesion"] < 0


def test_rail_condition_switches_the_curve(run):
    V, lam = 10.0, 0.4
    r = run(v_start=V, omega_w_start=V * (1 + lam) / r0)
    for rail in (0, 1, 2, 0):
        r.s.setInteger([r.fmu.vr("rail_condition")], [rail])
        assert r["mu"] == pytest.approx(mu_eq12(lam, *BURCKHARDT[rail]), rel=1e-9)
        assert r["mu_opt"] == pytest.approx(
            mu_eq12(lambda_opt_eq20(*BURCKHARDT[rail]), *BURCKHARDT[rail]), rel=1e-9)


def _invert_eq12(mu, a1, a2, a3):
    lo, hi = 0.0, lambda_opt_eq20(a1, a2, a3)
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if mu_eq12(mid, a1, a2, a3) < mu else (lo, mid)
    return (lo + hi) / 2


@pytest.mark.parametrize("rail", [1, 0])
def test_constant_torque_creep_settles_where_mu_matches(run, rail):
    """A wheelset driven with constant torque settles (after the creep transient) at
    the slip whose Eq 12 adhesion carries the force the vehicle needs. In the
    quasi-steady state both bodies accelerate together, so the rim force
    (Te - Bm*omega_w)*ng/r0 splits between the vehicle (m_stc, plus F_R) and the
    wheelset inertia J' = Jeqv*ng^2/r0^2*(1 + lambda):
        F_a = (m_stc*(Te - Bm*omega_w)*ng/r0 + J'*F_R)/(m_stc + J')."""
    V0, Te = 5.0, 1300.0
    r = run(v_start=V0, omega_w_start=V0 / r0, torque_1=Te / 2, torque_2=Te / 2, rail_condition=rail)
    r.advance(3.0)
    s = r.get("v", "omega_w", "slip", "mu", "f_adhesion", "a")
    jp = JEQV * ng**2 / r0**2 * (1 + s["slip"])
    fa = (M_STC * (Te - Bm * s["omega_w"]) * ng / r0 + jp * f_res(s["v"])) / (M_STC + jp)
    assert s["f_adhesion"] == pytest.approx(fa, rel=2e-3)
    lam = _invert_eq12(fa / N_LOAD, *BURCKHARDT[rail])
    assert s["slip"] == pytest.approx(lam, rel=1e-2)   # wet about 0.30, dry about 0.07
    assert s["mu"] == pytest.approx(mu_eq12(s["slip"], *BURCKHARDT[rail]), rel=1e-9)
    assert s["a"] == pytest.approx((s["f_adhesion"] - f_res(s["v"])) / M_STC, rel=1e-6)


# ---- at rest and stopping (decision 7) ---------------------------------------------

def test_vehicle_at_rest_stays_at_rest(run):
    r = run()
    rows = r.advance(10.0, h=0.1, record=("v", "x", "omega_w", "a"))
    assert np.all(rows[:, 1:] == 0.0)
    braked = run(f_brake=50000.0, curve_radius=60.0)
    rows = braked.advance(5.0, h=0.1, record=("v", "x", "omega_w"))
    assert np.all(rows[:, 1:] == 0.0)


def test_braked_vehicle_on_a_grade_only_creeps(run):
    """The smooth stiction band (decision 7) holds a braked vehicle on a gradient up to
    a creep speed V = -v_stiction*atanh(F_grad/(k0 + f_brake)) downhill (0.2 mm/s on
    2 per mille with 50 kN), instead of Coulomb friction's exact hold."""
    fb, grad = 50000.0, 2.0
    r = run(f_brake=fb, gradient=grad)
    r.advance(5.0, h=0.05)
    fg = M_STC * g * math.sin(math.atan(grad / 1000))
    v_creep = -V_STICTION * math.atanh(fg / (k0 + fb))
    assert r["v"] == pytest.approx(v_creep, rel=2e-2)
    assert -1e-3 < r["v"] < 0


@pytest.mark.parametrize("f_brake", [0.0, 60000.0])
def test_stopping_does_not_reverse(run, f_brake):
    """Coasting (or braking) to a stop on level track ends at rest, never backwards."""
    V0 = 0.5 if f_brake == 0 else 2.0
    r = run(v_start=V0, omega_w_start=V0 / r0, f_brake=f_brake)
    rows = r.advance(40.0 if f_brake == 0 else 5.0, h=0.05, record=("v", "x", "omega_w"))
    v, x, w = rows[:, 1], rows[:, 2], rows[:, 3]
    assert v.min() > -1e-9
    assert w.min() > -1e-6
    assert abs(v[-1]) < 1e-3
    assert np.all(np.diff(x) > -1e-12)
    # the stop distance is set by the deceleration: (k0 + f_brake)/m_eff at most
    m_eff = M_STC + JEQV * ng**2 / r0**2
    assert x[-1] > V0**2 / 2 / ((k0 + k1 * V0 + f_brake) / M_STC)
    assert x[-1] < V0**2 / 2 / (0.9 * k0 / m_eff + f_brake / m_eff)


# ---- energy bookkeeping ------------------------------------------------------------

@pytest.mark.parametrize("rigid", [0, 1])
def test_energy_integrals_close(run, rigid):
    """Motor work = kinetic energy gained + potential energy + running-resistance work
    + brake + e_loss (creep, drive friction, gear loss in the rigid option), from the
    power balance of Eq 10 (Eq 1 in the rigid option)."""
    V0 = 4.0
    r = run(v_start=V0, omega_w_start=V0 / r0, torque_1=900.0, torque_2=900.0, gradient=2.0,
            curve_radius=400.0, f_brake=3000.0, dynamics_option=rigid)
    ke0 = r["e_kinetic"]
    if rigid:
        assert ke0 == pytest.approx(M_DYN * V0**2 / 2, rel=1e-12)
    else:
        assert ke0 == pytest.approx(M_STC * V0**2 / 2 + JEQV * (ng * V0 / r0)**2 / 2, rel=1e-12)
    f0 = r.get("v", "f_roll", "f_aero", "f_curve")
    rows = r.advance(5.0, h=0.005, record=("v", "f_roll", "f_aero", "f_curve"))
    rows = np.vstack([[0.0, f0["v"], f0["f_roll"], f0["f_aero"], f0["f_curve"]], rows])
    p_run = rows[:, 1] * (rows[:, 2] + rows[:, 3] + rows[:, 4])  # running resistance power
    e_run = float(np.sum((p_run[1:] + p_run[:-1]) / 2 * np.diff(rows[:, 0])))
    e = r.get("e_motor_in", "e_kinetic", "e_resistance", "e_brake_mech", "e_slip",
              "e_bearing", "e_gear", "e_potential", "e_loss", "x", "v")
    losses = e["e_kinetic"] - ke0 + e["e_potential"] + e["e_resistance"] + e["e_brake_mech"] \
        + e["e_loss"]
    assert e["e_loss"] == pytest.approx(e["e_slip"] + e["e_bearing"] + e["e_gear"], rel=1e-12)
    assert e["e_motor_in"] > 0
    assert e["e_resistance"] == pytest.approx(e_run, rel=1e-5)
    assert losses == pytest.approx(e["e_motor_in"], rel=1e-8)
    assert e["e_potential"] == pytest.approx(M_STC * g * math.sin(math.atan(0.002)) * e["x"], rel=1e-9)
    assert e["e_brake_mech"] == pytest.approx(3000.0 * e["x"], rel=1e-6)
    if rigid:
        assert e["e_gear"] == pytest.approx((1 - eta) * e["e_motor_in"], rel=1e-9)
    else:
        assert e["e_slip"] > 0 and e["e_bearing"] > 0 and e["e_gear"] == 0.0


# ---- bad input ---------------------------------------------------------------------

@pytest.mark.parametrize("R", [30.0, 12.0, -100.0])
def test_curve_radius_at_or_below_cr2_is_rejected(fmu, run, capsys, R):
    r = run(v_start=5.0, omega_w_start=5.0 / r0)
    with pytest.raises(FMICallException):
        r.set(curve_radius=R)
    out = capsys.readouterr().out
    assert "'curve_radius'" in out
    assert r["curve_radius"] == 0.0
    r.set(curve_radius=30.5)  # just above Cr2 = 30 m is fine
    r.advance(0.1)
    assert r["f_curve"] == pytest.approx(500 / 0.5 * M_STC * g / 1000, rel=1e-3)


@pytest.mark.parametrize("name, value", [("mvb", -1.0), ("mpass", -5.0), ("mw", -214.0),
                                         ("r0", 0.0), ("v_slip_min", 0.0)])
def test_bad_parameter_is_rejected(fmu, capsys, name, value):
    s = fmu.slave("bad")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        s.setReal([fmu.vr(name)], [value])
    assert f"'{name}'" in capsys.readouterr().out
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.01)  # the instance still works, with the default value
    assert s.getReal([fmu.vr("m_stc")])[0] == pytest.approx(M_STC, rel=1e-12)
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("name, value", [("rail_condition", 3), ("rail_condition", -1),
                                         ("normal_load_option", 2), ("dynamics_option", 5)])
def test_bad_integer_is_rejected(fmu, capsys, name, value):
    s = fmu.slave("badint")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.setInteger([fmu.vr(name)], [value])
    assert f"'{name}'" in capsys.readouterr().out
    s.exitInitializationMode()
    s.doStep(0.0, 0.01)
    assert s.getInteger([fmu.vr(name)])[0] == 0
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("values, words", [
    ({"l": 7}, "exceed the n*m = 6"),
    ({"n": 1, "l": 4}, "exceed the n*m = 3"),
    ({"curve_radius_switch": 40.0}, "below curve_radius_switch"),
    ({"curve_radius": 45.0, "Cr2_small": 50.0}, "exceed Cr2 = 50"),
])
def test_inconsistent_parameters_fail_initialization(fmu, capsys, values, words):
    """Relations between parameters are checked when initialization ends, so any order
    of single sets works (n = 1, m = 2, l = 2 is fine)."""
    s = fmu.slave("rel")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    fmu.set_values(s, values)
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    assert words in capsys.readouterr().out
    s.freeInstance()
    ok = Run(fmu, {"n": 1, "m": 2, "l": 2}, name="rel_ok")
    assert ok["m_stc"] == pytest.approx(M_STC - 4 * (2 * mw + mx + mbr) - 2 * (mr + mg), rel=1e-12)
    assert ok["f_normal"] == pytest.approx(ok["m_stc"] * g, rel=1e-12)  # l/(n*m) = 1
    ok.close()


# ---- stiffness of the creep and the internal step ------------------------------------

def _tau_creep(v_slip_min, dmu0, normal):
    """Creep time constant at |V| <= v_slip_min, from linearising Eq 10/12 at lambda=0."""
    return v_slip_min / (dmu0 * normal * (r0**2 / (JEQV * ng**2) + 1 / M_STC))


def test_creep_time_constant_and_default_step(run):
    a1, a2, a3 = BURCKHARDT[0]  # dry has the steepest initial slope
    r = run()
    tau = _tau_creep(0.1, a1 * a2 - a3, N_LOAD)
    assert r["tau_creep_min"] == pytest.approx(tau, rel=1e-9)      # 0.87 ms
    # ode5 is stable below h = 3.3*tau on the negative real axis: the default step
    # covers both literal normal-load options down to standstill
    assert r["solver_step"] < 3.0 * tau / 6
    lit = run(normal_load_option=1)
    assert lit["tau_creep_min"] == pytest.approx(tau / 6, rel=1e-9)
    pu = run(adhesion_variant=1, v_slip_min=1.0)
    assert pu["tau_creep_min"] == pytest.approx(
        _tau_creep(1.0, 100 * (a1 * a2 - a3), N_LOAD), rel=1e-9)   # 87 us
    assert pu["solver_step"] < 3.3 * pu["tau_creep_min"]


def test_per_unit_adhesion_start_is_stable_with_raised_v_slip_min(run):
    """Per-unit curve (creep near 1 %), v_slip_min 1 m/s: from standstill at 3 kN.m
    the creep stays on the rising flank and mu follows Eq 12 (no numerical runaway)."""
    a1, a2, a3 = BURCKHARDT[0]
    r = run(adhesion_variant=1, v_slip_min=1.0, torque_1=1500.0, torque_2=1500.0)
    rows = r.advance(3.0, h=0.01, record=("slip", "mu", "v", "omega_w"))
    lam_star = lambda_opt_eq20(a1, 100 * a2, 100 * a3)
    assert 0 < rows[-1, 1] < lam_star and np.max(np.abs(rows[:, 1])) < lam_star
    assert rows[-1, 2] == pytest.approx(mu_eq12(rows[-1, 1], a1, 100 * a2, 100 * a3), rel=1e-9)
    # quasi-steady: the vehicle takes the rim force less the wheelset's share
    jp = JEQV * ng**2 / r0**2
    fa = (M_STC * (3000.0 - Bm * rows[-1, 4]) * ng / r0 + jp * f_res(rows[-1, 3])) / (M_STC + jp)
    assert rows[-1, 2] * N_LOAD == pytest.approx(fa, rel=2e-3)
