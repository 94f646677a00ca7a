"""The MotorGroup's steady-state torque limit as a function of motor speed and DC-link
voltage, from the same equations as the FMU (fmus_src/MotorGroup/model.c:
field_limit, current_cap, torque_limit), so the figures can draw the available
traction force and its zones from the model's parameters instead of from samples.

Equations (paper section 1 and 2.2, Table 1; docs/design.md, decisions 8 to 10):
  flux, Eq 13:          phi = max(0, a*(1 - exp(-b*|i_f|)) - aa*|i_a|^nn)/100  [Wb]
  torque, Eq 15:        T = 2*Kt*phi*i_a            (group of two motors in series)
  induced voltage:      e_b = 2*Ke*phi*omega_m
  armature, steady:     v_a = e_b + (Rq+R2)*i_a,  v_a <= v_dc (duty 1)
  field weakening:      e_b <= e_b_ref = k_eb*v_dc - (Rq+R2)*i_a (motoring)
  voltage margin:       2*Ke*phi(i_f, 0)*omega_m <= k_emf_open*v_dc
                        (docs/design.md, decision 21)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

#: the zones of the motoring limit, in the order they follow each other with speed
ZONES = ("constant torque", "full field, current falling", "field weakening, current falling",
         "field weakening, constant power", "weakest field")


@dataclass(frozen=True)
class DriveParameters:
    """MotorGroup parameters the steady-state limit depends on (Table 1 defaults)."""
    Rq: float = 1.128
    R2: float = 0.0328
    Kt: float = 144.0
    Ke: float = 142.85
    uf: float = 267.0
    Rf: float = 11.72
    a: float = 2.6
    b: float = 0.08563
    aa: float = 0.000021
    nn: float = 1.5345
    iref: float = 460.0
    iqm: float = 500.0
    k_eb: float = 0.9
    if_max: float = 23.0
    if_min: float = 2.0
    k_emf_open: float = 0.95

    @classmethod
    def of(cls, params: dict[str, float], instance: str) -> "DriveParameters":
        """The values a run used for one MotorGroup instance ('motor_1.Rq', ...)."""
        return cls(**{f.name: float(params.get(f"{instance}.{f.name}", f.default)) for f in fields(cls)})


def saturation(p: DriveParameters, i_f: float) -> float:
    """Eq 13's saturation term a*(1 - exp(-b*|i_f|))."""
    return p.a * (1.0 - math.exp(-p.b * abs(i_f)))


def flux(p: DriveParameters, sat: float, i_a: float) -> float:
    """Eq 13 with the armature reaction, |phi| in Wb, from the saturation term."""
    return max(0.0, sat - p.aa * abs(i_a) ** p.nn) / 100.0


def field_limit(p: DriveParameters, omega_m: float, v_dc: float) -> float:
    """Highest field current: full field (if_max or uf/Rf), below the open-circuit
    voltage margin k_emf_open*v_dc, never below if_min."""
    if_full = min(p.if_max, p.uf / p.Rf)
    w = abs(omega_m)
    sat_open = 100.0 * p.k_emf_open * max(v_dc, 0.0) / (2.0 * p.Ke * w) if w > 0 else math.inf
    if sat_open >= p.a:
        return if_full
    i_open = -math.log(1.0 - sat_open / p.a) / p.b
    return max(min(if_full, i_open), min(p.if_min, if_full))


def current_cap(p: DriveParameters, omega_m: float, v_dc: float) -> float:
    """Motoring armature current cap: iref, in field weakening no more than the current
    of maximum torque k_eb*v_dc/(2R), blended by the field-weakening boundary."""
    r = p.Rq + p.R2
    e_max = p.k_eb * v_dc
    phi_full = flux(p, saturation(p, field_limit(p, omega_m, v_dc)), p.iref)
    i_opt = e_max / (2.0 * r)
    i_fw = (e_max - 2.0 * p.Ke * phi_full * abs(omega_m)) / r
    return min(max(max(i_opt, i_fw), 0.0), p.iref)


@dataclass(frozen=True)
class MotoringLimit:
    """Steady state at the motoring torque limit of one group."""
    torque: float   # N.m, 2*Kt*phi*i_a
    i_a: float      # A
    phi: float      # Wb
    zone: str       # one of ZONES


def motoring_limit(p: DriveParameters, omega_m: float, v_dc: float) -> MotoringLimit:
    """The group's steady-state motoring torque limit at this speed and v_dc: the
    fixed point of the armature reaction, as MotorGroup's torque_limit computes it."""
    r = p.Rq + p.R2
    w = abs(omega_m)
    i_lim = current_cap(p, omega_m, v_dc)
    if_top = field_limit(p, omega_m, v_dc)
    if_full = min(p.if_max, p.uf / p.Rf)
    sat_top = saturation(p, if_top)
    sat_low = saturation(p, min(p.if_min, if_top))
    ke2 = 2.0 * p.Ke
    i, phi_ss, phi_top, phi_low = i_lim, 0.0, 0.0, 0.0
    for _ in range(6):
        phi_top = flux(p, sat_top, i)
        phi_low = flux(p, sat_low, i)
        e_ref = max(0.0, p.k_eb * v_dc - r * i)
        phi_ss = phi_top
        if ke2 * phi_top * w > e_ref:
            phi_ss = max(phi_low, e_ref / (ke2 * w))
        i_next = min(max((v_dc - ke2 * phi_ss * w) / r, 0.0), i_lim)
        if abs(i_next - i) < 1e-9:
            break
        i = i_next
    at_full_field = phi_ss >= phi_top * (1 - 1e-9) and if_top >= if_full * (1 - 1e-9)
    # a constant current in field weakening (iref, or the torque optimum
    # k_eb*v_dc/(2R)) with e_b held constant is a constant power e_b*i
    i_opt = p.k_eb * v_dc / (2.0 * r)
    constant_current = abs(i - p.iref) < 1e-6 * p.iref or abs(i - i_opt) < 1e-6 * i_opt
    if phi_ss <= phi_low * (1 + 1e-9) and if_top > p.if_min:
        zone = ZONES[4]
    elif not at_full_field:
        zone = ZONES[3] if constant_current else ZONES[2]
    elif i >= p.iref * (1 - 1e-9):
        zone = ZONES[0]
    else:
        zone = ZONES[1]
    return MotoringLimit(2.0 * p.Kt * phi_ss * i, i, phi_ss, zone)


def zone_boundaries(speeds, limits: list[MotoringLimit]) -> list[tuple[str, float, float]]:
    """(zone, first speed, last speed) for each run of equal zones along the speeds."""
    out: list[tuple[str, float, float]] = []
    for v, lim in zip(speeds, limits):
        if out and out[-1][0] == lim.zone:
            out[-1] = (lim.zone, out[-1][1], float(v))
        else:
            out.append((lim.zone, float(v), float(v)))
    return out
