"""Results of a run: the table, the summary numbers, and writing them to a folder.

The table is a pandas DataFrame indexed by time (``time_s``) with one column per
recorded ``component.variable``. It is written as ``results.csv`` and
``results.parquet``, next to ``summary.json``. A run that stopped early is written as
``results.INCOMPLETE.csv`` / ``.parquet`` with ``"complete": false`` and the error in
``summary.json`` and an ``INCOMPLETE`` marker file, so a partial table is never
taken for a complete one. Files are written to temporary names and renamed, so an
interrupted write leaves no file that looks finished.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .master import RunData

#: variable names that identify a component's role (DESIGN.md section 3)
ROLE_SIGNATURES = {
    "vehicle": {"v", "x", "omega_w", "slip", "mu"},
    "supply": {"v_dc", "i_line", "e_line"},
    "motor": {"i_a", "i_f", "torque", "i_dc"},
    "controller": {"torque_ref", "lambda_opt"},
}

RAIL_CONDITIONS = {0: "dry", 1: "wet", 2: "low"}


@dataclass
class Result:
    """What :func:`orchestrator.run` returns."""

    scenario: str
    data: pd.DataFrame
    summary: dict[str, Any]
    complete: bool
    error: str | None = None
    out_dir: Path | None = None
    files: list[Path] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, column: str) -> pd.Series:
        return self.data[column]


# ---------------------------------------------------------------------------------
# table


def build_dataframe(run: RunData) -> pd.DataFrame:
    df = pd.DataFrame(run.columns, index=pd.Index(run.time_s, name="time_s"))
    return df


def roles(columns) -> dict[str, list[str]]:
    """Instance names by role, found from the recorded variable names."""
    per_instance: dict[str, set[str]] = {}
    for col in columns:
        inst, _, var = col.partition(".")
        per_instance.setdefault(inst, set()).add(var)
    out: dict[str, list[str]] = {r: [] for r in ROLE_SIGNATURES}
    for inst, vars_ in per_instance.items():
        for role, sig in ROLE_SIGNATURES.items():
            if sig <= vars_:
                out[role].append(inst)
    return out


# ---------------------------------------------------------------------------------
# summary numbers


def integrate(t: np.ndarray, y: np.ndarray) -> float:
    """Trapezoidal integral of y over t."""
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _col(df: pd.DataFrame, inst: str | None, var: str) -> np.ndarray | None:
    if inst is None:
        return None
    name = f"{inst}.{var}"
    return df[name].to_numpy(dtype=float) if name in df.columns else None


def _delta(y: np.ndarray | None) -> float | None:
    return None if y is None or len(y) == 0 else float(y[-1] - y[0])


def _peak_abs(y: np.ndarray | None) -> float | None:
    return None if y is None or len(y) == 0 else float(np.max(np.abs(y)))


def time_to_standstill(t: np.ndarray, v: np.ndarray, v_stop: float = 0.01) -> float | None:
    """First time after the top speed at which |v| falls below v_stop (None if never)."""
    if len(v) == 0 or np.max(np.abs(v)) <= v_stop:
        return None
    i_top = int(np.argmax(np.abs(v)))
    below = np.flatnonzero(np.abs(v[i_top:]) < v_stop)
    return float(t[i_top + below[0]]) if below.size else None


def slip_statistics(df: pd.DataFrame, vehicle: str, controller: str | None) -> dict[str, dict]:
    """Slip and adhesion statistics in each rail condition window."""
    cond = _col(df, vehicle, "rail_condition")
    slip = _col(df, vehicle, "slip")
    mu = _col(df, vehicle, "mu")
    lam_opt = _col(df, controller, "lambda_opt")
    if slip is None:
        return {}
    t = df.index.to_numpy()
    if cond is None:
        cond = np.zeros_like(slip)
    out = {}
    for code in sorted(set(int(c) for c in np.unique(cond))):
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
            s["lambda_opt"] = float(np.median(lam_opt[mask]))
        out[RAIL_CONDITIONS.get(code, str(code))] = s
    return out


def energy_summary(df: pd.DataFrame, r: dict[str, list[str]], params: dict[str, float] | None = None) -> dict[str, Any]:
    """Energy flows over the run and the balance residual, from the FMUs' energy outputs.

    The balance follows the energy from the line to where it ends (all in J):

        e_line (net, PowerSupply) = d(capacitor and line-inductor energy)
            + line/charging losses + braking resistor
            + sum over motor groups [armature losses + d(armature magnetic energy)
                                     + (Ke/Kt) * mechanical energy at the shafts]
        mechanical energy at the shafts (VehicleDynamics) = d(kinetic energy)
            + running resistance work (rolling, aero, curve: Eq 6, 7, 9)
            + gradient work (potential energy) + mechanical brake + wheel-rail creep
        + drive friction + gear losses

    The factor Ke/Kt (DESIGN decision 10, 142.85/144) is the 0.8 % by which the
    motors' mechanical power 2*Kt*phi*i_a*omega exceeds the electrical power
    2*Ke*phi*omega*i_a they convert. The excitation is fed by its own ideal source
    (decision 13): its energy is reported, not drawn from the line. The residual is
    what is left over; relative to the net line energy.
    """
    params = params or {}
    t = df.index.to_numpy()
    sup = r["supply"][0] if r["supply"] else None
    veh = r["vehicle"][0] if r["vehicle"] else None
    motors = r["motor"]
    def d(inst, *names):  # change over the run of the first of these columns present
        for var in names:
            y = _col(df, inst, var)
            if y is not None:
                return _delta(y)
        return None

    def motor_sum(var):
        vals = [d(m, var) for m in motors]
        return sum(vals) if motors and None not in vals else None

    e_line, e_regen = d(sup, "e_line"), d(sup, "e_regen")
    out: dict[str, Any] = {
        "energy_from_line_J": e_line,
        "energy_drawn_from_line_J": None if e_line is None or e_regen is None else e_line + e_regen,
        "energy_returned_to_line_J": e_regen,
        "energy_brake_resistor_J": d(sup, "e_brake_resistor"),
        "energy_line_losses_J": d(sup, "e_loss_line"),
        "energy_capacitor_change_J": d(sup, "e_capacitor"),
        "energy_line_inductor_change_J": d(sup, "e_inductor"),
        "energy_into_motor_groups_J": motor_sum("e_dc"),
        "energy_armature_losses_J": motor_sum("e_loss_armature"),
        "energy_armature_magnetic_change_J": motor_sum("w_armature"),
        "energy_motor_shafts_J": motor_sum("e_mech"),
        "energy_excitation_source_J": motor_sum("e_field"),
        "energy_excitation_losses_J": motor_sum("e_loss_field"),
        "energy_at_motor_shafts_vehicle_J": d(veh, "e_motor_in"),
        "energy_kinetic_change_J": d(veh, "e_kinetic", "kinetic_energy"),
        "energy_running_resistance_J": d(veh, "e_resistance"),
        "energy_potential_change_J": d(veh, "e_potential"),
        "energy_mechanical_brake_J": d(veh, "e_brake_mech"),
        "energy_wheel_rail_creep_J": d(veh, "e_slip"),
        "energy_drive_friction_J": d(veh, "e_bearing"),
        "energy_gear_losses_J": d(veh, "e_gear"),
    }
    if out["energy_mechanical_brake_J"] is None:
        f_brake, v = _col(df, veh, "f_brake"), _col(df, veh, "v")
        if f_brake is not None and v is not None:
            out["energy_mechanical_brake_J"] = integrate(t, f_brake * np.abs(v))
    loss_keys = ["energy_line_losses_J", "energy_brake_resistor_J", "energy_armature_losses_J",
                 "energy_wheel_rail_creep_J", "energy_drive_friction_J", "energy_gear_losses_J"]
    known_losses = [out[k] for k in loss_keys if out[k] is not None]
    out["energy_losses_J"] = sum(known_losses) if known_losses else None
    # Kt/Ke of the motor groups (decision 10)
    ratios = [params.get(f"{m}.Ke", 142.85) / params.get(f"{m}.Kt", 144.0) for m in motors]
    ke_over_kt = ratios[0] if ratios else 1.0
    mech_keys = ["energy_kinetic_change_J", "energy_running_resistance_J", "energy_potential_change_J",
                 "energy_mechanical_brake_J", "energy_wheel_rail_creep_J", "energy_drive_friction_J",
                 "energy_gear_losses_J"]
    elec_keys = ["energy_capacitor_change_J", "energy_line_inductor_change_J", "energy_line_losses_J",
                 "energy_brake_resistor_J", "energy_armature_losses_J", "energy_armature_magnetic_change_J"]
    missing = [k for k in mech_keys + elec_keys if out[k] is None]
    if e_line is None or not motors or missing:
        out["energy_balance_residual_J"] = None
        out["energy_balance_residual_relative"] = None
        out["energy_balance_missing"] = missing + ([] if e_line is not None else ["energy_from_line_J"])
        return out
    mech = sum(out[k] for k in mech_keys)
    elec = sum(out[k] for k in elec_keys)
    out["energy_kt_ke_difference_J"] = (1.0 - ke_over_kt) * mech
    residual = e_line - elec - ke_over_kt * mech
    out["energy_balance_residual_J"] = residual
    out["energy_balance_residual_relative"] = residual / abs(e_line) if abs(e_line) > 0 else None
    return out


def compute_summary(df: pd.DataFrame, run: RunData, scenario_name: str, method: str, step_s: float,
                    params: dict[str, float] | None = None) -> dict[str, Any]:
    r = roles(df.columns)
    t = df.index.to_numpy()
    veh = r["vehicle"][0] if r["vehicle"] else None
    sup = r["supply"][0] if r["supply"] else None
    ctl = r["controller"][0] if r["controller"] else None
    x, v = _col(df, veh, "x"), _col(df, veh, "v")
    s: dict[str, Any] = {
        "scenario": scenario_name,
        "complete": run.complete,
        "error": run.error,
        "algorithm": method,
        "step_s": step_s,
        "start_time_s": float(t[0]) if len(t) else None,
        "end_time_s": float(t[-1]) if len(t) else None,
        "macro_steps": run.steps_done,
        "wall_time_s": run.wall_time_s,
        "real_time_factor": (float(t[-1] - t[0]) / run.wall_time_s) if len(t) > 1 and run.wall_time_s > 0 else None,
        "distance_m": _delta(x),
        "top_speed_m_s": float(np.max(v)) if v is not None and len(v) else None,
        "time_to_standstill_s": time_to_standstill(t, v) if v is not None else None,
    }
    s.update(energy_summary(df, r, params))
    s["peak_armature_current_A"] = max((_peak_abs(_col(df, m, "i_a")) or 0.0 for m in r["motor"]), default=None)
    s["peak_armature_current_A_per_group"] = {m: _peak_abs(_col(df, m, "i_a")) for m in r["motor"]}
    s["peak_line_current_A"] = _peak_abs(_col(df, sup, "i_line"))
    vdc = _col(df, sup, "v_dc")
    s["min_v_dc_V"] = float(np.min(vdc)) if vdc is not None and len(vdc) else None
    s["max_v_dc_V"] = float(np.max(vdc)) if vdc is not None and len(vdc) else None
    s["slip_by_rail_condition"] = slip_statistics(df, veh, ctl) if veh else {}
    return s


# ---------------------------------------------------------------------------------
# writing


def _clean(obj):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _atomic(path: Path, write) -> Path:
    tmp = path.with_name(path.name + ".part")
    write(tmp)
    os.replace(tmp, path)
    return path


def write_results(out_dir: str | Path, df: pd.DataFrame, summary: dict, units: dict[str, str] | None = None) -> list[Path]:
    """Write the table (CSV, Parquet), summary.json and, if incomplete, a marker."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    complete = bool(summary.get("complete"))
    stem = "results" if complete else "results.INCOMPLETE"
    for stale in ("results.csv", "results.parquet", "results.INCOMPLETE.csv", "results.INCOMPLETE.parquet", "INCOMPLETE"):
        (out / stale).unlink(missing_ok=True)
    files = [
        _atomic(out / f"{stem}.csv", lambda p: df.to_csv(p, float_format="%.10g")),
        _atomic(out / f"{stem}.parquet", lambda p: df.to_parquet(p)),
    ]
    meta = dict(summary)
    if units:
        meta["units"] = units
    files.append(_atomic(out / "summary.json", lambda p: p.write_text(json.dumps(_clean(meta), indent=2) + "\n")))
    if not complete:
        files.append(_atomic(out / "INCOMPLETE", lambda p: p.write_text(
            "This run stopped before its stop time; the results hold what was recorded until then.\n"
            f"{summary.get('error')}\n")))
    return files
