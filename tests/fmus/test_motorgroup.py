"""MotorGroup alone: excitation, locked-rotor torque, the armature current loop,
field weakening, electric braking with field reversal, the switched PWM option, the
energy audit, two instances side by side, bad input. Expected values are computed
here from the paper's equations (Eq 13 flux, Eq 15 torque, the armature and
excitation circuits of section 2.2) with the Table 1 parameters."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

from tests.support.fmu_exercise import Loaded

# Table 1, electrical
L2, R2 = 3e-3, 0.0328            # H, Ohm (TMI filter)
LQ, RQ = 2e-3, 1.128             # H, Ohm (group armature, docs/design.md, decision 9)
KT, KE = 144.0, 142.85           # N.m/A, V.s/rad
UF, RF, LF = 267.0, 11.72, 14.0  # V, Ohm, H (excitation)
A, B, AA, NN = 2.6, 0.08563, 0.000021, 1.5345
IREF, IQM, IV_RF = 460.0, 500.0, 0.75
V_DC = 750.0

R_ARM = RQ + R2
L_ARM = LQ + L2
IF_FULL = UF / RF                 # 22.78 A, the paper's "about 22 A"
ESTABLISHED = {"i_f_start": IF_FULL}   # field already built up (x_field then starts at Rf*i_f = uf)
K_EB = 0.9                        # the model's e_b_ref share of v_dc (set explicitly)
# the reversal sequence on its own: reversed as soon as the request passes 20 N.m
# (the default hysteresis in torque and time is tested on its own)
AT_ONCE = {"reversal_delay": 0.0, "torque_deadband": 20.0}
# the field-weakening PI on its own, without the open-circuit voltage margin
NO_OPEN_CIRCUIT_LIMIT = {"k_emf_open": 10.0}


def flux(i_f, i_q, a=A, b=B, aa=AA, nn=NN):
    """Eq 13 / docs/design.md, decision 8, in Wb."""
    s = a * (1.0 - math.exp(-b * abs(i_f))) - aa * abs(i_q) ** nn
    return math.copysign(max(0.0, s) / 100.0, i_f)


@pytest.fixture(scope="module")
def path():
    from orchestrator.fmus import fmu_path
    return str(fmu_path("MotorGroup"))


@pytest.fixture(scope="module")
def md(path):
    return read_model_description(path)


def signal(rows, names=("v_dc", "omega_m", "torque_ref")):
    """Input table from rows (t, v_dc, omega_m, torque_ref); a repeated time is a step."""
    sig = np.zeros(len(rows), dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    for k, row in enumerate(rows):
        sig[k] = tuple(row)
    return sig


def sim(path, stop, rows, start=None, outputs=("torque", "i_a", "i_f"), step=1e-3,
        fmi_type="CoSimulation", **kw):
    """rows: (t, v_dc, omega_m, torque_ref) breakpoints, or one constant triple."""
    if len(rows) == 3 and not isinstance(rows[0], (tuple, list)):
        rows = [(0.0, *rows), (stop, *rows)]
    args = dict(fmi_type=fmi_type, stop_time=stop, output_interval=step, start_values=start or {},
                input=signal(rows), output=list(outputs), **kw)
    if fmi_type == "CoSimulation":
        args["step_size"] = step
    return simulate_fmu(path, **args)


def last(r, name):
    return float(r[name][-1])


# ---- excitation --------------------------------------------------------------------

def test_field_builds_up_to_uf_over_rf_with_the_source_saturated(path):
    """From a de-energised start the field reference (if_max = 23 A) is above what the
    source can hold, so v_f = +uf throughout and the field circuit is a plain RL step:
    i_f = uf/Rf*(1 - exp(-t*Rf/Lf)), settling at uf/Rf = 22.78 A."""
    r = sim(path, 10.0, (V_DC, 0.0, 0.0), outputs=("i_f", "v_f", "i_a", "torque"), step=1e-2)
    t = r["time"]
    expected = IF_FULL * (1.0 - np.exp(-t * RF / LF))
    assert np.max(np.abs(r["i_f"] - expected)) < 1e-3          # A
    assert np.all(r["v_f"] == pytest.approx(UF, abs=1e-9))      # source saturated at +uf
    assert last(r, "i_f") == pytest.approx(IF_FULL, rel=1e-3)   # about 22.8 A
    assert 22.0 < last(r, "i_f") < 23.0
    # one time constant Lf/Rf = 1.19 s: 63.2 %
    assert np.interp(LF / RF, t, r["i_f"]) == pytest.approx(IF_FULL * (1 - math.exp(-1)), rel=1e-3)
    assert np.all(r["i_a"] == 0.0) and np.all(r["torque"] == 0.0)


# ---- torque and armature current ----------------------------------------------------

def test_locked_rotor_torque_at_460_A(path):
    """Full request at standstill: i_a = iref = 460 A; torque = 2*Kt*phi(i_f, 460)*460
    with phi from Eq 13 at the settled i_f (2616 N.m); no e_b, so the chopper gives
    (Rq+R2)*i_a: duty = 1.1608*460/750 and i_dc = duty*i_a."""
    r = sim(path, 8.0, (V_DC, 0.0, 5000.0),
            outputs=("torque", "i_a", "i_f", "phi", "e_b", "duty", "i_dc", "torque_max", "i_a_ref"), step=1e-3)
    i_f = last(r, "i_f")
    assert i_f == pytest.approx(IF_FULL, rel=2e-3)
    phi = flux(i_f, IREF)
    assert last(r, "i_a") == pytest.approx(IREF, rel=1e-6)
    assert last(r, "phi") == pytest.approx(phi, rel=1e-9)
    assert last(r, "torque") == pytest.approx(2 * KT * phi * IREF, rel=1e-6)
    assert 2600 < last(r, "torque") < 2630
    assert last(r, "e_b") == 0.0
    # all along the build-up from the de-energised start, phi is Eq 13 of (i_f, i_a)
    expected = np.array([flux(f, i) for f, i in zip(r["i_f"], r["i_a"])])
    assert np.max(np.abs(r["phi"] - expected)) < 1e-12
    duty = R_ARM * IREF / V_DC
    assert last(r, "duty") == pytest.approx(duty, rel=1e-6)
    assert last(r, "i_dc") == pytest.approx(duty * IREF, rel=1e-6)
    # the limit reported for the SlipController is this torque (full field at i_f = uf/Rf)
    assert last(r, "torque_max") == pytest.approx(2 * KT * flux(IF_FULL, IREF) * IREF, rel=1e-9)


def test_armature_reaction_cancels_but_never_reverses_the_flux(path):
    """A weak field (i_f = 0.8 A, just above iv_rf, built by a 20 V source) and a full
    request at standstill, with the current limit of the field present switched off
    (field_return_fraction 0.01: full current at 1 % of the reference flux): the current
    reaches 460 A long before the field builds up, the armature reaction
    aa*|i_a|^nn then exceeds a*(1-exp(-b*|i_f|)) and Eq 13's max(0, ...) holds the flux
    (and the torque) at zero instead of reversing it."""
    r = sim(path, 1.0, (V_DC, 0.0, 5000.0), start={"i_f_start": 0.8, "uf": 20.0, "field_return_fraction": 0.01},
            outputs=("torque", "i_a", "i_f", "phi"), step=1e-4)
    reaction_wins = A * (1 - np.exp(-B * np.abs(r["i_f"]))) < AA * np.abs(r["i_a"]) ** NN
    assert reaction_wins.sum() > 100
    assert np.all(r["phi"][reaction_wins] == 0.0) and np.all(r["torque"][reaction_wins] == 0.0)
    assert np.min(r["torque"]) >= 0.0
    expected = np.array([flux(f, i) for f, i in zip(r["i_f"], r["i_a"])])
    assert np.max(np.abs(r["phi"] - expected)) < 1e-12
    assert last(r, "torque") > 0.0


def test_current_loop_is_first_order_at_20_Hz(path):
    """PI with pole-zero cancellation and e_b feed-forward: i_a/i_a_ref = 1/(1 + s/w),
    w = 2*pi*20 Hz. Without armature reaction (aa = 0) the reference is constant,
    T/(2*Kt*phi(uf/Rf)), so i_a(t) = i_ref*(1 - exp(-w*t))."""
    torque_ref = 1000.0
    r = sim(path, 0.1, (V_DC, 0.0, torque_ref), start={**ESTABLISHED, "aa": 0.0, "f_current": 20.0},
            outputs=("i_a", "i_a_ref", "kp_current", "ki_current"), step=1e-4)
    i_ref = torque_ref / (2 * KT * flux(IF_FULL, 0.0))
    w = 2 * math.pi * 20.0
    assert np.all(r["i_a_ref"] == pytest.approx(i_ref, rel=1e-9))
    t = r["time"]
    assert np.max(np.abs(r["i_a"] - i_ref * (1 - np.exp(-w * t)))) < 1e-3 * i_ref
    assert last(r, "kp_current") == pytest.approx(w * L_ARM)
    assert last(r, "ki_current") == pytest.approx(w * R_ARM)


def test_steady_armature_current_tracks_its_reference(path):
    """At 30 rad/s and 1500 N.m (constant-torque region): i_a = i_a_ref =
    1500/(2*Kt*phi(i_f, i_a)), e_b = 2*Ke*phi*omega, duty = (e_b + (Rq+R2)*i_a)/v_dc,
    i_dc = duty*i_a, full field."""
    omega, torque_ref = 30.0, 1500.0
    r = sim(path, 1.5, (V_DC, omega, torque_ref), start=ESTABLISHED,
            outputs=("torque", "i_a", "i_a_ref", "i_f", "phi", "e_b", "duty", "i_dc", "v_a", "p_dc"))
    i_a, i_f = last(r, "i_a"), last(r, "i_f")
    phi = flux(i_f, i_a)
    assert i_f == pytest.approx(IF_FULL, rel=1e-6)
    assert i_a == pytest.approx(last(r, "i_a_ref"), rel=1e-7)
    assert i_a == pytest.approx(torque_ref / (2 * KT * phi), rel=1e-7)
    assert last(r, "torque") == pytest.approx(torque_ref, rel=1e-7)
    e_b = 2 * KE * phi * omega
    assert last(r, "e_b") == pytest.approx(e_b, rel=1e-9)
    duty = (e_b + R_ARM * i_a) / V_DC
    assert last(r, "duty") == pytest.approx(duty, rel=1e-6)
    assert last(r, "v_a") == pytest.approx(duty * V_DC, rel=1e-6)
    assert last(r, "i_dc") == pytest.approx(duty * i_a, rel=1e-6)
    assert last(r, "p_dc") == pytest.approx(V_DC * duty * i_a, rel=1e-6)


# ---- field weakening ---------------------------------------------------------------

def test_field_weakens_at_high_speed_and_e_b_meets_its_reference(path):
    """Realistic Rq = 0.1128 Ohm, 300 rad/s, full request: the current stays at iref and
    the field is weakened until |e_b| = e_b_ref = k_eb*v_dc - (Rq+R2)*iref = 608 V, so
    phi = e_b_ref/(2*Ke*omega) and torque = 2*Kt*phi*iref; that is also torque_max."""
    rq, omega = 0.1128, 300.0
    r = sim(path, 15.0, (V_DC, omega, 5000.0), start={**ESTABLISHED, **NO_OPEN_CIRCUIT_LIMIT, "Rq": rq, "k_eb": K_EB},
            outputs=("torque", "i_a", "i_f", "e_b", "e_b_ref", "phi", "torque_max", "duty"), step=1e-2)
    e_ref = K_EB * V_DC - (rq + R2) * IREF
    assert last(r, "e_b_ref") == pytest.approx(e_ref, rel=1e-9)
    assert last(r, "i_a") == pytest.approx(IREF, rel=1e-6)
    assert last(r, "e_b") == pytest.approx(e_ref, rel=1e-3)
    assert last(r, "i_f") < 0.5 * IF_FULL                       # weakened (8 A or so)
    phi = e_ref / (2 * KE * omega)
    assert last(r, "phi") == pytest.approx(phi, rel=1e-3)
    # the flux is that of Eq 13 at the weakened field current
    assert last(r, "phi") == pytest.approx(flux(last(r, "i_f"), IREF), rel=1e-9)
    assert last(r, "torque") == pytest.approx(2 * KT * phi * IREF, rel=1e-3)
    assert last(r, "torque_max") == pytest.approx(last(r, "torque"), rel=1e-3)
    assert last(r, "duty") == pytest.approx(K_EB, rel=1e-3)     # the headroom left
    # e_b approaches the reference from above (starts at full field, 2*Ke*phi*omega)
    assert r["e_b"][0] > 1.5 * e_ref


def test_literal_rq_caps_the_current_at_the_torque_optimum(path):
    """With Table 1's Rq = 1.128 Ohm, in field weakening torque ~ i*(k_eb*v_dc - R*i)
    peaks at i = k_eb*v_dc/(2R) = 290.7 A < iref: at 100 rad/s the drive settles there
    with |e_b| = k_eb*v_dc/2 = 337.5 V."""
    omega = 100.0
    r = sim(path, 15.0, (V_DC, omega, 5000.0), start={**ESTABLISHED, "k_eb": K_EB},
            outputs=("torque", "i_a", "e_b", "torque_max"), step=1e-2)
    i_opt = K_EB * V_DC / (2 * R_ARM)
    assert last(r, "i_a") == pytest.approx(i_opt, rel=1e-6)
    assert last(r, "e_b") == pytest.approx(K_EB * V_DC / 2, rel=1e-3)
    torque = KT / KE * i_opt * (K_EB * V_DC / 2) / omega   # 2*Kt*phi*i with 2*Ke*phi*omega = e_b
    assert last(r, "torque") == pytest.approx(torque, rel=1e-3)
    assert last(r, "torque_max") == pytest.approx(torque, rel=1e-3)


# ---- electric braking and field reversal -------------------------------------------

@pytest.mark.slow
def test_field_reversal_sequence_and_regenerative_braking(path):
    """Motoring at 150 rad/s, then a braking request: the current is brought to zero
    first, then the excitation is reversed (source at -uf, so the field needs
    (Lf/Rf)*ln((i_f0 + uf/Rf)/(uf/Rf - iv_rf)) to pass -iv_rf), then the current is
    re-established: torque < 0, e_b < 0, i_dc = -(1-duty)*i_a < 0 (regeneration)."""
    omega, t_switch = 150.0, 2.0
    rows = [(0.0, V_DC, omega, 800.0), (t_switch, V_DC, omega, 800.0),
            (t_switch, V_DC, omega, -1500.0), (10.0, V_DC, omega, -1500.0)]
    outs = ("torque", "i_a", "i_f", "e_b", "duty", "i_dc", "p_dc", "reversal_phase", "braking", "v_f")
    r = sim(path, 10.0, rows, start={**ESTABLISHED, **AT_ONCE}, outputs=outs, step=1e-4)
    t, phase = r["time"], r["reversal_phase"]
    changes = [(t[k + 1], phase[k + 1]) for k in np.nonzero(np.diff(phase))[0]]
    assert [p for _, p in changes] == [1, 2, 0]
    t_zeroing, t_field, t_run = (c[0] for c in changes)
    assert t_zeroing == pytest.approx(t_switch, abs=2e-4)
    assert t_field - t_zeroing < 0.02                          # current down in a few ms
    assert np.interp(t_field, t, r["i_a"]) < IV_RF
    i_f0 = np.interp(t_field, t, r["i_f"])
    t_rev = LF / RF * math.log((i_f0 + IF_FULL) / (IF_FULL - IV_RF))
    assert t_run - t_field == pytest.approx(t_rev, abs=5e-4)
    # no armature current while the field passes through zero
    k = (t > t_field) & (t < t_run)
    assert np.all(r["i_a"][k] == 0.0) and np.all(r["v_f"][k] == -UF)
    # while the reversed field builds, the armature reaction cannot flip the flux back
    # (decision 8's max(0, ...)): the torque never has the motoring sign again
    assert np.max(r["torque"][t > t_field]) <= 0.0
    assert np.min(r["torque"][t > t_run + 1.0]) < -1000.0
    # braking at the end
    assert bool(r["braking"][-1])
    assert last(r, "torque") == pytest.approx(-1500.0, rel=1e-3)
    assert last(r, "e_b") < 0 and last(r, "i_f") < 0
    i_a, duty = last(r, "i_a"), last(r, "duty")
    assert last(r, "i_dc") == pytest.approx(-(1 - duty) * i_a, rel=1e-9)
    assert last(r, "i_dc") < -100.0
    # steady braking power balance: returned = e_b*i_a - losses, e_b = 2*Ke*phi*omega
    phi = flux(last(r, "i_f"), i_a)
    assert -last(r, "p_dc") == pytest.approx(-2 * KE * phi * omega * i_a - R_ARM * i_a ** 2, rel=1e-3)


def test_electric_braking_fades_at_low_speed(path):
    """At 40 rad/s with Table 1's Rq, even with the armature short-circuited (duty 1)
    the braking current is only |e_b|/(Rq+R2) = 2*Ke*phi*omega/R < iqm; torque and
    torque_max are 2*Kt*phi*i with that i (phi from Eq 13 at full field, solved for the
    armature reaction)."""
    omega = 40.0
    r = sim(path, 12.0, (V_DC, omega, -5000.0), start=ESTABLISHED,
            outputs=("torque", "i_a", "i_f", "duty", "torque_max", "i_dc"), step=1e-2)
    i = IQM
    for _ in range(50):   # fixed point of i = 2*Ke*phi(uf/Rf, i)*omega/R
        i = 2 * KE * abs(flux(-IF_FULL, i)) * omega / R_ARM
    assert i < IQM
    assert last(r, "duty") == pytest.approx(1.0)
    assert last(r, "i_dc") == pytest.approx(0.0, abs=1e-9)     # nothing returned to the link
    assert last(r, "i_a") == pytest.approx(i, rel=2e-3)
    expected = 2 * KT * abs(flux(-IF_FULL, i)) * i
    assert last(r, "torque") == pytest.approx(-expected, rel=2e-3)
    assert last(r, "torque_max") == pytest.approx(expected, rel=2e-3)


def test_reversal_agrees_between_co_simulation_and_model_exchange(path):
    omega = 150.0
    rows = [(0.0, V_DC, omega, 800.0), (1.0, V_DC, omega, 800.0),
            (1.0, V_DC, omega, -1500.0), (3.0, V_DC, omega, -1500.0)]
    outs = ("torque", "i_f", "reversal_phase")
    cs = sim(path, 3.0, rows, start={**ESTABLISHED, **AT_ONCE}, outputs=outs, step=1e-3)
    me = sim(path, 3.0, rows, start={**ESTABLISHED, **AT_ONCE}, outputs=outs, step=1e-3, fmi_type="ModelExchange",
             solver="CVode", relative_tolerance=1e-8)

    def switches(r):
        p = r["reversal_phase"]
        return r["time"][np.nonzero(np.diff(p))[0] + 1]

    assert len(switches(cs)) == len(switches(me)) == 3
    assert np.max(np.abs(switches(cs) - switches(me))) <= 1.5e-3   # one output interval
    assert np.max(np.abs(cs["i_f"] - np.interp(cs["time"], me["time"], me["i_f"]))) < 1e-2
    assert last(cs, "torque") == pytest.approx(last(me, "torque"), rel=2e-3)


# ---- switched PWM -------------------------------------------------------------------

@pytest.mark.slow
def test_pwm_average_current_matches_the_averaged_model(path):
    """Locked rotor, 1500 N.m, GTO at 138 Hz: the period-averaged current equals the
    averaged model's; the ripple is the RL response to the square wave,
    (v/R)*(1-exp(-dT/tau))*(1-exp(-(1-d)T/tau))/(1-exp(-T/tau)), tau = L/R (about
    240 A peak to peak); the DC-link power covers R*mean(i_a^2) (no e_b)."""
    f, stop = 138.0, 0.4
    per = 1.0 / f
    avg = sim(path, stop, (V_DC, 0.0, 1500.0), start=ESTABLISHED, outputs=("i_a", "duty"), step=1e-4)
    pw = sim(path, stop, (V_DC, 0.0, 1500.0), step=1e-5,
             start={**ESTABLISHED, "pwm": True, "f_pwm": f, "solver_step": 1e-5},
             outputs=("i_a", "duty", "i_dc", "gate"))
    n = int(round(20 * per / 1e-5))                       # the last 20 periods
    i_pw, i_avg = pw["i_a"][-n:], last(avg, "i_a")
    assert i_pw.mean() == pytest.approx(i_avg, rel=5e-3)
    d = last(avg, "duty")
    tau = L_ARM / R_ARM
    ripple = (V_DC / R_ARM) * (1 - math.exp(-d * per / tau)) * (1 - math.exp(-(1 - d) * per / tau)) \
        / (1 - math.exp(-per / tau))
    assert np.ptp(i_pw) == pytest.approx(ripple, rel=0.03)
    assert np.mean(pw["gate"][-n:]) == pytest.approx(d, abs=0.01)
    assert np.mean(V_DC * pw["i_dc"][-n:]) == pytest.approx(R_ARM * np.mean(i_pw ** 2), rel=0.01)


def test_pwm_model_exchange_matches_co_simulation(path):
    start = {**ESTABLISHED, "pwm": True}
    cs = sim(path, 0.1, (V_DC, 30.0, 1500.0), start={**start, "solver_step": 1e-6}, outputs=("i_a",),
             step=1e-4)
    me = sim(path, 0.1, (V_DC, 30.0, 1500.0), start=start, outputs=("i_a",), step=1e-4,
             fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8)
    b = np.interp(cs["time"], me["time"], me["i_a"])
    assert np.max(np.abs(b - cs["i_a"])) < 1.0          # A, of a 240 A ripple


# ---- energy audit -------------------------------------------------------------------

def test_energy_audit_of_the_averaged_model(path):
    """Accelerating through field weakening: e_dc = (Ke/Kt)*e_mech + e_loss_armature +
    change of (Lq+L2)*i_a^2/2 (the e_b*i_a the circuit converts is torque*omega*Ke/Kt,
    docs/design.md, decision 10), to 1e-5; e_field = e_loss_field + change of Lf*i_f^2/2."""
    rows = [(0.0, V_DC, 0.0, 2000.0), (10.0, 700.0, 300.0, 1500.0)]
    outs = ("e_dc", "e_mech", "e_loss_armature", "w_armature", "e_field", "e_loss_field", "w_field", "i_f")
    r = sim(path, 10.0, rows, start={**ESTABLISHED, "Rq": 0.1128}, outputs=outs, step=1e-2)
    e_dc = last(r, "e_dc")
    balance = KE / KT * last(r, "e_mech") + last(r, "e_loss_armature") + last(r, "w_armature") - r["w_armature"][0]
    assert e_dc > 1e6
    assert balance == pytest.approx(e_dc, rel=1e-5)
    # without the Kt/Ke correction the audit is off by the 0.8 %
    naive = last(r, "e_mech") + last(r, "e_loss_armature") + last(r, "w_armature") - r["w_armature"][0]
    assert abs(naive - e_dc) > 3e-3 * e_dc
    assert last(r, "i_f") < 0.6 * IF_FULL                       # the run did weaken the field
    assert last(r, "e_field") == pytest.approx(
        last(r, "e_loss_field") + last(r, "w_field") - r["w_field"][0], rel=1e-6)


# ---- two instances --------------------------------------------------------------------

def _instance_run(fmu, s, inputs, start):
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    fmu.set_values(s, start)
    fmu.set_values(s, inputs)
    s.exitInitializationMode()


def test_two_instances_side_by_side_are_independent(path):
    fmu = Loaded(path)
    try:
        names = ["torque", "i_a", "i_f", "i_dc", "e_dc"]
        vrs = [fmu.vr(n) for n in names]
        cases = [({"v_dc": V_DC, "omega_m": 30.0, "torque_ref": 1500.0}, ESTABLISHED),
                 ({"v_dc": 700.0, "omega_m": 120.0, "torque_ref": -1200.0}, {})]
        h, n = 1e-3, 400

        def alone(case):
            s = fmu.slave("alone")
            _instance_run(fmu, s, *case)
            out = []
            for k in range(n):
                s.doStep(k * h, h)
                out.append(s.getReal(vrs))
            s.terminate(); s.freeInstance()
            return np.array(out)

        ref = [alone(c) for c in cases]
        s1, s2 = fmu.slave("group1"), fmu.slave("group2")
        _instance_run(fmu, s1, *cases[0])
        _instance_run(fmu, s2, *cases[1])
        out1, out2 = [], []
        for k in range(n):
            s1.doStep(k * h, h)
            s2.doStep(k * h, h)
            out1.append(s1.getReal(vrs))
            out2.append(s2.getReal(vrs))
        s1.terminate(); s1.freeInstance()
        s2.terminate(); s2.freeInstance()
        assert np.array_equal(np.array(out1), ref[0])
        assert np.array_equal(np.array(out2), ref[1])
        assert not np.array_equal(ref[0], ref[1])
    finally:
        fmu.cleanup()


# ---- bad input ------------------------------------------------------------------------

@pytest.fixture
def loaded(path):
    fmu = Loaded(path)
    yield fmu
    fmu.cleanup()


@pytest.mark.parametrize("name, value", [("Rq", 0.0), ("Rq", -1.128), ("Lq", 0.0), ("Lq", -2e-3),
                                          ("Rf", 0.0), ("Lf", 0.0), ("Kt", 0.0), ("iref", -460.0),
                                          ("k_eb", 1.5), ("f_current", 0.0)])
def test_non_positive_circuit_parameters_are_rejected(loaded, capsys, name, value):
    s = loaded.slave()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    before = s.getReal([loaded.vr(name)])[0]
    with pytest.raises(FMICallException):
        s.setReal([loaded.vr(name)], [value])
    assert f"'{name}' = {value:g}" in capsys.readouterr().out
    assert s.getReal([loaded.vr(name)])[0] == before
    # the instance is unharmed and runs
    loaded.set_values(s, {"v_dc": V_DC, "omega_m": 0.0, "torque_ref": 1000.0})
    s.exitInitializationMode()
    s.doStep(0.0, 0.01)
    assert s.getReal([loaded.vr("i_a")])[0] >= 0.0
    s.terminate(); s.freeInstance()


def test_nan_torque_ref_and_negative_v_dc_are_rejected_while_running(loaded, capsys):
    s = loaded.slave()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    loaded.set_values(s, {**ESTABLISHED, "v_dc": V_DC, "omega_m": 30.0, "torque_ref": 1500.0})
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
    with pytest.raises(FMICallException):
        s.setReal([loaded.vr("torque_ref")], [float("nan")])
    with pytest.raises(FMICallException):
        s.setReal([loaded.vr("v_dc")], [-10.0])
    out = capsys.readouterr().out
    assert "'torque_ref' rejects non-finite value" in out and "'v_dc' = -10" in out
    assert s.getReal([loaded.vr("torque_ref"), loaded.vr("v_dc")]) == [1500.0, V_DC]
    s.doStep(0.1, 0.1)
    assert s.getReal([loaded.vr("torque")])[0] == pytest.approx(1500.0, rel=1e-3)
    s.terminate(); s.freeInstance()


def test_if_min_not_below_if_max_fails_initialization(loaded, capsys):
    s = loaded.slave()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    loaded.set_values(s, {"if_min": 25.0})          # above if_max = 23 A
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    assert "if_min = 25 A must be below if_max = 23 A" in capsys.readouterr().out
    s.freeInstance()


def test_reversal_withdrawn_midway_never_gives_torque_against_the_request(path):
    """A braking request withdrawn while the field is reversing (the traction loop
    hunting around zero torque): the induced voltage still has the old sign while the
    circuit already has the new one, and must not drive armature current through the
    diodes. Any torque against the request stays below what the residual current
    iv_rf can give at full field: 2*Kt*phi(uf/Rf, iv_rf)*iv_rf."""
    # (before the fix the old-sign induced voltage drove about 280 A through the
    # freewheel diode in phase 2: 600 N.m against the request)
    w = 150.0
    rows = [(0.0, V_DC, w, 1000.0), (1.0, V_DC, w, 1000.0), (1.0, V_DC, w, -1000.0),
            (1.6, V_DC, w, -1000.0), (1.6, V_DC, w, 1000.0), (5.0, V_DC, w, 1000.0)]
    r = sim(path, 5.0, rows, start={**ESTABLISHED, **AT_ONCE},
            outputs=("torque", "torque_ref", "i_a", "i_f", "reversal_phase", "torque_max"))
    # while the current runs down (phase 1) the old torque decays; once the field
    # reverses (phase 2) and after (phase 0) nothing may push against the request
    against = (np.sign(r["torque"]) != np.sign(r["torque_ref"])) & (r["reversal_phase"] != 1)
    bound = 2 * KT * flux(IF_FULL, IV_RF) * IV_RF
    assert np.max(np.abs(r["torque"][against]), initial=0.0) <= bound + 1e-9
    assert set(np.unique(r["reversal_phase"])) >= {1, 2}   # the reversal did start
    # and motoring came back, near what field weakening allows at 150 rad/s (literal
    # Rq; the field is still settling after its double reversal)
    assert last(r, "torque") > 0.9 * min(1000.0, last(r, "torque_max"))
    assert np.all(r["i_a"] >= 0.0)


def test_events_are_located_inside_the_solver_step(path):
    """The framework locates an event indicator's crossing inside a Co-Simulation
    sub-step (bisection) instead of switching at the sub-step's end: a field reversal
    integrated with solver_step 1 ms follows the 10 us reference within 1 A of armature
    current (switching at sub-step ends, the same run is off by about 100 A)."""
    w = 150.0
    rows = [(0.0, V_DC, w, 1000.0), (0.5, V_DC, w, 1000.0), (0.5, V_DC, w, -1000.0), (3.0, V_DC, w, -1000.0)]
    out = ("i_a", "i_f", "torque")
    coarse = sim(path, 3.0, rows, start={**ESTABLISHED, "solver_step": 1e-3}, outputs=out, step=1e-3)
    fine = sim(path, 3.0, rows, start={**ESTABLISHED, "solver_step": 1e-5}, outputs=out, step=1e-3)
    assert np.max(np.abs(coarse["i_a"] - fine["i_a"])) < 1.0          # A
    assert np.max(np.abs(coarse["torque"] - fine["torque"])) < 1.0    # N.m
    assert np.max(np.abs(coarse["i_f"] - fine["i_f"])) < 1e-4         # A


# ---- drive realism: voltage margin, field return, reversal hysteresis,
# ---- field converter on the DC link --------------------------------------------------

def saturation(i_f):
    """Eq 13's saturation term a*(1 - exp(-b*|i_f|)) (flux*100 before armature reaction)."""
    return A * (1.0 - np.exp(-B * np.abs(i_f)))


