"""Finding the traction system's components in the recorded columns, and reading them.

The columns are a mapping of ``component.variable`` to a numpy array (what the
master records; a DataFrame's columns read the same way). Components are recognised
by the variables they record (the interface contract, docs/design.md#interface-contract),
not by their instance names."""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

#: variable names that identify a component's role
ROLE_SIGNATURES = {
    "vehicle": {"v", "x", "omega_w", "slip", "mu"},
    "supply": {"v_dc", "i_line", "e_line"},
    "motor": {"i_a", "i_f", "torque", "i_dc"},
    "controller": {"torque_ref", "lambda_opt"},
}

#: VehicleDynamics rail_condition codes
RAIL_CONDITIONS = {0: "dry", 1: "wet", 2: "low"}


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


def first_of(found: dict[str, list[str]], role: str) -> str | None:
    """The first instance of a role, or None."""
    return found[role][0] if found[role] else None


def column(columns: Mapping[str, np.ndarray], inst: str | None, var: str) -> np.ndarray | None:
    """Column 'inst.var' as floats, or None when not recorded."""
    if inst is None:
        return None
    name = f"{inst}.{var}"
    return np.asarray(columns[name], dtype=float) if name in columns else None


def change(y: np.ndarray | None) -> float | None:
    """Last minus first value (None for a missing or empty column)."""
    return None if y is None or len(y) == 0 else float(y[-1] - y[0])


def peak_abs(y: np.ndarray | None) -> float | None:
    return None if y is None or len(y) == 0 else float(np.max(np.abs(y)))


def median(y: np.ndarray) -> float:
    """np.median of a non-empty array without NaN, the same number (the middle sorted
    value, or the mean of the two middle ones), without np.median's first call
    importing numpy.ma."""
    ordered = np.sort(y)
    middle = len(ordered) // 2
    return float(ordered[middle]) if len(ordered) % 2 else float((ordered[middle - 1] + ordered[middle]) / 2.0)


def integrate(t: np.ndarray, y: np.ndarray) -> float:
    """Trapezoidal integral of y over t."""
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))
