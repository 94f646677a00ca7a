"""Signal sources the master feeds: constants, and tables over time or over a
position output (track tables), linear or step (zero-order hold), held constant
outside their breakpoints."""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .exchange import ExchangeLayout
from .system import SignalFeed


def table_function(xs: list[float], vs: list[float], interpolation: str) -> Callable[[float], float]:
    """Piecewise-linear or step table of vs over breakpoints xs, held outside."""
    xs = list(xs)
    vs = [float(v) for v in vs]
    n = len(xs)
    if interpolation == "step":
        def step(x: float) -> float:
            i = bisect_right(xs, x) - 1
            return vs[0] if i < 0 else vs[i]
        return step

    def linear(x: float) -> float:
        i = bisect_right(xs, x)
        if i <= 0:
            return vs[0]
        if i >= n:
            return vs[-1]
        x0, x1 = xs[i - 1], xs[i]
        if x1 == x0:
            return vs[i]
        return vs[i - 1] + (vs[i] - vs[i - 1]) * (x - x0) / (x1 - x0)
    return linear


@dataclass
class SignalTable:
    """One signal source as data (what a compiled engine evaluates itself, as
    :func:`signal_function` does): ``interpolation`` "constant" (``value``), or
    "linear" or "step" over ``breakpoints`` (times or positions) and ``values``."""

    interpolation: str
    breakpoints: list[float]
    values: list[float]
    value: float = 0.0


def signal_table(feed: SignalFeed) -> SignalTable:
    spec = feed.spec
    if spec.kind == "constant":
        return SignalTable("constant", [], [], float(spec.value))
    return SignalTable(spec.interpolation, [float(x) for x in spec.breakpoints], [float(v) for v in spec.values])


def signal_function(feed: SignalFeed) -> Callable[[float], float]:
    """f(t), or f(x) of a track table, of one signal source."""
    table = signal_table(feed)
    if table.interpolation == "constant":
        value = table.value
        return lambda _x: value
    return table_function(table.breakpoints, table.values, table.interpolation)


#: (function, slot, buffer, real slot of the position or None) of one signal
SignalWriter = tuple[Callable[[float], float], int, np.ndarray, "int | None"]


def signal_writers(feeds: list[SignalFeed], layout: ExchangeLayout,
                   buffers: dict[str, np.ndarray]) -> list[SignalWriter]:
    """What writing the signals into the buffers takes, one tuple per signal:
    ``buffer[slot] = function(t if position_slot is None else real[position_slot])``."""
    return [(signal_function(feed), sig.slot, buffers[sig.kind], sig.position_slot)
            for feed, sig in zip(feeds, layout.signals)]


def write_signals(writers: list[SignalWriter], real: np.ndarray, t: float) -> None:
    """Write every signal's value at time t (or at its position) into its slot."""
    for function, slot, buffer, position_slot in writers:
        buffer[slot] = function(t if position_slot is None else real[position_slot])
