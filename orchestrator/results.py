"""Results of a run: the data the master recorded, the table, and writing them.

The master records one numpy array per ``component.variable`` and the times
(``time_s``); the summary is computed and the files are written from those arrays.
The pandas DataFrame indexed by time (:attr:`Result.data`) is built when the Python
API first asks for it, so a command-line run never imports pandas. The table is
written as ``results.parquet`` (the primary file: compressed, typed, read back with
``pandas.read_parquet`` into that same DataFrame) and, when asked, ``results.csv``,
next to ``summary.json``. A run that stopped early is written as
``results.INCOMPLETE.parquet`` (/ ``.csv``) with ``"complete": false`` and the error in
``summary.json`` and an ``INCOMPLETE`` marker file, so a partial table is never
taken for a complete one. Files are written to temporary names and renamed, so an
interrupted write leaves no file that looks finished.

pandas is imported when a DataFrame is asked for, pyarrow (its Parquet and CSV
writers) when the files are written, not with this module: ``validate`` and ``list``
do not need them.

Nothing here knows about railways: the KPIs are in :mod:`orchestrator.traction`.
"""
from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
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
    """What :func:`orchestrator.run` returns: the recorded arrays (``time_s`` and one
    array per column in ``columns``), the summary, how the run ended, and the files."""

    scenario: str
    time_s: np.ndarray
    columns: dict[str, np.ndarray]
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

    @cached_property
    def data(self) -> pd.DataFrame:
        """The table as a DataFrame indexed by time_s, built on first use."""
        return build_dataframe(self.time_s, self.columns)

    def __getitem__(self, column: str) -> pd.Series:
        return self.data[column]


def build_dataframe(time_s: np.ndarray, columns: Mapping[str, np.ndarray]) -> pd.DataFrame:
    """The recorded columns as a DataFrame indexed by time_s."""
    import pandas as pd

    return pd.DataFrame(dict(columns), index=pd.Index(time_s, name="time_s"))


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


def _arrow_array(values: np.ndarray):
    """One column as an Arrow array, from its buffer. pyarrow.array() is not used: it
    imports pandas to ask whether its argument is a pandas object. A NaN is stored as
    a null, as pyarrow's conversion of a DataFrame stores it (an empty CSV field)."""
    import pyarrow as pa

    values = np.ascontiguousarray(values)
    if values.dtype == np.bool_:
        data = pa.py_buffer(np.packbits(values, bitorder="little"))
        return pa.Array.from_buffers(pa.bool_(), len(values), [None, data])
    validity = None
    if values.dtype.kind == "f":
        missing = np.isnan(values)
        if missing.any():
            validity = pa.py_buffer(np.packbits(~missing, bitorder="little"))
    return pa.Array.from_buffers(pa.from_numpy_dtype(values.dtype), len(values), [validity, pa.py_buffer(values)])


def _pandas_metadata(time_s: np.ndarray, columns: Mapping[str, np.ndarray]) -> bytes:
    """The schema metadata by which ``pandas.read_parquet`` reads the file back as the
    DataFrame :func:`build_dataframe` makes (index time_s, each column's dtype): the
    description pyarrow writes for a DataFrame, written here without pandas."""
    import pyarrow as pa
    from importlib import metadata

    def described(name: str, values: np.ndarray) -> dict:
        dtype = str(values.dtype)  # for numbers and booleans pandas' type name is numpy's
        return {"name": name, "field_name": name, "pandas_type": dtype, "numpy_type": dtype, "metadata": None}

    try:
        pandas_version = metadata.version("pandas")
    except metadata.PackageNotFoundError:
        pandas_version = None
    return json.dumps({
        "index_columns": ["time_s"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [described(n, np.asarray(v)) for n, v in columns.items()] + [described("time_s", time_s)],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": pandas_version,
    }).encode()


def arrow_table(time_s: np.ndarray, columns: Mapping[str, np.ndarray], time_first: bool = False):
    """The recorded arrays as a pyarrow Table: the columns, then time_s (as pyarrow
    lays out a DataFrame with its index), or time_s first with ``time_first``."""
    import pyarrow as pa

    names = list(columns)
    arrays = [_arrow_array(columns[n]) for n in names]
    if time_first:
        return pa.Table.from_arrays([_arrow_array(time_s)] + arrays, names=["time_s"] + names)
    return pa.Table.from_arrays(arrays + [_arrow_array(time_s)], names=names + ["time_s"])


def _write_parquet(path: Path, table) -> None:
    import pyarrow.parquet as pq
    import pyarrow.types as pa_types

    floats = [f.name for f in table.schema if pa_types.is_floating(f.type)]
    pq.write_table(table, path, use_byte_stream_split=floats, **PARQUET_OPTIONS)


def _write_csv(path: Path, time_s: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
    """CSV by pyarrow's writer, time first (each number the shortest text that reads
    back to the same double)."""
    import pyarrow.csv as pa_csv

    pa_csv.write_csv(arrow_table(time_s, columns, time_first=True), path)


def write_results(out_dir: str | Path, time_s: np.ndarray, columns: Mapping[str, np.ndarray], summary: dict,
                  units: dict[str, str] | None = None, csv: bool = False) -> list[Path]:
    """Write the table of the recorded arrays (Parquet; CSV too with ``csv``),
    summary.json and, if incomplete, a marker."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    complete = bool(summary.get("complete"))
    stem = "results" if complete else "results.INCOMPLETE"
    for stale in ("results.csv", "results.parquet", "results.INCOMPLETE.csv", "results.INCOMPLETE.parquet", "INCOMPLETE"):
        (out / stale).unlink(missing_ok=True)
    table = arrow_table(time_s, columns)
    schema_metadata = {b"pandas": _pandas_metadata(time_s, columns)}
    if units:  # read back with pyarrow.parquet.read_schema(path).metadata[b"units"]
        schema_metadata[b"units"] = json.dumps(units).encode()
    table = table.replace_schema_metadata(schema_metadata)
    files = [_atomic(out / f"{stem}.parquet", lambda p: _write_parquet(p, table))]
    if csv:
        files.append(_atomic(out / f"{stem}.csv", lambda p: _write_csv(p, time_s, columns)))
    meta = dict(summary)
    if units:
        meta["units"] = units
    files.append(_atomic(out / "summary.json", lambda p: p.write_text(json.dumps(_clean(meta), indent=2) + "\n")))
    if not complete:
        files.append(_atomic(out / "INCOMPLETE", lambda p: p.write_text(
            "This run stopped before its stop time; the results hold what was recorded until then.\n"
            f"{summary.get('error')}\n")))
    return files