def test_open_circuit_voltage_margin_limits_the_field_at_high_speed(path):
    """Realistic Rq, 300 rad/s, full request, k_emf_open = 0.95: the field settles where
    the induced voltage without armature current would be 0.95*v_dc,
    2*Ke*a*(1 - exp(-b*i_f))/100*omega = 0.95*750 V, so i_f = -ln(1 - s/a)/b with
    s = 100*0.95*750/(2*Ke*omega); the torque is 2*Kt*phi(i_f, iref)*iref, and that is
    torque_max. When the request then falls to zero and the armature reaction with the
    current, |e_b| stays below v_dc: the chopper is never blocked."""
    rq, omega = 0.1128, 300.0
    rows = [(0.0, V_DC, omega, 5000.0), (12.0, V_DC, omega, 5000.0), (12.0, V_DC, omega, 0.0),
            (14.0, V_DC, omega, 0.0)]
    r = sim(path, 14.0, rows, start={**ESTABLISHED, "Rq": rq, "k_eb": K_EB, "k_emf_open": 0.95},
            outputs=("torque", "i_a", "i_f", "e_b", "torque_max"), step=1e-2)
    s_open = 100 * 0.95 * V_DC / (2 * KE * omega)
    i_open = -math.log(1 - s_open / A) / B
    k = np.searchsorted(r["time"], 11.99)
    assert r["i_f"][k] == pytest.approx(i_open, rel=2e-3)
    assert r["i_a"][k] == pytest.approx(IREF, rel=1e-6)
    torque = 2 * KT * flux(i_open, IREF) * IREF
    assert r["torque"][k] == pytest.approx(torque, rel=3e-3)
    assert r["torque_max"][k] == pytest.approx(torque, rel=1e-3)
    after = r["time"] > 12.0
    assert np.max(np.abs(r["e_b"][after])) < 0.96 * V_DC


