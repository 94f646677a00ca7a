"""PNG plots reproducing the paper's figures 4 to 18 for a run (matplotlib, Agg).

Figures 4-13 are the traction run of scenario 1 (speed, acceleration, slip, forces,
motor currents and fluxes, traction characteristics); figures 14-18 the slip control
run of scenario 2 (wheel and vehicle speed, adhesion coefficient, control torque,
actual vs optimal slip, the mu-lambda trajectory over the Burckhardt curves, Eq 12).
Each figure needs some recorded columns; one whose columns are missing is skipped.
"""
from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from .columns import RAIL_CONDITIONS, roles
from .drive_limits import ZONES, DriveParameters, motoring_limit, zone_boundaries

if TYPE_CHECKING:  # the figures take a DataFrame; FIGURE_FILES is read without pandas (the report)
    import pandas as pd

log = logging.getLogger(__name__)

#: Table 1 Burckhardt parameters (alpha1, alpha2, alpha3) per rail condition (Eq 12)
BURCKHARDT_TABLE1 = {"dry": (0.4048, 2.0148, 0.0751), "wet": (0.1417, 2.0148, 0.0263), "low": (0.0405, 2.0147, 0.0075)}
#: Table 1 values used when the vehicle FMU does not declare them
TABLE1 = {"r0": 0.34, "ng": 6.92, "eta": 0.98}


def burckhardt_mu(lam: np.ndarray, a1: float, a2: float, a3: float) -> np.ndarray:
    """Eq 12, odd in lambda, clamped at 0 beyond the zero crossing (docs/design.md, decision 4)."""
    lam = np.asarray(lam, dtype=float)
    mag = a1 * (1.0 - np.exp(-a2 * np.abs(lam))) - a3 * np.abs(lam)
    return np.sign(lam) * np.maximum(mag, 0.0)


def optimal_slip(a1: float, a2: float, a3: float) -> float:
    """Eq 20: lambda* = (ln(a1*a2) - ln(a3)) / a2."""
    return (math.log(a1 * a2) - math.log(a3)) / a2


