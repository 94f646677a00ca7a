"""Iterative coupling with rollback: Jacobi or Gauss-Seidel repeated within each
communication step until the coupling values settle (MasterSim's fixed-point
iteration).

Plain Jacobi and Gauss-Seidel hold every input at its value from the start of the
step, so a loop through direct feedthrough (an output that depends on an input at the
same instant) lags by one step. Here every component due at base step k first saves
its FMU state; the step is taken once as usual (inputs from t_k), then repeated from
the saved states with the inputs set to the outputs the previous pass produced at
t_k+1 (and the signals at t_k+1), until no exchanged Real value changes by more than

    |y_new - y_previous| <= tolerance * max(1, |y_new|)

or ``max_iterations`` passes were taken (the last pass is kept, the step counted as
not converged). The converged step is the implicit one: every input is held at the
coupled solution at the end of the step, which for an algebraic loop is the
simultaneous (monolithic) solution at each communication point.

The engine is a callable ``engine(stepping, k_begin, k_end)`` over a
:class:`~orchestrator.stepping.Stepping`, whose plan entries carry ``save_state`` and
``restore_state`` (made by the adapters, :mod:`orchestrator.adapters.state`). Each pass
is the plain one (:func:`orchestrator.stepping.advance`, step multiples included), and
each step is finished as a plain one (``stepping.finish_step``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from .signals import write_signals
from .stepping import Stepping, advance

log = logging.getLogger(__name__)

#: the iterative methods and the plain method each repeats
ITERATIVE_METHODS = {"jacobi-iterative": "jacobi", "gauss-seidel-iterative": "gauss-seidel"}


@dataclass
class IterationStats:
    """What the iteration did over a run (reported in the run summary)."""

    steps: int = 0
    passes: int = 0
    not_converged: int = 0
    largest_last_change: float = 0.0   # largest scaled change of the last pass of a non-converged step

    def as_summary(self) -> dict:
        return {"steps": self.steps, "passes": self.passes, "passes_per_step": self.passes / max(1, self.steps),
                "steps_not_converged": self.not_converged,
                "largest_change_not_converged": self.largest_last_change}


class IterativeCoupling:
    """The stepping engine of ``jacobi-iterative`` and ``gauss-seidel-iterative``."""

    def __init__(self, tolerance: float, max_iterations: int):
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.stats = IterationStats()

    def scaled_change(self, current: np.ndarray, previous: np.ndarray) -> float:
        """Largest |change| / max(1, |value|) over the exchanged Real values."""
        if not current.size:
            return 0.0
        return float(np.max(np.abs(current - previous) / np.maximum(1.0, np.abs(current))))

    def __call__(self, run: Stepping, k_begin: int, k_end: int) -> None:
        t0, h, n, finish, gauss_seidel = run.start_s, run.step_s, run.n_steps, run.finish_step, run.gauss_seidel
        real = run.buffers["real"]
        exchanged = real[: len(run.layout.slot_names["real"])]
        period, stats = len(run.schedule), self.stats
        for k in range(k_begin, k_end):
            t, t_next = t0 + k * h, t0 + (k + 1) * h
            entries, due = run.schedule[k % period], run.due[k % period]
            for entry in entries:
                entry.save_state(t)
            previous = None
            change = np.inf
            for iteration in range(self.max_iterations):
                if iteration:
                    for entry in entries:
                        entry.restore_state(t)
                advance(due, k, n, t, t_next, h, gauss_seidel)
                # the next pass sees the signals at the end of the step, as the outputs
                write_signals(run.signals, real, t_next)
                stats.passes += 1
                if previous is not None:
                    change = self.scaled_change(exchanged, previous)
                    if change <= self.tolerance:
                        break
                previous = exchanged.copy()
            else:
                if self.max_iterations > 1:
                    stats.not_converged += 1
                    stats.largest_last_change = max(stats.largest_last_change, change)
            stats.steps += 1
            finish(k + 1, t_next)

    def log_outcome(self) -> None:
        """One warning line when some steps did not converge."""
        if self.stats.not_converged:
            log.warning("iterative coupling: %d of %d steps not converged within %d iterations "
                        "(largest scaled change of a last pass %.3g, tolerance %.3g)", self.stats.not_converged,
                        self.stats.steps, self.max_iterations, self.stats.largest_last_change, self.tolerance)
