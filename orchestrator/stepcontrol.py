"""Communication step control: the master chooses each communication step, repeating
a step from saved FMU states when it was too large (``"step_control"`` in the
scenario's algorithm).

Two measures decide whether a step of size H from t is accepted:

* ``"error"``, step doubling: the step is taken once over H and again as two steps
  over H/2 from the same saved states; the largest difference of an output (a step-controlled
  run reads every output after each step, not only those the coupling needs)
  between the two, scaled by max(1, |value|), is the error estimate of the one-step
  coupling (its hold error is of order H^2 per step, so the difference is about
  3/4 of the error of the big step). The two half steps are kept.
* ``"energy"`` (ECCO, after libcosim): the scenario names power bonds, pairs of an
  effort and a flow output exchanged in opposite directions (``supply.v_dc`` with
  ``motor_1.i_dc``; ``motor_1.torque`` with ``vehicle.omega_m``). Over a step each
  side of a bond sees the other's output held at its value at t, so the energy the
  effort side counts, f(t) (e(t) + e(t+H)) H/2, and the energy the flow side counts,
  e(t) (f(t) + f(t+H)) H/2, differ by the residual |f(t) e(t+H) - e(t) f(t+H)| H/2.
  A step is accepted when every bond's residual is at most the tolerance [J].

A rejected step is repeated from the saved states with a smaller H; after an
accepted one H grows. With the measure m (error / tolerance or residual /
tolerance, both of order H^2): H_next = H * clamp(0.9 / sqrt(m), 0.2, 2), within
[min_step_s, max_step_s]; a step at min_step_s is accepted whatever its measure.

Recording stays on the scenario's fixed grid (step_s * decimation): a row falling
inside an accepted step is interpolated linearly between the step's two ends (Integer
and Boolean values keep the step's start value until its end). The step that
produced each row is recorded as the column ``master.step_s``. All components step
together at every communication step (no step multiples), by the plain pass
(:func:`orchestrator.stepping.advance`); an accepted step is finished as a plain one
(:func:`orchestrator.stepping.step_finisher`: signals, recorded extras, NaN check),
its rows stored by the interpolation above.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ScenarioError
from .exchange import ExchangeLayout, build_layout
from .signals import write_signals
from .stepping import Stepping, advance, step_finisher
from .system import System

log = logging.getLogger(__name__)

#: step growth and shrink limits per step, and the safety factor
GROWTH_LIMIT, SHRINK_LIMIT, SAFETY = 2.0, 0.2, 0.9
#: name of the recorded step-size column
STEP_COLUMN = "master.step_s"


@dataclass
class StepControlStats:
    """What the step control did (reported in the run summary)."""

    method: str
    tolerance: float
    accepted: int = 0
    rejected: int = 0
    fmu_steps: int = 0                 # doStep calls per component, all attempts
    smallest_step_s: float = math.inf
    largest_step_s: float = 0.0
    largest_measure: float = 0.0       # of an accepted step that met the tolerance, relative to it
    forced: int = 0                    # steps accepted at min_step_s above the tolerance (a discontinuity)
    energy_residual_J: dict[str, float] = field(default_factory=dict)  # per bond, summed over accepted steps

    def as_summary(self) -> dict:
        return {"method": self.method, "tolerance": self.tolerance, "steps_taken": self.accepted,
                "steps_rejected": self.rejected, "fmu_steps_per_component": self.fmu_steps,
                "smallest_step_s": self.smallest_step_s, "largest_step_s": self.largest_step_s,
                "largest_accepted_measure": self.largest_measure, "steps_forced_at_min_step": self.forced,
                "energy_residual_J": dict(self.energy_residual_J)}


class StepControl:
    """Runs a prepared Stepping from its start to its stop with controlled steps."""

    def __init__(self, method: str, tolerance: float, min_step_s: float, max_step_s: float,
                 bonds: list[tuple[str, int, int]]):
        self.method = method
        self.tolerance = tolerance
        self.min_step_s = min_step_s
        self.max_step_s = max_step_s
        self.bonds = bonds                 # (label, effort slot, flow slot)
        self.stats = StepControlStats(method, tolerance)
        self.last_residuals: list[float] = []
        self.step_rows: np.ndarray | None = None   # the step that produced each recorded row

    # -- one attempt ------------------------------------------------------------------
    def advance(self, run: Stepping, t: float, h: float) -> None:
        """All components from t over h (one step of h for each: k = 0 of a run of one
        step, step control has no step multiples), then the signals at t + h."""
        advance(run.due[0], 0, 1, t, t + h, h, run.gauss_seidel)
        write_signals(run.signals, run.buffers["real"], t + h)
        self.stats.fmu_steps += 1

    def restore(self, run, t: float, saved: dict[str, np.ndarray]) -> None:
        for entry in run.plan:
            entry.restore_state(t)
        for kind, buffer in run.buffers.items():
            buffer[:] = saved[kind]

    def bond_residuals(self, before: np.ndarray, after: np.ndarray, h: float) -> list[float]:
        """|f(t) e(t+h) - e(t) f(t+h)| h / 2 of each bond [J]."""
        return [abs(before[f] * after[e] - before[e] * after[f]) * h / 2 for _, e, f in self.bonds]

    def attempt(self, run, t: float, h: float, saved: dict[str, np.ndarray], outputs: np.ndarray) -> float:
        """Take the step from t over h; returns its measure relative to the tolerance."""
        real = run.buffers["real"]
        if self.method == "energy":
            self.advance(run, t, h)
            residuals = self.bond_residuals(saved["real"], real, h)
            self.last_residuals = residuals
            return max(residuals) / self.tolerance if residuals else 0.0
        self.advance(run, t, h)
        big = real[outputs].copy()
        self.restore(run, t, saved)
        self.advance(run, t, h / 2)
        self.advance(run, t + h / 2, h / 2)
        small = real[outputs]
        self.last_residuals = self.bond_residuals(saved["real"], real, h)
        if not small.size:
            return 0.0
        return float(np.max(np.abs(small - big) / np.maximum(1.0, np.abs(small)))) / self.tolerance

    # -- the run ----------------------------------------------------------------------
    def run(self, run: Stepping) -> None:
        """Step a prepared Stepping (row 0 recorded) from run.start_s to the stop;
        record the grid rows, and the step used at each in ``self.step_rows``."""
        outputs = exchanged_output_slots(run.layout)
        step_rows = self.step_rows = np.zeros(len(run.times))
        t0, n, h_grid = run.start_s, run.n_steps, run.step_s
        t_stop = t0 + n * h_grid
        t, h = t0, min(max(h_grid, self.min_step_s), self.max_step_s)
        run.read_extras(t)
        recorder = GridRecorder(run, step_rows)
        finish = step_finisher(run, store=recorder.store)
        step_rows[0] = h
        stats = self.stats
        while t < t_stop - 1e-12 * max(1.0, abs(t_stop)):
            h = min(h, t_stop - t)
            for entry in run.plan:
                entry.save_state(t)
            while True:
                measure = self.attempt(run, t, h, recorder.before, outputs)
                if measure <= 1.0 or h <= self.min_step_s * (1 + 1e-12):
                    break
                stats.rejected += 1
                self.restore(run, t, recorder.before)
                h = max(self.min_step_s, h * max(SHRINK_LIMIT, SAFETY / math.sqrt(measure)))
            t_next = t + h if t + h < t_stop else t_stop
            recorder.h = h
            # the grid steps passed (all of them at the stop), for a run stopped on the way
            finish(n if t_next >= t_stop else min(n - 1, int((t_next - t0) / h_grid)), t_next)
            stats.accepted += 1
            stats.smallest_step_s = min(stats.smallest_step_s, h)
            stats.largest_step_s = max(stats.largest_step_s, h)
            if measure > 1.0:
                stats.forced += 1
            else:
                stats.largest_measure = max(stats.largest_measure, measure)
            for (label, _, _), residual in zip(self.bonds, self.last_residuals):
                stats.energy_residual_J[label] = stats.energy_residual_J.get(label, 0.0) + residual
            t = t_next
            grow = GROWTH_LIMIT if measure <= 0 else min(GROWTH_LIMIT, max(SHRINK_LIMIT, SAFETY / math.sqrt(measure)))
            h = min(self.max_step_s, max(self.min_step_s, h * grow))
        run.k_done = n

    def add_step_column(self, data) -> None:
        """The column of the step that produced each row, into a run's RunData."""
        if self.step_rows is None:
            return
        data.columns[STEP_COLUMN] = self.step_rows[: len(data.time_s)]
        data.units[STEP_COLUMN] = "s"
        data.descriptions[STEP_COLUMN] = "communication step that produced this row (step control)"

    def log_outcome(self) -> None:
        s = self.stats
        log.info("step control (%s): %d steps taken, %d rejected, step %.3g to %.3g s", s.method, s.accepted,
                 s.rejected, s.smallest_step_s, s.largest_step_s)
        if s.forced:
            log.warning("step control (%s): %d steps above the tolerance %.3g accepted at the smallest step "
                        "(a discontinuity the step cannot resolve)", s.method, s.forced, s.tolerance)


