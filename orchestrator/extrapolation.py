"""Input extrapolation (``"extrapolation": "linear"``): a target that can interpolate
its inputs (FMI 2.0 Co-Simulation, ``canInterpolateInputs="true"``) gets, with every
input value, its slope over the coming step (``fmi2SetRealInputDerivatives``, first
order), so inside the step the input follows a line instead of holding its value.

The slope of each exchanged Real value comes from its source:

* an output the source FMU differentiates itself (``maxOutputDerivativeOrder`` >= 1
  and the output is a continuous state, whose derivative the model computes):
  ``fmi2GetRealOutputDerivatives`` at the communication point;
* a signal over time (known ahead): its slope over the coming step,
  (f(t_k + h) - f(t_k)) / h, exact for a ramp;
* anything else (an algebraic output, a track table over a position, an FMU that
  offers no derivatives): the finite difference of its last two communicated values,
  (y(t_k) - y(t_k-1)) / h.

:class:`SlopeTracker` holds the slopes of all Real slots in one array the adapters'
input-derivative calls gather from, and updates it after every base step.
"""
from __future__ import annotations

from typing import Callable

import numpy as np


class SlopeTracker:
    """Slopes of the exchanged Real values, per slot of the ``real`` buffer."""

    def __init__(self, real: np.ndarray, n_exchanged: int, step_s: float,
                 time_signals: list[tuple[int, Callable[[float], float]]]):
        self.real = real
        self.n = n_exchanged
        self.step_s = step_s
        self.time_signals = time_signals       # (real slot, f(t)) of the signals over time
        self.slopes = np.zeros_like(real)
        self.previous = real[:n_exchanged].copy()
        self.output_derivative_getters: list[Callable[[float], None]] = []

    def start(self, t0: float) -> None:
        """From the values after initialization: the signals' slopes ahead, the FMUs'
        derivatives, no finite difference yet."""
        self.previous[:] = self.real[: self.n]
        self.slopes[:] = 0.0
        self.known_slopes(t0)

    def known_slopes(self, t: float) -> None:
        """The slopes that need no history: signals ahead, FMU output derivatives."""
        h = self.step_s
        for slot, function in self.time_signals:
            self.slopes[slot] = (function(t + h) - function(t)) / h
        for get_derivatives in self.output_derivative_getters:
            get_derivatives(t)

    def after_step(self, t_next: float) -> None:
        """Finite differences over the step just taken, then the known slopes over them."""
        now = self.real[: self.n]
        np.subtract(now, self.previous, out=self.slopes[: self.n])
        self.slopes[: self.n] /= self.step_s
        self.previous[:] = now
        self.known_slopes(t_next)
