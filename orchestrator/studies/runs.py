"""One run of a study: its fully resolved scenario, its key, and running it.

:func:`execute_run` is what a worker executes: it runs the whole scenario with
:func:`orchestrator.run` in its own process, writes the run's folder itself and
returns only the row of KPIs. A run that fails (a value the FMU rejects, NaN, a
scenario the checks reject, a KPI the run cannot give) is a row with its error.

The run folder ``runs/<key>/`` holds ``scenario.json`` (what was run),
``summary.json``, ``timeseries.parquet`` when the study keeps time series, and
``row.json``, written last: a folder with a ``row.json`` of the same key is a
completed run, which a resumed study does not run again.
"""
from __future__ import annotations

import copy
import hashlib
import json
import logging
import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..scenario import ScenarioError
from .kpis import KpiError, kpi_values
from .spec import RAIL_CONDITIONS, Kpi, Study, rail_signal

ROW_FILE = "row.json"
SERIES_FILE = "timeseries.parquet"
#: the folder of the run folders, in the study's folder
RUNS_DIR = "runs"


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (small, picklable)."""

    index: int
    key: str
    columns: dict[str, Any]  # the varied values as table cells
    scenario: dict
    overrides: dict[str, Any]
    kpis: tuple[Kpi, ...]
    keep_time_series: bool
    decimation: int
    run_dir: str
    from_snapshot: str | None = None


def _set_rail_conditions(doc: dict, value: str | list[str]) -> None:
    name = rail_signal(doc)
    signal = doc["signals"][name]
    if isinstance(value, list):  # one condition per breakpoint of the scenario's table
        signal["values"] = [RAIL_CONDITIONS[c] for c in value]
    else:  # one condition for the whole run
        kept = {k: signal[k] for k in ("description", "to") if k in signal}
        doc["signals"][name] = {"type": "constant", "value": RAIL_CONDITIONS[value], **kept}


def _scale_signal(signal: dict, factor: float) -> None:
    if signal["type"] == "constant":
        signal["value"] = signal["value"] * factor
    else:
        signal["values"] = [v * factor for v in signal["values"]]


def resolve_run(study: Study, point: dict[str, Any]) -> dict:
    """The run's scenario document with the point's signal changes, stop time and
    step applied, and its parameter/start-value overrides (``{"motor_1.Rq": 0.2}``)."""
    doc = copy.deepcopy(study.base)
    if study.stop_time_s is not None:
        doc["stop_time_s"] = study.stop_time_s
    if study.step_s is not None:
        doc.setdefault("algorithm", {})["step_s"] = study.step_s
    overrides: dict[str, Any] = {}
    for name, value in point.items():
        quantity = study.quantities[name]
        if quantity.kind == "variable":
            overrides[quantity.target] = value
        elif quantity.kind == "scale":
            _scale_signal(doc["signals"][quantity.target], value)
        elif quantity.kind == "value":
            doc["signals"][quantity.target]["value"] = value
        else:
            _set_rail_conditions(doc, value)
    resolved = {"scenario": doc, "overrides": overrides}
    if study.from_snapshot is not None:  # the key follows the snapshot's content
        digest = hashlib.sha256(study.from_snapshot.read_bytes()).hexdigest()
        resolved["from_snapshot"] = {"path": str(study.from_snapshot), "sha256": digest}
    return resolved


def run_key(resolved: dict) -> str:
    """SHA-256 of the resolved run (and the package version that runs it)."""
    from ..version import __version__

    text = json.dumps({"orchestrator": __version__, **resolved}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def table_cells(point: dict[str, Any]) -> dict[str, Any]:
    """Varied values as table cells: a rail-condition sequence as 'dry,wet,low'."""
    return {k: ",".join(v) if isinstance(v, list) else v for k, v in point.items()}


def run_folder(key: str) -> str:
    """A run's folder in the study's folder: ``runs/`` and the start of its key."""
    return f"{RUNS_DIR}/{key[:16]}"


def build_tasks(study: Study, points: list[dict[str, Any]], out_dir: Path) -> list[RunTask]:
    tasks = []
    for index, point in enumerate(points):
        resolved = resolve_run(study, point)
        key = run_key(resolved)
        tasks.append(RunTask(index=index, key=key, columns=table_cells(point), scenario=resolved["scenario"],
                             overrides=resolved["overrides"], kpis=tuple(study.kpis),
                             keep_time_series=study.keep_time_series, decimation=study.decimation,
                             run_dir=str((out_dir / run_folder(key)).resolve()),
                             from_snapshot=str(study.from_snapshot) if study.from_snapshot is not None else None))
    return tasks


def _json_safe(obj):
    """NaN/inf -> null (JSON has no NaN), numpy scalars -> Python numbers."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _write_json(path: Path, obj) -> None:
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(_json_safe(obj), indent=1) + "\n", encoding="utf-8")
    os.replace(part, path)