def test_current_comes_back_only_with_the_field_after_a_reversal(path):
    """After the field reversal the armature current reference is limited to the cap
    times sat(i_f)/(field_return_fraction*sat(i_f_ref)): i_a never exceeds it (plus the
    20 Hz loop's lag, 5 % of iqm), and so the torque per ampere is never that of an
    almost absent field."""
    omega = 150.0
    rows = [(0.0, V_DC, omega, 800.0), (1.0, V_DC, omega, 800.0),
            (1.0, V_DC, omega, -3000.0), (6.0, V_DC, omega, -3000.0)]
    r = sim(path, 6.0, rows, start={**ESTABLISHED, **AT_ONCE},
            outputs=("i_a", "i_f", "i_f_ref", "reversal_phase"), step=1e-3)
    running_again = (r["time"] > 1.05) & (r["reversal_phase"] == 0)
    assert running_again.any()
    ratio = np.where(r["i_f"] < 0, saturation(r["i_f"]) / (0.8 * saturation(r["i_f_ref"])), 0.0)
    allowed = IQM * np.minimum(1.0, ratio) + 0.05 * IQM
    assert np.all(r["i_a"][running_again] <= allowed[running_again])
    assert np.max(r["i_a"][running_again]) > 0.9 * IQM * 0.5   # and it does come back