class GridRecorder:
    """Step control's recording: the rows of the scenario's fixed grid (step_s *
    decimation) that fall inside each accepted step, from the values at the step's two
    ends; ``store`` is the finisher's store of an accepted step."""

    def __init__(self, run: Stepping, step_rows: np.ndarray):
        self.run = run
        self.step_rows = step_rows          # the step that produced each row
        t0, n, h_grid = run.start_s, run.n_steps, run.step_s
        self.grid = [t0 + min(r * run.decimation, n) * h_grid for r in range(1, len(run.times))]
        self.next_row = 0
        self.t = t0                         # the start of the step being taken
        self.h = h_grid                     # its size
        self.before = self.values()         # the values at its start

    def values(self) -> dict[str, np.ndarray]:
        return {kind: buffer.copy() for kind, buffer in self.run.buffers.items()}

    def store(self, t_next: float) -> None:
        """The grid rows in (t, t_next] of the step just accepted; t_next starts the next."""
        run, grid, after = self.run, self.grid, self.values()
        while self.next_row < len(grid) and grid[self.next_row] <= t_next + 1e-12 * max(1.0, abs(t_next)):
            self.record_interpolated(grid[self.next_row], t_next, after)
            self.step_rows[run.row - 1] = self.h
            self.next_row += 1
        self.before, self.t = after, t_next

    def record_interpolated(self, t_row: float, t_next: float, after: dict) -> None:
        """One grid row at t_row in [t, t_next]: Real values on the line between the
        step's ends, Integer and Boolean values of the start until the end is reached."""
        run, t, before = self.run, self.t, self.before
        w = (t_row - t) / (t_next - t) if t_next > t else 1.0
        at_end = t_row >= t_next - 1e-12 * max(1.0, abs(t_next))
        run.times[run.row] = t_row
        for kind, _, slots, rows in run.recorded:
            if kind == "real":
                a, b = before["real"][slots], after["real"][slots]
                rows[run.row] = b if at_end else a + (b - a) * w
            else:
                rows[run.row] = (after if at_end else before)[kind][slots]
        run.row += 1