def failed_row(task: RunTask, error: str, wall_time_s: float = math.nan) -> dict[str, Any]:
    row = {"run": task.index, **task.columns, "status": "failed", "error": error,
           "wall_time_s": wall_time_s, "run_time_s": math.nan, "run_id": task.key}
    row.update({kpi.name: math.nan for kpi in task.kpis})
    return row


@contextmanager
def _quiet_orchestrator_log():
    """Each run's warnings (e.g. unconnected inputs) are the same for every run of a
    study; they stay in the run's summary instead of flooding the worker's log."""
    logger = logging.getLogger("orchestrator")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def execute_run(task: RunTask) -> dict[str, Any]:
    """Run one scenario, write its folder, return its row (never raises for a run
    that fails: the study goes on)."""
    from ..api import run  # the public API, as a user would call it

    started = time.perf_counter()
    run_dir = Path(task.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_json(run_dir / "scenario.json", {"scenario": task.scenario, "overrides": task.overrides,
                                            **({"from_snapshot": task.from_snapshot} if task.from_snapshot else {})})
    row = failed_row(task, "")
    result = None
    try:
        with _quiet_orchestrator_log():
            run_started = time.perf_counter()
            try:
                # one thread per run: a study's parallelism is its runs, one worker per core
                result = run(task.scenario, overrides=task.overrides, plots=False, from_snapshot=task.from_snapshot,
                             threads=1)
            finally:
                row["run_time_s"] = time.perf_counter() - run_started
        if result.complete:
            row.update(kpi_values(list(task.kpis), result.summary, result.data))
            row.update(status="ok", error=None)
        else:
            row["error"] = result.error
    except (ScenarioError, KpiError) as e:
        row["error"] = str(e)
    except Exception as e:  # an FMU or library error mid-run: it is this run's error, not the study's
        row["error"] = f"{type(e).__name__}: {e}"
    if result is not None:
        _write_json(run_dir / "summary.json", result.summary)
        if task.keep_time_series:
            result.data.iloc[::task.decimation].to_parquet(run_dir / SERIES_FILE)
    row["wall_time_s"] = time.perf_counter() - started
    _write_json(run_dir / ROW_FILE, row)
    return row


def completed_row(task: RunTask) -> dict[str, Any] | None:
    """The row of a run this folder already holds, or None if it must (re)run: no
    row.json, another key, a KPI missing, or a time series wanted and not kept."""
    path = Path(task.run_dir) / ROW_FILE
    try:
        row = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if row.get("run_id") != task.key or any(kpi.name not in row for kpi in task.kpis):
        return None
    if task.keep_time_series and row.get("status") == "ok" and not (Path(task.run_dir) / SERIES_FILE).is_file():
        return None
    row = {k: (math.nan if v is None and k not in ("error",) else v) for k, v in row.items()}
    # this study's index and cells (an identical run may sit at another index in another study)
    row.update(run=task.index, **task.columns)
    return row