def test_reversal_waits_for_torque_and_time_hysteresis(path):
    """Defaults torque_deadband 150 N.m, reversal_delay 1 s: a braking request of
    100 N.m never reverses the field; one of 1500 N.m held 0.5 s and withdrawn does not
    either; held longer, the reversal sequence starts exactly 1 s after the request."""
    omega = 150.0
    small = [(0.0, V_DC, omega, 800.0), (1.0, V_DC, omega, 800.0), (1.0, V_DC, omega, -100.0), (4.0, V_DC, omega, -100.0)]
    r = sim(path, 4.0, small, start=ESTABLISHED, outputs=("reversal_phase", "braking"), step=1e-3)
    assert np.all(r["reversal_phase"] == 0) and not np.any(r["braking"])
    brief = [(0.0, V_DC, omega, 800.0), (1.0, V_DC, omega, 800.0), (1.0, V_DC, omega, -1500.0),
             (1.5, V_DC, omega, -1500.0), (1.5, V_DC, omega, 800.0), (4.0, V_DC, omega, 800.0)]
    r = sim(path, 4.0, brief, start=ESTABLISHED, outputs=("reversal_phase",), step=1e-3)
    assert np.all(r["reversal_phase"] == 0)
    held = [(0.0, V_DC, omega, 800.0), (1.0, V_DC, omega, 800.0), (1.0, V_DC, omega, -1500.0), (4.0, V_DC, omega, -1500.0)]
    r = sim(path, 4.0, held, start=ESTABLISHED, outputs=("reversal_phase",), step=1e-3)
    # (the current is already down: no torque is given against the request meanwhile,
    # so the sequence goes straight to reversing the field)
    t_reversal = r["time"][np.flatnonzero(r["reversal_phase"] != 0)[0]]
    assert t_reversal == pytest.approx(2.0, abs=1.5e-3)


