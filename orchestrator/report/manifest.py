"""``run.json``: what a run was made of, written next to ``summary.json``.

The results folder holds the numbers; this manifest holds what is needed to say where
they came from and to rebuild the report from the folder alone: the scenario (name,
description, file, times, master settings), each component's FMU file (model
identifier, FMI version, GUID or instantiation token, SHA-256), the parameters and start
values that differ from the FMU's defaults, the warnings of the checks, the versions
of the software that ran it, and the names of the files the run wrote.
"""
from __future__ import annotations

import datetime as _datetime
import hashlib
import json
import math
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from ..system import Component, System

MANIFEST_NAME = "run.json"
#: the Python packages whose versions are recorded (distribution names)
SOFTWARE = ("traction-cosim", "fmpy", "numpy", "pandas", "matplotlib", "jinja2")


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _default_value(fmi_type: str, start: str | None) -> Any:
    """The FMU's start attribute as a Python value (None when it has none)."""
    if start is None:
        return None
    if fmi_type == "Boolean":
        return str(start).lower() in ("true", "1")
    if fmi_type == "String":
        return start
    try:
        number = float(start)
    except ValueError:
        return start
    return number if fmi_type in ("Real", "Float64", "Float32") else int(number)


def _differs(value: Any, default: Any) -> bool:
    if default is None:
        return True
    if isinstance(value, (int, float)) and isinstance(default, (int, float)):
        return not math.isclose(float(value), float(default), rel_tol=1e-12, abs_tol=0.0)
    return value != default


def changed_settings(comp: Component) -> list[dict[str, Any]]:
    """The component's parameters and start values that the scenario (or --set) gives
    a value other than the FMU's own default."""
    out = []
    for var, value in comp.settings:
        default = _default_value(var.fmi_type, var.start)
        if _differs(value, default):
            out.append({"name": var.name, "kind": "parameter" if var.causality == "parameter" else "start value",
                        "value": value, "default": default, "unit": var.unit, "description": var.description})
    return out


def component_record(comp: Component) -> dict[str, Any]:
    md = comp.md
    path = Path(comp.spec.fmu_path)
    interface = md.coSimulation if comp.interface == "cs" else md.modelExchange
    return {
        "name": comp.name,
        "fmu": comp.spec.fmu,
        "file": str(path),
        "file_name": path.name,
        "model_identifier": interface.modelIdentifier if interface is not None else path.stem,
        "model_name": md.modelName,
        "fmi_version": md.fmiVersion,
        "guid": md.guid,
        "sha256": sha256_of(path),
        "interface": {"cs": "co-simulation", "me": "model-exchange"}[comp.interface],
        "step_multiple": comp.step_multiple,
        "changed": changed_settings(comp),
    }


def software_versions(packages: tuple[str, ...] = SOFTWARE) -> dict[str, str]:
    """The installed version of each package (distribution name), Python's and the platform."""
    versions = {}
    for name in packages:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    versions["python"] = platform.python_version()
    versions["platform"] = platform.platform()
    return versions


def build_manifest(system: System, complete: bool, error: str | None,
                   files: list[str] | None = None) -> dict[str, Any]:
    sc = system.scenario
    return {
        "scenario": {
            "name": sc.name, "description": sc.description, "file": str(sc.path),
            "start_time_s": sc.start_time_s, "stop_time_s": sc.stop_time_s,
            "algorithm": sc.method, "step_s": sc.step_s, "decimation": sc.decimation, "plots": sc.plots,
        },
        "complete": complete,
        "error": error,
        "created_utc": _datetime.datetime.now(_datetime.timezone.utc).isoformat(timespec="seconds"),
        "components": [component_record(comp) for comp in system.components.values()],
        "connections": [f"{c.source.ref} -> {c.target.ref}" for c in system.connections],
        "warnings": list(system.warnings),
        "software": software_versions(),
        # the files this run wrote: figures left in the folder by an earlier run are not its own
        "files": sorted(files or []),
    }


def write_manifest(out_dir: str | Path, system: System, complete: bool, error: str | None,
                   files: list[str] | None = None) -> Path:
    """Write ``run.json`` into the results folder; returns its path."""
    path = Path(out_dir) / MANIFEST_NAME
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(build_manifest(system, complete, error, files), indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def read_manifest(folder: str | Path) -> dict[str, Any] | None:
    """The folder's ``run.json``, or None when the run did not write one."""
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))
