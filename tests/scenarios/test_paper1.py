"""Paper scenario 1 (Fig 4-13) over 270 s, all five FMUs (PowerSupply, two MotorGroups,
VehicleDynamics, SlipController); the checks parametrised by scenario also hold for
realistic1, which runs on the same timeline (tests/scenarios/test_realistic1.py has its own).
Expected values come from docs/design.md#scenarios (the profile) and the paper's equations
with Table 1, computed here."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import orchestrator
from orchestrator.scenario import builtin_scenarios

pytestmark = pytest.mark.slow  # every test here reads a whole 270 s run of paper1 or realistic1

G = 9.81
#: Eq 4 with Table 1
M_STC = 20000 + 32000 + 2 * 3 * (2 * 214 + 157 + 57) + 3 * 2500 + (120 + 60) * 4
K0, K1, K2 = 1203.4, 21.9086, 5.184  # Eq 6, 7


def reference_speed(t, phases):
    """Piecewise-constant acceleration profile [(t_end, a), ...] -> v(t)."""
    v, t0, out = 0.0, 0.0, np.zeros_like(t)
    for t1, a in phases:
        m = (t >= t0) & (t <= t1)
        out[m] = v + a * (t[m] - t0)
        v += a * (t1 - t0)
        t0 = t1
    return out


#: docs/design.md#scenarios, paper scenario 1: +0.35 (0-10 s), +0.12 (10-50), 0, -0.035
#: (65-145), 0 in the curve, +0.05 (165-225), then braking to standstill (at 265 s)
V_225 = 0.35 * 10 + 0.12 * 40 - 0.035 * 80 + 0.05 * 60
PAPER1_PHASES = [(10, 0.35), (50, 0.12), (65, 0.0), (145, -0.035), (165, 0.0), (200, 0.05), (225, 0.05),
                 (265, -V_225 / 40), (270, 0.0)]


def between(result, t0, t1):
    d = result.data
    return d[(d.index >= t0) & (d.index <= t1)]


def test_paper1_records_every_20th_step_to_270_s(paper1):
    """270 s at 1 ms recorded every 20 steps (the scenario's decimation): the rows are
    t = 0, 0.02, ..., 270 s, 13 501 of them."""
    assert paper1.complete, paper1.error
    expected = np.arange(270_000 // 20 + 1) * 0.02
    assert paper1.data.index.to_numpy() == pytest.approx(expected, abs=1e-9)


def test_profile_is_the_design_profile(paper1):
    t = paper1.data.index.to_numpy()
    assert paper1.data["controller.v_ref"].to_numpy() == pytest.approx(reference_speed(t, PAPER1_PHASES), abs=1e-6)


#: tolerance per phase [m/s] on |v - v_ref|, from SETTLE_S after the phase starts
SPEED_TOLERANCE = 0.3
SETTLE_S = 3.0
#: Entering the 60 m curve adds Roeckl's 500/(60 - 30) N/kN = 10.5 kN (Eq 9) in one
#: step, six times the running resistance, with the literal drive near its torque
#: limit: the speed dips and is back within tolerance after 8 s.
CURVE_SETTLE_S = 8.0


@pytest.mark.parametrize("t0, t1", [(0, 10), (10, 50), (50, 65), (65, 145), (145, 165), (165, 200), (200, 225),
                                    (225, 265), (265, 270)])
def test_speed_follows_the_profile_in_every_phase(paper1, t0, t1):
    w = between(paper1, t0 + (CURVE_SETTLE_S if t0 == 145 else SETTLE_S), t1)
    err = np.abs(w["vehicle.v"].to_numpy() - reference_speed(w.index.to_numpy(), PAPER1_PHASES))
    assert err.max() < SPEED_TOLERANCE, f"{t0}-{t1} s: max |v - v_ref| = {err.max():.3f} m/s"


def test_standstill_at_the_end(paper1):
    assert abs(paper1.data["vehicle.v"].iloc[-1]) < 0.05
    assert paper1.summary["time_to_standstill_s"] == pytest.approx(265.0, abs=5.0)
    # distance: the integral of the reference profile, within 1 %
    t = np.linspace(0, 270, 27001)
    assert paper1.summary["distance_m"] == pytest.approx(np.trapezoid(reference_speed(t, PAPER1_PHASES), t), rel=0.01)


def test_dc_link_voltage_stays_in_the_network_range(paper1):
    vdc = paper1.data["supply.v_dc"].to_numpy()
    assert vdc.min() >= 500.0 and vdc.max() <= 900.0
    assert paper1.summary["min_v_dc_V"] >= 500.0 and paper1.summary["max_v_dc_V"] <= 900.0


def test_field_weakening_as_speed_rises(paper1):
    """Fig 10/11: full field (uf/Rf of Table 1) at low speed, i_f falls as speed rises."""
    i_f_full = 267.0 / 11.72
    for m in ("motor_1", "motor_2"):
        start = between(paper1, 0.5, 1.0)[f"{m}.i_f"].to_numpy()
        assert start == pytest.approx(i_f_full, rel=0.05)
        accel = between(paper1, 10.0, 50.0)
        v, i_f = accel["vehicle.v"].to_numpy(), accel[f"{m}.i_f"].to_numpy()
        assert i_f[-1] < 0.8 * i_f_full
        assert np.corrcoef(v, i_f)[0, 1] < -0.8  # falls as speed rises
        phi = accel[f"{m}.phi"].to_numpy()
        assert phi[-1] < phi[0]


def test_resistances_follow_eq_6_to_9(paper1):
    # cruising 50-65 s on level straight track: F_R = k0 + k1 V + k2 V^2 (Eq 6, 7)
    w = between(paper1, 55.0, 65.0)
    v = w["vehicle.v"].to_numpy()
    assert w["vehicle.f_resistance"].to_numpy() == pytest.approx(K0 + K1 * v + K2 * v ** 2, rel=1e-6)
    # the 60 m curve, 146-165 s: Roeckl Eq 9 with Cr1 = 500, Cr2 = 30 (R < 350 m), N/kN
    w = between(paper1, 146.0, 164.9)
    assert w["vehicle.f_curve"].to_numpy() == pytest.approx(500 / (60 - 30) * M_STC * G / 1000, rel=1e-6)
    # the 2 per mille grade, 166-199 s: Eq 8 with decision 5
    w = between(paper1, 166.0, 199.0)
    assert w["vehicle.f_grad"].to_numpy() == pytest.approx(M_STC * G * math.sin(math.atan(2 / 1000)), rel=1e-6)


#: the energy audit's residual (docs/design.md, energy audit) relative to the line
#: energy: measured -1.4e-5 (paper1) and -2.3e-5 (realistic1) with
#: `.venv/bin/python -m pytest tests/scenarios/test_paper1.py` (the summaries'
#: energy_balance_residual_relative); the tolerance is about 10 times the larger
ENERGY_RESIDUAL_TOLERANCE = 2.5e-4
#: integrals of the recorded rows (every 20 ms, trapezoid) against the FMUs' own energy
#: integrals (ode5 at 1 ms): measured within 7.6e-6 (paper1) and 2.2e-6 (realistic1) of
#: the energy drawn from the line; the tolerance is 13 times the larger
ROW_INTEGRAL_TOLERANCE = 1e-4
#: Table 1: line resistance R1 [Ohm]
R1 = 0.1


def integral(data, values):
    """Trapezoid integral of a recorded quantity over the run [unit * s]."""
    return float(np.trapezoid(values, data.index.to_numpy()))


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_energy_drawn_and_returned_are_the_line_power_integrals(request, name):
    """p_line = u_line i_line; the energy drawn is the integral of its positive part, the
    energy returned (e_regen) of its negative part, e_line their difference (PowerSupply's
    variable descriptions); the line loss is R1 times the integral of i_line^2 with
    R1 = 0.1 Ohm of Table 1; the mechanical brake's energy the integral of f_brake |v|.
    summary.json reports the FMUs' integrals at the end of the run."""
    r = request.getfixturevalue(name)
    d, s = r.data, r.summary
    p_line = d["supply.p_line"].to_numpy()
    assert p_line == pytest.approx(d["supply.u_line"].to_numpy() * d["supply.i_line"].to_numpy(), rel=1e-12)
    e_line, e_regen = d["supply.e_line"].to_numpy(), d["supply.e_regen"].to_numpy()
    drawn = e_line[-1] + e_regen[-1]
    assert s["energy_from_line_J"] == pytest.approx(e_line[-1] - e_line[0], rel=1e-12)
    assert s["energy_returned_to_line_J"] == pytest.approx(e_regen[-1] - e_regen[0], rel=1e-12)
    assert s["energy_drawn_from_line_J"] == pytest.approx(drawn, rel=1e-12)
    tolerance = ROW_INTEGRAL_TOLERANCE * drawn
    assert abs(integral(d, np.maximum(p_line, 0.0)) - drawn) < tolerance
    assert abs(integral(d, np.maximum(-p_line, 0.0)) - e_regen[-1]) < tolerance
    assert abs(integral(d, p_line) - e_line[-1]) < tolerance
    # both runs brake electrically into a receptive line (measured: 19 % of the energy
    # drawn in paper1, 37 % in realistic1), so the negative part is not empty
    assert e_regen[-1] > 0.05 * drawn
    line_loss = R1 * integral(d, d["supply.i_line"].to_numpy() ** 2)
    assert s["energy_line_losses_J"] == pytest.approx(line_loss, rel=ROW_INTEGRAL_TOLERANCE)
    brake = integral(d, d["vehicle.f_brake_applied"].to_numpy() * np.abs(d["vehicle.v"].to_numpy()))
    assert abs(s["energy_mechanical_brake_J"] - brake) < tolerance
    # the braking chopper conducts from v_chopper_on = 880 V only
    assert s["max_v_dc_V"] < 880.0 and s["energy_brake_resistor_J"] == 0.0


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_energy_balance_closes(request, name):
    s = request.getfixturevalue(name).summary
    assert s["energy_balance_residual_J"] is not None, s.get("energy_balance_missing")
    assert abs(s["energy_balance_residual_relative"]) < ENERGY_RESIDUAL_TOLERANCE
    assert s["energy_balance_residual_relative"] == pytest.approx(
        s["energy_balance_residual_J"] / s["energy_from_line_J"], rel=1e-9)


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_distance_is_the_integral_of_the_speed(request, name):
    """x is the integral of v: the trapezoid rule over the recorded rows errs by at most
    dt^2/12 times the total variation of the acceleration (measured 1.5e-5 m in paper1,
    3.2e-5 m in realistic1, against bounds of 1.2e-4 and 2.4e-4 m); the tolerance is
    twice the bound, as the rows see only part of the acceleration's variation."""
    d, s = request.getfixturevalue(name).data, request.getfixturevalue(name).summary
    t, v, x = d.index.to_numpy(), d["vehicle.v"].to_numpy(), d["vehicle.x"].to_numpy()
    dt = np.max(np.diff(t))
    bound = dt ** 2 / 12 * np.sum(np.abs(np.diff(d["vehicle.a"].to_numpy())))
    from_speed = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert np.max(np.abs(x - x[0] - from_speed)) < 2 * bound
    assert s["distance_m"] == pytest.approx(x[-1] - x[0], rel=1e-12)


#: Table 1 motor data (MotorGroup defaults)
KT, KE, R2, UF, RF, IF_MAX, IF_MIN = 144.0, 142.85, 0.0328, 267.0, 11.72, 23.0, 2.0
AA_SAT, NN_SAT = 0.000021, 1.5345  # Eq 13 armature reaction
#: MotorGroup: share of v_dc given to the induced voltage, open-circuit voltage margin
K_EB, K_EMF_OPEN = 0.9, 0.95
#: Rq per scenario: Table 1 literal (decision 9), realistic1's 0.1128 Ohm
RQ = {"paper1": 1.128, "realistic1": 0.1128}


def flux(i_f, i_a):
    """Eq 13 with the armature reaction (decision 8): |phi| [Wb]."""
    return np.maximum(saturation(i_f) - AA_SAT * np.abs(i_a) ** NN_SAT, 0.0) / 100.0


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_torque_is_eq_15_of_the_flux_and_current(request, name):
    """At every recorded row each group's torque is 2 Kt phi i_a (Eq 15, two motors,
    Kt = 144 of Table 1) with phi of Eq 13 from i_f and i_a (decision 8), and the
    vehicle gets that torque (measured: equal to the last bit; 1e-12 of the largest
    torque allows for round-off)."""
    d = request.getfixturevalue(name).data
    for m, vehicle_input in (("motor_1", "vehicle.torque_1"), ("motor_2", "vehicle.torque_2")):
        i_a, i_f, phi = d[f"{m}.i_a"].to_numpy(), d[f"{m}.i_f"].to_numpy(), d[f"{m}.phi"].to_numpy()
        torque = d[f"{m}.torque"].to_numpy()
        scale = np.max(np.abs(torque))
        assert scale > 100.0, m  # the groups drive (paper1 up to 815 N.m per group)
        assert np.max(np.abs(phi - np.sign(i_f) * flux(i_f, i_a))) < 1e-12 * np.max(np.abs(phi)), m
        assert np.max(np.abs(torque - 2 * KT * phi * i_a)) < 1e-12 * scale, m
        assert np.array_equal(d[vehicle_input].to_numpy(), torque), m


def motoring_current_cap(v_dc, omega_m, rq):
    """MotorGroup's armature current cap when motoring, from Table 1: iref at low speed;
    in field weakening the larger of the current of maximum torque k_eb v_dc/(2 R) and
    the field-weakening boundary (k_eb v_dc - 2 Ke phi_full omega_m)/R, R = Rq + R2,
    phi_full of Eq 13 at the highest field the weakening allows (full field uf/Rf, or
    less where the open-circuit voltage 2 Ke phi(i_f, 0) omega_m would pass
    k_emf_open v_dc, decision 21) and the armature reaction of iref."""
    r = rq + R2
    w = np.abs(omega_m)
    if_full = min(IF_MAX, UF / RF)
    with np.errstate(divide="ignore", invalid="ignore"):
        sat_open = np.where(w > 0, 100.0 * K_EMF_OPEN * np.maximum(v_dc, 0.0) / (2.0 * KE * w), np.inf)
        i_open = -np.log(1.0 - sat_open / A_SAT) / B_SAT
    field = np.where(sat_open >= A_SAT, if_full, np.maximum(np.minimum(if_full, i_open), min(IF_MIN, if_full)))
    phi_full = flux(field, IREF)
    i_weakening = (K_EB * v_dc - 2.0 * KE * phi_full * w) / r
    return np.clip(np.maximum(K_EB * v_dc / (2.0 * r), i_weakening), 0.0, IREF)


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_armature_current_within_the_current_cap(request, name):
    """The current reference never exceeds the cap computed from Table 1 (iqm braking,
    the field-weakening cap motoring), the current follows within the loop's lag, and
    the peak in summary.json is below the largest cap. realistic1's braking from 20 m/s
    asks for more than iqm: its peak is iqm (500 A)."""
    r = request.getfixturevalue(name)
    d = r.data
    for m in ("motor_1", "motor_2"):
        braking = d[f"{m}.braking"].to_numpy() > 0.5
        cap = np.where(braking, IQM, motoring_current_cap(d[f"{m}.v_dc"].to_numpy(), d[f"{m}.omega_m"].to_numpy(),
                                                          RQ[name]))
        i_a_ref, i_a = d[f"{m}.i_a_ref"].to_numpy(), np.abs(d[f"{m}.i_a"].to_numpy())
        assert np.max(i_a_ref - cap) <= 1e-9 * IQM, (m, d.index[np.argmax(i_a_ref - cap)])
        assert np.max(i_a - cap * (1 + LAG_MARGIN)) <= 0.0, (m, d.index[np.argmax(i_a - cap)])
        assert r.summary["peak_armature_current_A_per_group"][m] == pytest.approx(np.max(i_a), rel=1e-12)
        if name == "realistic1":
            assert np.max(i_a) == pytest.approx(IQM, rel=1e-9), m
    assert r.summary["peak_armature_current_A"] <= IQM


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_field_weakening_starts_where_the_full_field_emf_reaches_its_reference(request, name):
    """Section 1: the field is weakened once the induced voltage at full field,
    e_b = 2 Ke phi(uf/Rf, i_a) omega_m (Eq 13, 15), reaches the reference
    e_b_ref = k_eb v_dc - (Rq + R2) i_a_ref. The reference is that formula on every
    row of the first acceleration (field established, i_a_ref the torque's demand); i_f leaves its maximum uf/Rf (by 0.5 %) no earlier than the first row
    where the full-field EMF reaches it, and within 1 s after (the field and weakening
    loops, 1 Hz and 0.3 Hz, lag: measured 0.28 s in paper1, 0.10 s in realistic1)."""
    d = request.getfixturevalue(name).data
    t = d.index.to_numpy()
    i_f_full = UF / RF
    for m in ("motor_1", "motor_2"):
        v_dc, omega_m = d[f"{m}.v_dc"].to_numpy(), np.abs(d[f"{m}.omega_m"].to_numpy())
        i_a, i_a_ref, i_f = d[f"{m}.i_a"].to_numpy(), d[f"{m}.i_a_ref"].to_numpy(), d[f"{m}.i_f"].to_numpy()
        e_ref = np.maximum(K_EB * v_dc - (RQ[name] + R2) * i_a_ref, 0.0)
        first_acceleration = (d[f"{m}.braking"].to_numpy() < 0.5) & (t > 1.0) & (t < 50.0)
        error = np.abs(d[f"{m}.e_b_ref"].to_numpy() - e_ref)[first_acceleration]
        assert np.max(error) < 1e-9 * K_EB * np.max(v_dc), m
        full_field_emf = 2 * KE * flux(i_f_full, i_a) * omega_m
        reached = np.flatnonzero(first_acceleration & (full_field_emf >= e_ref))
        left = np.flatnonzero(first_acceleration & (i_f < 0.995 * i_f_full))
        assert reached.size and left.size, m
        assert np.all(i_f[(t > 1.0) & (t < t[reached[0]])] > 0.995 * i_f_full), m  # full field before
        lag = t[left[0]] - t[reached[0]]
        assert 0.0 <= lag < 1.0, (m, t[reached[0]], t[left[0]])


def test_summary_numbers(paper1):
    s = paper1.summary
    assert s["top_speed_m_s"] == pytest.approx(np.max(paper1.data["vehicle.v"].to_numpy()), rel=1e-12)
    assert s["top_speed_m_s"] == pytest.approx(V_225, abs=SPEED_TOLERANCE)
    assert s["peak_line_current_A"] == pytest.approx(np.max(np.abs(paper1.data["supply.i_line"].to_numpy())), rel=1e-12)


#: orchestrator.traction.figures draws each figure 8 x 4.5 in at 110 dpi
FIGURE_PIXELS = (8 * 110, round(4.5 * 110))


def png_size(path):
    """(width, height) from a PNG's IHDR chunk; AssertionError if it is no PNG."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_paper_figures_written(paper1):
    """The scenario's figures 4 to 13 (its "plots"), each a PNG of the drawn size."""
    from orchestrator.traction.figures import FIGURE_FILES
    for n in (4, 5, 6, 7, 8, 9, 10, 11, 12, 13):
        path = paper1.out_dir / FIGURE_FILES[n]
        assert path.is_file(), n
        assert png_size(path) == FIGURE_PIXELS, n
    assert not any(p.name.startswith("fig14") for p in paper1.out_dir.iterdir())  # paper2's figures are not drawn


# -- master properties on the five-FMU system, first 30 s --------------------------------------

@pytest.fixture(scope="module")
def short_gs():
    return orchestrator.run("paper1", stop_time_s=30.0)


def compare(a, b, tolerances):
    """Largest difference of each column at common times, relative to the column's
    largest value, against its tolerance."""
    fa = a.data
    fb = b.data.reindex(fa.index, method="nearest", tolerance=1e-9)
    for col, tol in tolerances.items():
        x, y = fa[col].to_numpy(), fb[col].to_numpy()
        ok = ~np.isnan(y)
        assert ok.sum() > 0.9 * len(x)
        rel = np.max(np.abs(x[ok] - y[ok])) / max(np.max(np.abs(x)), 1e-12)
        assert rel < tol, f"{col}: {rel:.2e}"


#: Jacobi against Gauss-Seidel over 0-30 s, measured on these runs (compare's relative
#: differences printed): v 6.7e-5, x 2.4e-6, i_a 1.9e-3
#: (the current loop's transients), i_f 1.4e-6, v_dc 2.2e-5, e_line 4.9e-5; tolerances
#: 4 to 7 times those
JACOBI_TOLERANCES = {"vehicle.v": 3e-4, "vehicle.x": 1e-5, "motor_1.i_a": 1e-2, "motor_1.i_f": 1e-5,
                     "supply.v_dc": 1e-4, "supply.e_line": 2e-4}
#: 1 ms against 0.5 ms, measured: v 2.7e-7, x 1.1e-8, i_a 1.1e-3, i_f 1.7e-5, v_dc 1.6e-5,
#: e_line 4.9e-5; tolerances 4 to 9 times those
HALVING_TOLERANCES = {"vehicle.v": 2e-6, "vehicle.x": 1e-7, "motor_1.i_a": 5e-3, "motor_1.i_f": 1e-4,
                      "supply.v_dc": 1e-4, "supply.e_line": 2e-4}


def test_jacobi_agrees_with_gauss_seidel(short_gs):
    jac = orchestrator.run("paper1", stop_time_s=30.0, algorithm="jacobi")
    assert jac.complete and short_gs.complete
    compare(short_gs, jac, JACOBI_TOLERANCES)


def test_halving_the_step_changes_little(short_gs):
    fine = orchestrator.run("paper1", stop_time_s=30.0, step_s=5e-4)
    assert fine.complete
    compare(short_gs, fine, HALVING_TOLERANCES)


def test_set_override_reaches_the_fmu():
    """motor_1.Rq = 0.1128 (realistic1's armature) and supply.v_dc_start = 700 V over
    the first second: each group's armature loss is (Rq + R2) times the integral of
    i_a^2, with the overridden Rq for motor_1 and Table 1's 1.128 Ohm for motor_2; the
    DC link starts at 700 V. Recorded every step so the trapezoid rule follows the
    current's rise (measured within 1.7e-5 of the loss; tolerance 1e-3; the other Rq
    would be off by a factor 8)."""
    doc = json.loads(builtin_scenarios()["paper1"].read_text())
    doc["recording"]["interval_s"] = doc["algorithm"]["step_s"]
    doc["plots"] = []
    r = orchestrator.run(doc, stop_time_s=1.0, overrides=["motor_1.Rq=0.1128", "supply.v_dc_start=700"])
    assert r.complete, r.error
    d = r.data
    assert d["supply.v_dc"].iloc[0] == pytest.approx(700.0)
    for m, rq in (("motor_1", 0.1128), ("motor_2", 1.128)):
        loss = d[f"{m}.e_loss_armature"].to_numpy()
        assert loss[-1] > 100.0, m  # the groups carry current in the first second
        assert loss[-1] - loss[0] == pytest.approx((rq + R2) * integral(d, d[f"{m}.i_a"].to_numpy() ** 2), rel=1e-3), m


# ---- drive realism ------------------------------------------------------------
#: Table 1 / MotorGroup defaults: Eq 13 coefficients, current caps, field_return_fraction
A_SAT, B_SAT = 2.6, 0.08563
IREF, IQM, FIELD_RETURN = 460.0, 500.0, 0.8
#: the 20 Hz current loop lags a rising limit by about 8 ms: 5 % of the cap
LAG_MARGIN = 0.05


def saturation(i_f):
    """Eq 13's saturation term a*(1 - exp(-b*|i_f|))."""
    return A_SAT * (1.0 - np.exp(-B_SAT * np.abs(i_f)))


def current_the_field_allows(data, motor):
    """The armature current the field present allows: the cap (iqm braking, iref
    motoring) times sat(i_f)/(field_return_fraction*sat(i_f_ref)), at most the cap;
    zero while the field has the wrong sign (docs/design.md, decision 20)."""
    i_f, i_f_ref = data[f"{motor}.i_f"].to_numpy(), data[f"{motor}.i_f_ref"].to_numpy()
    cap = np.where(data[f"{motor}.braking"].to_numpy() > 0.5, IQM, IREF)
    same_sign = np.sign(i_f) == np.sign(i_f_ref)
    ratio = np.where(same_sign, saturation(i_f) / (FIELD_RETURN * saturation(i_f_ref)), 0.0)
    return cap * np.minimum(1.0, ratio), cap


@pytest.mark.parametrize("name", ["paper1", "realistic1"])
def test_armature_current_comes_back_only_with_the_field(request, name):
    """Before the fix the current jumped to the cap right after each field reversal
    with almost no flux (paper1: 278 A at phi = 0.0037 Wb; realistic1: 460 A at
    0.0022 Wb). Now |i_a| never exceeds what the field present allows (plus the
    loop's lag), and the peaks in summary.json are operating points with the field
    established in the direction asked for and carrying the current."""
    r = request.getfixturevalue(name)
    d = r.data
    for m in ("motor_1", "motor_2"):
        allowed, cap = current_the_field_allows(d, m)
        over = np.abs(d[f"{m}.i_a"].to_numpy()) - (allowed + LAG_MARGIN * cap)
        assert np.max(over) <= 0.0, (m, d.index[np.argmax(over)])
    peak_a = max(("motor_1", "motor_2"), key=lambda m: d[f"{m}.i_a"].abs().max())
    k = int(np.argmax(d[f"{peak_a}.i_a"].abs().to_numpy()))
    assert d[f"{peak_a}.i_a"].abs().iloc[k] == pytest.approx(r.summary["peak_armature_current_A"])
    k_line = int(np.argmax(d["supply.i_line"].abs().to_numpy()))
    assert d["supply.i_line"].abs().iloc[k_line] == pytest.approx(r.summary["peak_line_current_A"])
    for m in ("motor_1", "motor_2"):
        allowed, cap = current_the_field_allows(d, m)
        for row in (k, k_line):
            # at the peaks the field has the direction asked for and carries the current
            assert np.sign(d[f"{m}.i_f"].iloc[row]) == np.sign(d[f"{m}.i_f_ref"].iloc[row])
            assert abs(d[f"{m}.i_a"].iloc[row]) <= allowed[row] + LAG_MARGIN * cap[row], (m, d.index[row])


#: MotorGroup defaults (docs/design.md, decision 22): reversal hysteresis
TORQUE_DEADBAND, REVERSAL_DELAY_S = 150.0, 1.0
#: Table 1: gear ratio, wheel radius, bearing friction Bm of Eq 10
NG, R0, BM = 6.92, 0.34, 2.0
#: the no-slip loop mass of decision 2, m_stc + Jeqv*ng^2/r0^2 (Jeqv = 6.814 kg.m2, Eq after 10)
M_LOOP = M_STC + 6.8144 * NG ** 2 / R0 ** 2
#: stated: after each field reversal the armature current carries torque within this time
CURRENT_BACK_S = 1.0
#: |i_a| below this is "no current"; the recording interval of paper1 (decimation 20)
NO_CURRENT_A, RECORD_DT = 1.0, 0.02


def running_resistance_torque(v, omega_w):
    """Per-group shaft torque that balances the running resistance on level straight
    track: F_R of Eq 6 and 7 at the rim plus the bearing friction Bm*omega_w of Eq 10."""
    return ((K0 + K1 * v + K2 * v ** 2) * R0 / NG + BM * omega_w) / 2


def field_changes(data, motor):
    """(time, new direction) of each change of the field direction (braking flag)."""
    braking = data[f"{motor}.braking"].to_numpy() > 0.5
    k = np.flatnonzero(np.diff(braking.astype(int))) + 1
    return [(data.index[i], -1 if braking[i] else 1) for i in k]


def test_paper1_reverses_the_field_only_for_the_final_braking(paper1):
    """The -0.035 m/s2 of 65-145 s asks k_t*0.035 - the running resistance,
    about 0 N.m per group, far inside the 150 N.m deadband; before, the drive gave it no
    braking, the PI wound up until the request passed -150 N.m and the field reversed at
    132.8 s and back at 141.2 s. With blending on the achieved torque the mechanical
    brake gives it. The final braking, V_225/40 = 0.21 m/s2, asks
    k_t*0.21 - the resistance = 285 N.m per group: the one reversal, soon after 225 s.
    Each reversal follows a request beyond the deadband held for reversal_delay."""
    d = paper1.data
    k_t = M_LOOP * R0 / (2 * NG)
    assert k_t * 0.035 - running_resistance_torque(5.5, 5.5 / R0) < 0.1 * TORQUE_DEADBAND
    assert k_t * V_225 / 40 - running_resistance_torque(V_225, V_225 / R0) > 1.5 * TORQUE_DEADBAND
    request = d["controller.torque_ref"]
    for m in ("motor_1", "motor_2"):
        changes = field_changes(d, m)
        assert [direction for _, direction in changes] == [-1], (m, changes)
        for t_change, direction in changes:
            assert 225.0 < t_change < 225.0 + 3.0
            # a stretch of REVERSAL_DELAY_S (less one recording interval) before the
            # change with the request beyond the deadband in the new direction
            before = request[(request.index >= t_change - 3.0) & (request.index <= t_change)]
            beyond = (direction * before.to_numpy() > TORQUE_DEADBAND).astype(int)
            edges = np.diff(np.concatenate([[0], beyond, [0]]))
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
            longest = max((before.index[e] - before.index[s] for s, e in zip(starts, ends)), default=0.0)
            assert longest >= REVERSAL_DELAY_S - RECORD_DT, (m, t_change, longest)


def test_paper1_current_flows_after_each_reversal(paper1):
    """After each field reversal the armature current is back (above NO_CURRENT_A)
    within CURRENT_BACK_S, and a reversed (braking) field is never held longer than
    that at no current while the vehicle moves (before: about 8 s at 0 A after the
    reversal at 132.8 s, 135.6-141.2 s)."""
    d = paper1.data
    t = d.index.to_numpy()
    moving = d["controller.holding"].to_numpy() < 0.5
    for m in ("motor_1", "motor_2"):
        i_a = d[f"{m}.i_a"].abs().to_numpy()
        for t_change, _ in field_changes(d, m):
            after = (t >= t_change) & (t <= t_change + CURRENT_BACK_S)
            assert np.max(i_a[after]) > NO_CURRENT_A, (m, t_change)
        idle = (d[f"{m}.braking"].to_numpy() > 0.5) & (i_a < NO_CURRENT_A) & moving
        edges = np.diff(np.concatenate([[0], idle.astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        longest = max((t[e] - t[s] for s, e in zip(starts, ends)), default=0.0)
        assert longest <= CURRENT_BACK_S, (m, longest)


def test_paper1_acceleration_integral_does_not_wind_up(paper1):
    """70-145 s (after the step to -0.035 m/s2 has settled, before the curve): the
    acceleration error stays below 0.005 m/s2, so the PI's integral holds the torque
    the feed-forward k_t*a_ref does not cover, the running resistance (Eq 6, 7 and Bm
    of Eq 10 as shaft torque per group), within 5 N.m (3 % of the deadband), whether
    the motors give it (traction) or the mechanical brake does. Before, it wound from
    +54 to -94 N.m, 169 N.m off, with errors up to 0.36 m/s2 through the reversals."""
    w = between(paper1, 70.0, 145.0)
    e_a = w["controller.a_ref"].to_numpy() - w["controller.a_meas"].to_numpy()
    assert np.max(np.abs(e_a)) < 0.005
    expected = running_resistance_torque(w["vehicle.v"].to_numpy(), w["vehicle.omega_w"].to_numpy())
    assert np.max(np.abs(w["controller.int_accel"].to_numpy() - expected)) < 5.0
    # the mechanical brake gave the braking, the motors none of it
    braking = w["controller.torque_ref"].to_numpy() < 0.0
    assert braking.any() and np.all(w["controller.f_brake_ref"].to_numpy()[braking] > 0.0)
    assert np.all(np.abs(w["motor_1.torque"].to_numpy()[braking]) < 1.0)