def exchanged_output_slots(layout: ExchangeLayout) -> np.ndarray:
    """The real-buffer slots of the components' output blocks (no signals, no recorded
    extras): in a step-controlled run every Real output, since its layout is built with
    ``every_output``: the error measure needs more than what the coupling reads (over
    the coupled outputs alone, the error control of paper scenario 1 does not see the
    first field reversal at 123.4 s and keeps its largest step there)."""
    slots = [kl.output_start + j for c in layout.components.values()
             for kind, kl in c.kinds.items() if kind == "real" for j in range(len(kl.output_vrs))]
    return np.array(slots, dtype=np.intp)


def step_control_for(system: System) -> StepControl:
    """The step control the scenario asks for; ScenarioError for what it cannot run
    with (an iterative method, extrapolation, step multiples, a bond that is not an
    exchanged Real output)."""
    sc, control = system.scenario, system.scenario.step_control
    where = "$.algorithm.step_control"
    if sc.method not in ("jacobi", "gauss-seidel") or sc.extrapolation != "none":
        raise ScenarioError(sc.path, where, "step control runs plain \"jacobi\" or \"gauss-seidel\" steps "
                                            "without extrapolation")
    multi_rate = [n for n, c in system.components.items() if c.spec.step_multiple != 1]
    if multi_rate:
        raise ScenarioError(sc.path, where, f"step control steps all components together; "
                                            f"{', '.join(multi_rate)} have a step_multiple")
    if control["method"] == "energy" and not control.get("bonds"):
        raise ScenarioError(sc.path, f"{where}.bonds", "the energy method needs the power bonds it controls")
    layout = build_layout(system, every_output=True)  # the master's layout of a step-controlled run
    names = layout.slot_names["real"]
    outputs = {names[slot]: slot for slot in exchanged_output_slots(layout)}
    bonds = []
    for i, pair in enumerate(control.get("bonds", [])):
        for ref in pair:
            if ref not in outputs:
                raise ScenarioError(sc.path, f"{where}.bonds[{i}]",
                                    f"{ref} is not a Real output of a component of this system")
        bonds.append((f"{pair[0]} x {pair[1]}", outputs[pair[0]], outputs[pair[1]]))
    minimum, maximum = control.get("min_step_s", 1e-5), control.get("max_step_s", 0.05)
    if minimum > maximum:
        raise ScenarioError(sc.path, where, f"min_step_s {minimum:g} s is larger than max_step_s {maximum:g} s")
    return StepControl(control["method"], float(control["tolerance"]), minimum, maximum, bonds)
