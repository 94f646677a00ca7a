"""Where the built-in FMUs live, and copying them out for use in other FMI tools.

The FMUs are built by CMake (``fmu_build/``) during ``pip install`` and installed as
package data in ``orchestrator/fmus/``. Developers who build with plain ``cmake`` can
point ``TRACTION_FMU_DIR`` at their build's FMU folder instead.
"""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

#: Model identifiers of the FMUs this package builds (DESIGN.md section 3).
MODEL_IDENTIFIERS = ("PowerSupply", "MotorGroup", "VehicleDynamics", "SlipController")


class FMUNotFoundError(FileNotFoundError):
    """A built-in FMU is missing (the package was not built/installed)."""


def fmu_dir() -> Path:
    """Folder holding the built-in ``.fmu`` files (``TRACTION_FMU_DIR`` overrides).

    When this module is imported from a source checkout (no FMUs next to it), the
    installed copy of the package on ``sys.path`` is looked up instead."""
    env = os.environ.get("TRACTION_FMU_DIR")
    if env:
        return Path(env).expanduser().resolve()
    here = Path(__file__).resolve().parent / "fmus"
    if here.is_dir():
        return here
    for entry in sys.path:
        candidate = Path(entry or ".") / "orchestrator" / "fmus"
        if candidate.is_dir():
            return candidate.resolve()
    return here


def fmu_path(model_identifier: str) -> Path:
    """Path of the built-in FMU with this model identifier (e.g. ``"MotorGroup"``)."""
    if model_identifier not in MODEL_IDENTIFIERS:
        raise KeyError(
            f"unknown built-in FMU {model_identifier!r}; built-in FMUs are "
            + ", ".join(MODEL_IDENTIFIERS)
        )
    path = fmu_dir() / f"{model_identifier}.fmu"
    if not path.is_file():
        raise FMUNotFoundError(
            f"built-in FMU {model_identifier} not found at {path}: install the package "
            "with 'pip install .' (which builds the FMUs) or set TRACTION_FMU_DIR to a "
            "folder of built .fmu files"
        )
    return path


def fmu_paths() -> dict[str, Path]:
    """Paths of all built-in FMUs, by model identifier."""
    return {m: fmu_path(m) for m in MODEL_IDENTIFIERS}


def copy_fmus(dest: str | os.PathLike, models: list[str] | None = None) -> list[Path]:
    """Copy built-in FMUs into ``dest`` (created if needed); returns the new paths."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = []
    for m in models or MODEL_IDENTIFIERS:
        src = fmu_path(m)
        target = dest / src.name
        shutil.copy2(src, target)
        out.append(target)
    return out
