"""The static motoring limit of Fig 12/13 (orchestrator.traction.drive_limits): at
three speeds it equals a hand calculation from Table 1 and the MotorGroup's
equations (Eq 13 flux, Eq 15 torque, e_b = 2*Ke*phi*omega_m, the e_b_ref share k_eb
and the voltage margin k_emf_open), and the MotorGroup FMU's own torque_max_motoring
output at the same operating points."""
from __future__ import annotations

import math

import pytest
from fmpy import simulate_fmu

from orchestrator import fmu_path
from orchestrator.traction.drive_limits import DriveParameters, motoring_limit

KT, KE = 144.0, 142.85
R2, UF, RF = 0.0328, 267.0, 11.72
A, B, AA, NN = 2.6, 0.08563, 0.000021, 1.5345
IREF, K_EB, K_OPEN = 460.0, 0.9, 0.95
NG, R0 = 6.92, 0.34
V_DC = 750.0


def flux(i_f, i_a):
    """Eq 13, Wb."""
    return max(0.0, A * (1 - math.exp(-B * i_f)) - AA * i_a ** NN) / 100


def omega(speed):
    """Motor speed of a vehicle speed without slip, ng*V/r0."""
    return speed * NG / R0


def hand_limits():
    """(Rq, vehicle speed, group torque) worked out by hand."""
    out = []
    # 1 m/s, Table 1 Rq: constant torque, full field uf/Rf and iref
    out.append((1.128, 1.0, 2 * KT * flux(UF / RF, IREF) * IREF))
    # 6 m/s, Table 1 Rq: field weakening at the current of maximum torque
    # i = k_eb*v_dc/(2R), with e_b = e_b_ref = k_eb*v_dc - R*i = k_eb*v_dc/2, so
    # torque = 2*Kt*phi*i = (Kt/Ke)*e_b*i/omega (constant power)
    r = 1.128 + R2
    i = K_EB * V_DC / (2 * r)
    out.append((1.128, 6.0, KT / KE * (K_EB * V_DC / 2) * i / omega(6.0)))
    # 12 m/s, realistic Rq = 0.1128: the voltage margin binds: the field whose
    # open-circuit EMF is 0.95*v_dc, i_f = -ln(1 - s/a)/b with
    # s = 100*0.95*v_dc/(2*Ke*omega); current iref (the chopper has headroom left)
    w = omega(12.0)
    s_open = 100 * K_OPEN * V_DC / (2 * KE * w)
    i_f = -math.log(1 - s_open / A) / B
    phi = flux(i_f, IREF)
    assert 2 * KE * phi * w + (0.1128 + R2) * IREF < V_DC         # iref fits under v_dc
    assert 2 * KE * phi * w < K_EB * V_DC - (0.1128 + R2) * IREF  # the margin, not e_b_ref, binds
    out.append((0.1128, 12.0, 2 * KT * phi * IREF))
    return out


@pytest.mark.parametrize("rq, speed, torque", hand_limits(), ids=["1 m/s", "6 m/s", "12 m/s realistic"])
def test_static_limit_equals_the_hand_calculation(rq, speed, torque):
    limit = motoring_limit(DriveParameters(Rq=rq), omega(speed), V_DC)
    assert limit.torque == pytest.approx(torque, rel=1e-6)


@pytest.mark.parametrize("rq, speed, torque", hand_limits(), ids=["1 m/s", "6 m/s", "12 m/s realistic"])
def test_motorgroup_fmu_gives_the_same_limit(rq, speed, torque):
    r = simulate_fmu(str(fmu_path("MotorGroup")), stop_time=1e-3, step_size=1e-3, output_interval=1e-3,
                     start_values={"Rq": rq, "v_dc": V_DC, "omega_m": omega(speed), "i_f_start": UF / RF},
                     output=["torque_max_motoring"])
    assert float(r["torque_max_motoring"][-1]) == pytest.approx(torque, rel=1e-6)


def test_zones_follow_each_other_with_speed():
    """Table 1: constant torque at 1 m/s, field weakening at constant power at 6 m/s."""
    p = DriveParameters()
    assert motoring_limit(p, omega(1.0), V_DC).zone == "constant torque"
    assert motoring_limit(p, omega(6.0), V_DC).zone == "field weakening, constant power"
    # between them the current cap falls from iref to the torque optimum
    assert motoring_limit(p, omega(2.0), V_DC).zone == "field weakening, current falling"