class _Figures:
    def __init__(self, df: pd.DataFrame, params: dict[str, float], scenario_name: str):
        self.df = df
        self.t = df.index.to_numpy()
        self.params = params
        self.name = scenario_name
        r = roles(df.columns)
        self.veh = r["vehicle"][0] if r["vehicle"] else "vehicle"
        self.sup = r["supply"][0] if r["supply"] else "supply"
        self.ctl = r["controller"][0] if r["controller"] else "controller"
        self.motors = r["motor"]

    def has(self, *cols: str) -> bool:
        return all(c in self.df.columns for c in cols)

    def col(self, c: str) -> np.ndarray:
        return self.df[c].to_numpy(dtype=float)

    def param(self, inst: str, name: str, default: float) -> float:
        return float(self.params.get(f"{inst}.{name}", default))

    def adhesion_params(self) -> dict[str, tuple[float, float, float]]:
        """Burckhardt parameters as the vehicle FMU has them (Table 1 otherwise)."""
        out = {}
        for cond, (a1, a2, a3) in BURCKHARDT_TABLE1.items():
            vals = []
            for i, default in ((1, a1), (2, a2), (3, a3)):
                v = None
                for key in (f"alpha{i}_{cond}", f"a{i}_{cond}", f"{cond}_alpha{i}", f"{cond}_a{i}"):
                    if f"{self.veh}.{key}" in self.params:
                        v = self.params[f"{self.veh}.{key}"]
                        break
                vals.append(default if v is None else v)
            out[cond] = tuple(vals)
        # per-unit adhesion variant (docs/design.md, decision 4): a2 and a3 times 100
        for key in ("adhesion_per_unit", "adhesion_variant", "per_unit_adhesion"):
            if self.params.get(f"{self.veh}.{key}"):
                out = {c: (a1, a2 * 100, a3 * 100) for c, (a1, a2, a3) in out.items()}
                break
        return out

    # -- figure helpers ---------------------------------------------------------
    def time_plot(self, ax, cols_labels, ylabel: str, scale: float = 1.0):
        for c, label in cols_labels:
            if c in self.df.columns:
                ax.plot(self.t, self.col(c) * scale, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")

    def mark_rail_conditions(self, ax):
        c = f"{self.veh}.rail_condition"
        if c not in self.df.columns:
            return
        cond = self.col(c)
        changes = np.flatnonzero(np.diff(cond) != 0) + 1
        for i in changes:
            ax.axvline(self.t[i], color="grey", ls=":", lw=1)
        starts = np.concatenate([[0], changes])
        for i in starts:
            ax.annotate(RAIL_CONDITIONS.get(int(cond[i]), str(cond[i])), (self.t[i], 1.0),
                        xycoords=("data", "axes fraction"), xytext=(3, -12), textcoords="offset points", fontsize=8)

    # -- the figures ----------------------------------------------------------------
    def fig4(self, ax):
        ax.set_title("Fig 4: reference and actual vehicle speed")
        self.time_plot(ax, [(f"{self.ctl}.v_ref", "reference v_ref"), (f"{self.veh}.v", "vehicle v")], "speed [m/s]")
    fig4.needs = ("{veh}.v",)

    def fig5(self, ax):
        ax.set_title("Fig 5: reference and actual acceleration")
        self.time_plot(ax, [(f"{self.ctl}.a_ref", "reference a_ref"), (f"{self.ctl}.a_meas", "measured (filtered) a_meas"),
                            (f"{self.veh}.a", "vehicle a")], "acceleration [m/s²]")
    fig5.needs = ("{veh}.a",)

    def fig6(self, ax):
        ax.set_title("Fig 6: normalised slip ratio (Eq 22)")
        self.time_plot(ax, [(f"{self.veh}.slip_norm", "slip_norm (Eq 22)")], "slip [1]")
    fig6.needs = ("{veh}.slip_norm",)

    def fig7(self, ax):
        ax.set_title("Fig 7: total traction force at the wheels")
        self.time_plot(ax, [(f"{self.veh}.f_traction", "traction force F_τ")], "force [kN]", 1e-3)
    fig7.needs = ("{veh}.f_traction",)

    def fig8(self, ax):
        ax.set_title("Fig 8: adhesion force and total resistance force")
        self.time_plot(ax, [(f"{self.veh}.f_adhesion", "adhesion force F_a"), (f"{self.veh}.f_resistance", "resistance F_R")],
                       "force [kN]", 1e-3)
    fig8.needs = ("{veh}.f_adhesion", "{veh}.f_resistance")

    def fig9(self, ax):
        ax.set_title("Fig 9: armature currents of the motor groups")
        self.time_plot(ax, [(f"{m}.i_a", f"{m} i_a") for m in self.motors], "current [A]")
    fig9.needs = ("{motor}.i_a",)

    def fig10(self, ax):
        ax.set_title("Fig 10: excitation currents of the motor groups")
        self.time_plot(ax, [(f"{m}.i_f", f"{m} i_f") for m in self.motors], "current [A]")
    fig10.needs = ("{motor}.i_f",)

    def fig11(self, ax):
        ax.set_title("Fig 11: excitation fluxes of the motor groups")
        self.time_plot(ax, [(f"{m}.phi", f"{m} φ") for m in self.motors], "flux [Wb]")
    fig11.needs = ("{motor}.phi",)

    def _static_limit(self):
        """(vehicle speeds, total motoring torque limit of the groups, zones, v_dc) from
        the MotorGroups' static limit (:mod:`.drive_limits`, the FMU's equations) at the
        run's median DC-link voltage, over the speeds of the run."""
        ng, r0 = (self.param(self.veh, k, TABLE1[k]) for k in ("ng", "r0"))
        v = self.col(f"{self.veh}.v")
        v_dc = float(np.median(self.col(f"{self.sup}.v_dc"))) if self.has(f"{self.sup}.v_dc") else 750.0
        top = max(float(np.max(v)) * 1.05 if len(v) else 0.0, 1.0)
        speeds = np.linspace(top / 400, top, 400)
        groups = [DriveParameters.of(self.params, m) for m in self.motors]
        per_group = [[motoring_limit(p, s * ng / r0, v_dc) for s in speeds] for p in groups]
        total = np.sum([[lim.torque for lim in limits] for limits in per_group], axis=0)
        return speeds, total, zone_boundaries(speeds, per_group[0]), v_dc

    def _shade_zones(self, ax, zones):
        colours = dict(zip(ZONES, ("tab:green", "tab:blue", "tab:olive", "tab:orange", "tab:red")))
        for zone, v_from, v_to in zones:
            ax.axvspan(v_from, v_to, color=colours[zone], alpha=0.08, label=f"{zone} ({v_from:.1f}-{v_to:.1f} m/s)")

    def _gear_efficiency(self) -> float:
        """eta where the vehicle model uses it (rigid option only, docs/design.md,
        decision 24), else 1."""
        rigid = self.params.get(f"{self.veh}.dynamics_option", 0.0) == 1
        return self.param(self.veh, "eta", TABLE1["eta"]) if rigid else 1.0

    def fig12(self, ax):
        ax.set_title("Fig 12: traction force curve")
        r0, ng = (self.param(self.veh, k, TABLE1[k]) for k in ("r0", "ng"))
        speeds, tmax, zones, v_dc = self._static_limit()
        f_max = tmax * ng * self._gear_efficiency() / r0  # Eq 14 with the total group torque
        self._shade_zones(ax, zones)
        ax.plot(speeds, f_max * 1e-3, color="k",
                label=f"available traction force (static motoring limit at v_dc = {v_dc:.0f} V)")
        ax.plot(self.col(f"{self.veh}.v"), self.col(f"{self.veh}.f_traction") * 1e-3, ".", ms=1.5,
                label="operating points F_τ")
        ax.set_xlabel("vehicle speed [m/s]")
        ax.set_ylabel("traction force [kN]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig12.needs = ("{veh}.v", "{veh}.f_traction", "{motor}.i_a")

    def fig13(self, ax):
        ax.set_title("Fig 13: total maximum traction torque vs vehicle speed")
        speeds, tmax, zones, v_dc = self._static_limit()
        self._shade_zones(ax, zones)
        ax.plot(speeds, tmax, color="k", label=f"static motoring torque limit of the motor groups (v_dc = {v_dc:.0f} V)")
        ax.set_xlabel("vehicle speed [m/s]")
        ax.set_ylabel("torque [N·m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig13.needs = ("{veh}.v", "{motor}.i_a")

    def fig14(self, ax):
        ax.set_title("Fig 14: wheel speed and vehicle speed")
        r0 = self.param(self.veh, "r0", TABLE1["r0"])
        ax.plot(self.t, self.col(f"{self.veh}.omega_w") * r0, label="wheel speed r0·ω_w")
        ax.plot(self.t, self.col(f"{self.veh}.v"), label="vehicle speed V")
        self.mark_rail_conditions(ax)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("speed [m/s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    fig14.needs = ("{veh}.omega_w", "{veh}.v")

    def fig15(self, ax):
        ax.set_title("Fig 15: adhesion coefficient")
        self.time_plot(ax, [(f"{self.veh}.mu", "μ")], "adhesion coefficient [1]")
        self.mark_rail_conditions(ax)
    fig15.needs = ("{veh}.mu",)

    def fig16(self, ax):
        ax.set_title("Fig 16: control torque per motor group (half of Eq 19's total Te)")
        self.time_plot(ax, [(f"{self.ctl}.torque_ref", "torque_ref of each of the two groups")], "torque [N·m]")
        self.mark_rail_conditions(ax)
    fig16.needs = ("{ctl}.torque_ref",)

    def fig17(self, ax):
        ax.set_title("Fig 17: actual (Eq 5) and optimal (Eq 20) slip ratio")
        self.time_plot(ax, [(f"{self.veh}.slip", "actual λ"), (f"{self.ctl}.lambda_opt", "optimal λ*")], "slip ratio [1]")
        self.mark_rail_conditions(ax)
    fig17.needs = ("{veh}.slip",)

    def fig18(self, ax):
        ax.set_title("Fig 18: μ-λ trajectory over the adhesion curves (dry, wet, low)")
        slip, mu = self.col(f"{self.veh}.slip"), self.col(f"{self.veh}.mu")
        params = self.adhesion_params()
        top = max(np.max(np.abs(slip)) * 1.3, max(optimal_slip(*p) for p in params.values()) * 2.0)
        lam = np.linspace(0.0, top, 400)
        for cond, p in params.items():
            ax.plot(lam, burckhardt_mu(lam, *p), lw=1, label=f"{cond} (Eq 12)")
            ls = optimal_slip(*p)
            ax.plot([ls], burckhardt_mu(np.array([ls]), *p), "k+", ms=8)
        ax.plot(slip, mu, color="tab:red", lw=1.2, label="trajectory")
        ax.plot(slip[:1], mu[:1], "o", color="tab:red", ms=4)
        ax.set_xlabel("slip ratio λ [1]")
        ax.set_ylabel("adhesion coefficient μ [1]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    fig18.needs = ("{veh}.slip", "{veh}.mu")

    def needs_met(self, fn: Callable) -> bool:
        if not self.motors and any("{motor}" in n for n in fn.needs):
            return False
        for n in fn.needs:
            if "{motor}" in n:
                if not all(n.format(motor=m, veh=self.veh, ctl=self.ctl) in self.df.columns for m in self.motors):
                    return False
            elif n.format(veh=self.veh, ctl=self.ctl) not in self.df.columns:
                return False
        return True


FIGURE_FILES = {
    4: "fig04_speed.png", 5: "fig05_acceleration.png", 6: "fig06_slip_normalised.png",
    7: "fig07_traction_force.png", 8: "fig08_adhesion_resistance.png", 9: "fig09_armature_current.png",
    10: "fig10_excitation_current.png", 11: "fig11_flux.png", 12: "fig12_traction_curve.png",
    13: "fig13_max_torque.png", 14: "fig14_wheel_vehicle_speed.png", 15: "fig15_adhesion_coefficient.png",
    16: "fig16_control_torque.png", 17: "fig17_slip_vs_optimal.png", 18: "fig18_mu_lambda.png",
}


def plot_figures(df: pd.DataFrame, out_dir: Path, figures: list[int] | None = None,
                 params: dict[str, float] | None = None, scenario_name: str = "",
                 incomplete: bool = False) -> list[Path]:
    """Draw the paper figures whose columns are recorded; returns the PNG paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = _Figures(df, params or {}, scenario_name)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for number in (sorted(FIGURE_FILES) if figures is None else figures):  # [] means no figures
        fn = getattr(figs, f"fig{number}")
        if not figs.needs_met(fn):
            log.info("figure %d skipped: its variables are not recorded", number)
            continue
        fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
        fn(ax)
        if scenario_name or incomplete:
            fig.suptitle(f"{scenario_name}" + ("  (INCOMPLETE RUN)" if incomplete else ""), fontsize=9, x=0.99, ha="right")
        path = out_dir / (FIGURE_FILES[number].replace(".png", ".INCOMPLETE.png") if incomplete else FIGURE_FILES[number])
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def plot_all(df: pd.DataFrame, out_dir: Path, scenario, summary: dict, params: dict[str, float] | None = None) -> list[Path]:
    """The scenario's figures (its ``plots`` list, or all that can be drawn)."""
    return plot_figures(df, out_dir, scenario.plots, params, scenario.name, incomplete=not summary.get("complete", True))
