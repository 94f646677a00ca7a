"""KPIs of one run: summary.json keys and statistics of recorded variables."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from .spec import Kpi


class KpiError(ValueError):
    """A KPI the run cannot give (a summary key it has not, a variable not recorded)."""


def _time_average(t: np.ndarray, y: np.ndarray) -> float:
    """Trapezoidal time average, so rows added at events do not weigh more."""
    if len(t) < 2 or t[-1] == t[0]:
        return float(y[-1])
    return float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2.0 / (t[-1] - t[0]))


def statistic(name: str, t: np.ndarray, y: np.ndarray) -> float:
    if name == "final":
        return float(y[-1])
    if name == "min":
        return float(np.min(y))
    if name == "max":
        return float(np.max(y))
    if name == "max_abs":
        return float(np.max(np.abs(y)))
    if name == "mean":
        return _time_average(t, y)
    if name == "rms":
        return math.sqrt(_time_average(t, y * y))
    raise KpiError(f"unknown statistic {name!r}")


def summary_value(kpi: Kpi, summary: dict) -> float:
    node: Any = summary
    for depth, key in enumerate(kpi.summary_path):
        if not isinstance(node, dict) or key not in node:
            where = ".".join(kpi.summary_path[:depth]) or "summary.json"
            keys = ", ".join(node) if isinstance(node, dict) else "none"
            raise KpiError(f"KPI {kpi.name}: {where} has no key {key!r} (keys: {keys})")
        node = node[key]
    if isinstance(node, dict):
        raise KpiError(f"KPI {kpi.name} is a group of keys, not a number: add one of " + ", ".join(node))
    if node is None:  # e.g. time_to_standstill_s of a run that never stops
        return math.nan
    if not isinstance(node, (int, float)):
        raise KpiError(f"KPI {kpi.name} is {node!r}, not a number")
    return float(node)


def kpi_values(kpis: list[Kpi], summary: dict, data: pd.DataFrame) -> dict[str, float]:
    """One value per KPI; raises KpiError for one the run cannot give."""
    values: dict[str, float] = {}
    t = data.index.to_numpy(dtype=float)
    for kpi in kpis:
        if kpi.statistic is None:
            values[kpi.name] = summary_value(kpi, summary)
            continue
        if kpi.variable not in data.columns:
            raise KpiError(f"KPI {kpi.name}: {kpi.variable} is not recorded; add it to the scenario's "
                           "recording.variables")
        if len(data) == 0:
            raise KpiError(f"KPI {kpi.name}: nothing was recorded")
        values[kpi.name] = statistic(kpi.statistic, t, data[kpi.variable].to_numpy(dtype=float))
    return values
