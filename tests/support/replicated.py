"""A shipped single-train scenario replicated into one system of independent copies:
the many-component system that the kernel's threads are tested and measured on.

Copy i's components are the originals prefixed ``t<i>_``, wired among themselves as
the original is; each signal is repeated per copy (a track table then follows that
copy's own position). Nothing connects one copy to another, so every copy's results
are the original's."""
from __future__ import annotations

import copy
import json

from orchestrator.scenario import resolve_scenario_path


def prefixed(name: str, i: int) -> str:
    """``component.variable`` of copy i."""
    return f"t{i}_{name}"


def replicated_scenario(name: str, copies: int, algorithm: str = "jacobi", stop_time_s: float | None = None) -> dict:
    """The scenario document of ``copies`` independent copies of the shipped scenario ``name``."""
    original = json.loads(resolve_scenario_path(name).read_text())
    doc = {key: copy.deepcopy(value) for key, value in original.items()
           if key not in ("components", "connections", "signals", "plots")}
    doc["name"] = f"{name}_x{copies}"
    doc["algorithm"] = dict(original.get("algorithm", {}), method=algorithm)
    if stop_time_s is not None:
        doc["stop_time_s"] = stop_time_s
    doc["components"], doc["connections"], doc["signals"] = {}, [], {}
    for i in range(copies):
        for component, entry in original["components"].items():
            doc["components"][prefixed(component, i)] = copy.deepcopy(entry)
        for connection in original["connections"]:
            source, target = (part.strip() for part in connection.split("->"))
            doc["connections"].append(f"{prefixed(source, i)} -> {prefixed(target, i)}")
        for signal, entry in original.get("signals", {}).items():
            entry = copy.deepcopy(entry)
            entry["to"] = [prefixed(target, i) for target in entry["to"]]
            if "position" in entry:
                entry["position"] = prefixed(entry["position"], i)
            doc["signals"][f"{signal}_{i}"] = entry
    return doc