def test_field_converter_on_the_dc_link_draws_the_excitation_power(path):
    """field_from_dc_link, at standstill with no torque: the field builds from zero with
    v_f = +uf; the converter draws i_dc = v_f*i_f/(eta*v_dc) (eta = 0.95), its losses are
    (1/eta - 1)*v_f*i_f, and e_dc = e_dc_field = e_field + e_loss_field_converter, with
    e_field = e_loss_field + Lf*i_f^2/2 (the field circuit's own balance)."""
    eta = 0.95
    r = sim(path, 5.0, (V_DC, 0.0, 0.0), start={"field_from_dc_link": True, "eta_field_converter": eta},
            outputs=("i_f", "v_f", "i_dc", "i_dc_field", "i_a", "e_dc", "e_dc_field", "e_field",
                     "e_loss_field", "e_loss_field_converter"), step=1e-3)
    assert np.all(r["v_f"][1:] == pytest.approx(UF))
    expected_i_dc = r["v_f"] * r["i_f"] / (eta * V_DC)
    assert np.max(np.abs(r["i_dc_field"] - expected_i_dc)) < 1e-9
    assert np.max(np.abs(r["i_dc"] - r["i_dc_field"] - r["i_a"])) < 1e-9   # duty*i_a with i_a = 0
    assert last(r, "e_dc") == pytest.approx(last(r, "e_dc_field"), rel=1e-9)
    assert last(r, "e_dc_field") == pytest.approx(last(r, "e_field") / eta, rel=1e-6)
    assert last(r, "e_loss_field_converter") == pytest.approx((1 / eta - 1) * last(r, "e_field"), rel=1e-6)
    i_f = last(r, "i_f")
    assert last(r, "e_field") == pytest.approx(last(r, "e_loss_field") + 0.5 * LF * i_f ** 2, rel=1e-6)
    # the ideal source (default) draws nothing from the link
    ideal = sim(path, 1.0, (V_DC, 0.0, 0.0), outputs=("i_dc", "e_dc_field"), step=1e-3)
    assert np.all(ideal["i_dc"] == 0.0) and last(ideal, "e_dc_field") == 0.0
