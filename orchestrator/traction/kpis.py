"""Summary KPIs of a traction run: distance, speeds, time to standstill, peak
currents, DC-link voltage range, slip and adhesion statistics per rail condition,
and the energy audit (:mod:`.energy`), from the recorded arrays: the times ``t`` and
the columns (``component.variable`` -> array)."""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .columns import RAIL_CONDITIONS, change, column, first_of, median, peak_abs, roles
from .energy import energy_summary


def time_to_standstill(t: np.ndarray, v: np.ndarray, v_stop: float = 0.01) -> float | None:
    """First time after the top speed at which |v| falls below v_stop (None if never)."""
    if len(v) == 0 or np.max(np.abs(v)) <= v_stop:
        return None
    i_top = int(np.argmax(np.abs(v)))
    below = np.flatnonzero(np.abs(v[i_top:]) < v_stop)
    return float(t[i_top + below[0]]) if below.size else None


def slip_statistics(t: np.ndarray, columns: Mapping[str, np.ndarray], vehicle: str,
                    controller: str | None) -> dict[str, dict]:
    """Slip and adhesion statistics in each rail condition window."""
    cond = column(columns, vehicle, "rail_condition")
    slip = column(columns, vehicle, "slip")
    mu = column(columns, vehicle, "mu")
    lam_opt = column(columns, controller, "lambda_opt")
    if slip is None:
        return {}
    if cond is None:
        cond = np.zeros_like(slip)
    out = {}
    # the codes from a set of the values: np.unique imports numpy.ma on its first call
    for code in sorted({int(c) for c in set(cond.tolist())}):
        mask = cond == code
        idx = np.flatnonzero(mask)
        s = {
            "duration_s": float(np.sum(np.diff(t)[mask[:-1]])) if len(t) > 1 else 0.0,
            "slip_mean": float(np.mean(slip[mask])),
            "slip_max_abs": float(np.max(np.abs(slip[mask]))),
            "slip_end": float(slip[idx[-1]]),
        }
        if mu is not None:
            s["mu_mean"] = float(np.mean(mu[mask]))
            s["mu_max_abs"] = float(np.max(np.abs(mu[mask])))
            s["mu_end"] = float(mu[idx[-1]])
        if lam_opt is not None:
            s["lambda_opt"] = median(lam_opt[mask])
        out[RAIL_CONDITIONS.get(code, str(code))] = s
    return out


def traction_kpis(t: np.ndarray, columns: Mapping[str, np.ndarray],
                  params: dict[str, float] | None = None) -> dict[str, Any]:
    """The railway numbers of summary.json, for whichever roles the columns hold."""
    found = roles(columns)
    veh, sup, ctl = first_of(found, "vehicle"), first_of(found, "supply"), first_of(found, "controller")
    x, v = column(columns, veh, "x"), column(columns, veh, "v")
    s: dict[str, Any] = {
        "distance_m": change(x),
        "top_speed_m_s": float(np.max(v)) if v is not None and len(v) else None,
        "time_to_standstill_s": time_to_standstill(t, v) if v is not None else None,
    }
    s.update(energy_summary(t, columns, found, params))
    s["peak_armature_current_A"] = max((peak_abs(column(columns, m, "i_a")) or 0.0 for m in found["motor"]), default=None)
    s["peak_armature_current_A_per_group"] = {m: peak_abs(column(columns, m, "i_a")) for m in found["motor"]}
    s["peak_line_current_A"] = peak_abs(column(columns, sup, "i_line"))
    vdc = column(columns, sup, "v_dc")
    s["min_v_dc_V"] = float(np.min(vdc)) if vdc is not None and len(vdc) else None
    s["max_v_dc_V"] = float(np.max(vdc)) if vdc is not None and len(vdc) else None
    s["slip_by_rail_condition"] = slip_statistics(t, columns, veh, ctl) if veh else {}
    return s
