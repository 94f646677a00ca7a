"""Results of a run: the data the master recorded, the table, and writing them.

The table is a pandas DataFrame indexed by time (``time_s``) with one column per
recorded ``component.variable``. It is written as ``results.parquet`` (the primary
file: compressed, typed, read back with ``pandas.read_parquet``) and, when asked,
``results.csv``, next to ``summary.json``. A run that stopped early is written as
``results.INCOMPLETE.parquet`` (/ ``.csv``) with ``"complete": false`` and the error in
``summary.json`` and an ``INCOMPLETE`` marker file, so a partial table is never
taken for a complete one. Files are written to temporary names and renamed, so an
interrupted write leaves no file that looks finished.

pandas and pyarrow are imported when a table is built or written, not with this
module: ``validate`` and ``list`` do not need them.

Nothing here knows about railways: the KPIs are in :mod:`orchestrator.traction`.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class RunData:
    """What the master records: times, one array per recorded variable, how it ended."""

    time_s: np.ndarray
    columns: dict[str, np.ndarray]
    complete: bool
    error: str | None
    wall_time_s: float
    steps_done: int
    fmu_step_time_s: float | None = None
    units: dict[str, str] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)
    engine: str | None = None             # the engine that stepped ("native", "python"); None: did not get to step
    threads: int = 1                      # the threads that stepped each macro step
    loop_time_s: float | None = None      # wall time of the stepping loop alone (complete runs)
    loop_cpu_time_s: float | None = None  # CPU time of the process over that loop
    #: native engine with timing: seconds inside doStep, inside the FMUs' set/get, and in the clock reads
    timing_breakdown_s: dict[str, float] | None = None
    interrupted_by: int | None = None  # the signal number that stopped the run early
    coupling: dict[str, Any] | None = None   # what an iterative or step-controlled master reports


@dataclass
class Result:
    """What :func:`orchestrator.run` returns."""

    scenario: str
    data: pd.DataFrame
    summary: dict[str, Any]
    complete: bool
    error: str | None = None
    out_dir: Path | None = None
    files: list[Path] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)
    interrupted_by: int | None = None  # the signal number (SIGINT, SIGTERM) that stopped the run
    #: why the files are not in the folder asked for (out_dir is then a fallback folder)
    write_error: str | None = None

    def __getitem__(self, column: str) -> pd.Series:
        return self.data[column]


def build_dataframe(run: RunData) -> pd.DataFrame:
    """The recorded columns as a DataFrame indexed by time_s."""
    import pandas as pd

    return pd.DataFrame(run.columns, index=pd.Index(run.time_s, name="time_s"))


def run_summary(run: RunData, scenario_name: str, method: str, step_s: float) -> dict[str, Any]:
    """How the run went: scenario, algorithm, time span, steps, wall time."""
    t = run.time_s
    summary = {
        "scenario": scenario_name,
        "complete": run.complete,
        "error": run.error,
        "algorithm": method,
        "step_s": step_s,
        "start_time_s": float(t[0]) if len(t) else None,
        "end_time_s": float(t[-1]) if len(t) else None,
        "macro_steps": run.steps_done,
        "interrupted_by_signal": run.interrupted_by,
        "wall_time_s": run.wall_time_s,
        "loop_time_s": run.loop_time_s,          # the stepping loop alone (the rest: checks, set-up, writing)
        "loop_cpu_time_s": run.loop_cpu_time_s,
        "real_time_factor": (float(t[-1] - t[0]) / run.wall_time_s) if len(t) > 1 and run.wall_time_s > 0 else None,
    }
    if run.coupling:
        summary["coupling"] = run.coupling
    return summary


# ---------------------------------------------------------------------------------
# writing


def _clean(obj):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _atomic(path: Path, write) -> Path:
    tmp = path.with_name(path.name + ".part")
    write(tmp)
    os.replace(tmp, path)
    return path


#: Parquet settings of the result table: its float columns are smooth time series, so
#: splitting each value's bytes into streams (floating-point columns only) before zstd
#: makes the file smaller (paper1's 270 s: 7.5 MB instead of 13 MB) and writes faster
#: than dictionary encoding.
PARQUET_OPTIONS = {"compression": "zstd", "use_dictionary": False}


def _write_parquet(path: Path, table) -> None:
    import pyarrow.parquet as pq
    import pyarrow.types as pa_types

    floats = [f.name for f in table.schema if pa_types.is_floating(f.type)]
    pq.write_table(table, path, use_byte_stream_split=floats, **PARQUET_OPTIONS)


def _write_csv(path: Path, df: pd.DataFrame) -> None:
    """CSV by pyarrow's writer, time first (each number the shortest text that reads
    back to the same double)."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    pa_csv.write_csv(pa.Table.from_pandas(df.reset_index(), preserve_index=False), path)


def write_results(out_dir: str | Path, df: pd.DataFrame, summary: dict, units: dict[str, str] | None = None,
                  csv: bool = False) -> list[Path]:
    """Write the table (Parquet; CSV too with ``csv``), summary.json and, if
    incomplete, a marker."""
    import pyarrow as pa

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    complete = bool(summary.get("complete"))
    stem = "results" if complete else "results.INCOMPLETE"
    for stale in ("results.csv", "results.parquet", "results.INCOMPLETE.csv", "results.INCOMPLETE.parquet", "INCOMPLETE"):
        (out / stale).unlink(missing_ok=True)
    table = pa.Table.from_pandas(df, preserve_index=True)
    if units:  # read back with pyarrow.parquet.read_schema(path).metadata[b"units"]
        table = table.replace_schema_metadata({**table.schema.metadata, b"units": json.dumps(units).encode()})
    files = [_atomic(out / f"{stem}.parquet", lambda p: _write_parquet(p, table))]
    if csv:
        files.append(_atomic(out / f"{stem}.csv", lambda p: _write_csv(p, df)))
    meta = dict(summary)
    if units:
        meta["units"] = units
    files.append(_atomic(out / "summary.json", lambda p: p.write_text(json.dumps(_clean(meta), indent=2) + "\n")))
    if not complete:
        files.append(_atomic(out / "INCOMPLETE", lambda p: p.write_text(
            "This run stopped before its stop time; the results hold what was recorded until then.\n"
            f"{summary.get('error')}\n")))
    return files
