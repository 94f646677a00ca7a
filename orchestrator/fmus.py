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

#: Model identifiers of the FMUs this package builds (docs/design.md#interface-contract).
MODEL_IDENTIFIERS = ("PowerSupply", "MotorGroup", "VehicleDynamics", "SlipController")
#: Line-operation FMUs of the interface contract (docs/design.md#interface-contract), one
#: per train on a line, not part of a single train's set: ``Driver`` gives a train its
#: ``v_ref`` from the itinerary and the speed limits.
OPERATION_IDENTIFIERS = ("Driver",)
#: Utility FMUs built alongside them (not part of the interface contract):
#: ``SignalSource`` carries a scenario's signal tables into an SSP (orchestrator.ssp.writer).
UTILITY_IDENTIFIERS = ("SignalSource",)
#: Supply-network FMUs (docs/design.md#interface-contract): ``TractionNetwork``, a DC line
#: with substations and many trains, swappable for the ideal source behind PowerSupply.
NETWORK_IDENTIFIERS = ("TractionNetwork",)
#: Every FMU this package builds.
ALL_IDENTIFIERS = MODEL_IDENTIFIERS + OPERATION_IDENTIFIERS + UTILITY_IDENTIFIERS + NETWORK_IDENTIFIERS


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


#: FMI versions the FMUs are built for: 2.0 archives in fmu_dir(), 3.0 in fmu_dir()/fmi3.
FMI_VERSIONS = (2, 3)


def fmu_path(model_identifier: str, fmi_version: int = 2) -> Path:
    """Path of the built-in FMU with this model identifier (e.g. ``"MotorGroup"``,
    ``"Driver"`` or the utility ``"SignalSource"``), as an FMI 2.0 (default) or FMI 3.0 archive."""
    if model_identifier not in ALL_IDENTIFIERS:
        raise KeyError(
            f"unknown built-in FMU {model_identifier!r}; built-in FMUs are "
            + ", ".join(ALL_IDENTIFIERS)
        )
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    folder = fmu_dir() if fmi_version == 2 else fmu_dir() / "fmi3"
    path = folder / f"{model_identifier}.fmu"
    if not path.is_file():
        raise FMUNotFoundError(
            f"built-in FMI {fmi_version}.0 FMU {model_identifier} not found at {path}: install "
            "the package with 'pip install .' (which builds the FMUs) or set TRACTION_FMU_DIR "
            "to a folder of built .fmu files"
        )
    return path


def fmu_paths(fmi_version: int = 2) -> dict[str, Path]:
    """Paths of the four contract FMUs, by model identifier."""
    return {m: fmu_path(m, fmi_version) for m in MODEL_IDENTIFIERS}


def copy_fmus(dest: str | os.PathLike, models: list[str] | None = None,
              fmi_version: int = 2) -> list[Path]:
    """Copy built-in FMUs into ``dest`` (created if needed); returns the new paths.
    Default: every FMU the package builds (the four contract FMUs, the Driver and the
    utility ``SignalSource``, which an exported SSP references)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = []
    for m in models or ALL_IDENTIFIERS:
        src = fmu_path(m, fmi_version)
        target = dest / src.name
        shutil.copy2(src, target)
        out.append(target)
    return out
