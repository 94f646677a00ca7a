"""``execution.json``: how a study was executed, written next to its table.

The table holds each run's numbers; this record holds what the study's report shows
beyond them and could not find out later: the study's name and description as
resolved (a study file without a name is named after its file), when and where it
ran (in this process, on an embedded LocalCluster, on a Dask scheduler), how long
this pass took and how many runs an earlier pass had already completed, the plots
it drew with their captions, and the versions of the software that ran it.
"""
from __future__ import annotations

import datetime as _datetime
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..report.manifest import SOFTWARE, software_versions
from .spec import Study

if TYPE_CHECKING:  # plots imports matplotlib, which a study without plots does not need
    from .plots import StudyPlot

EXECUTION_NAME = "execution.json"
#: the packages whose versions are recorded: those of a run, and those a study adds
STUDY_SOFTWARE = (*SOFTWARE, "dask", "distributed", "pyarrow", "jsonschema", "tqdm")


def where_text(workers: int | None, scheduler: str | None, client, default_workers: int) -> str:
    """Where the runs executed, in words (the same choice as execute.execute makes)."""
    if client is not None:
        return "on the cluster of the Dask client given"
    if scheduler:
        return f"on the Dask scheduler at {scheduler}"
    if workers == 0:
        return "one after the other in the calling process (no Dask)"
    n = workers or default_workers
    return f"on an embedded Dask LocalCluster of {n} worker process{'es' if n != 1 else ''}"


def write_execution(out_dir: Path, study: Study, started_utc: _datetime.datetime, wall_time_s: float,
                    runs: int, already_complete: int, where: str, plots: list[StudyPlot]) -> Path:
    """Write ``execution.json`` into the study's folder; returns its path."""
    record: dict[str, Any] = {
        "name": study.name,
        "description": study.description,
        "started_utc": started_utc.isoformat(timespec="seconds"),
        "wall_time_s": wall_time_s,
        "runs": runs,
        "already_complete": already_complete,
        "where": where,
        # the plots of this pass: any other PNG under plots/ is from an earlier one
        "plots": [{"file": plot.path.relative_to(out_dir).as_posix(), "caption": plot.caption} for plot in plots],
        "software": software_versions(STUDY_SOFTWARE),
    }
    path = out_dir / EXECUTION_NAME
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    os.replace(part, path)
    return path


def read_execution(folder: Path) -> dict[str, Any] | None:
    """The folder's ``execution.json``, or None when the study did not write one
    (raises json.JSONDecodeError for a damaged one)."""
    path = folder / EXECUTION_NAME
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))
