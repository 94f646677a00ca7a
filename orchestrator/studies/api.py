"""``orchestrator.study``: run a study and return its table.

>>> from orchestrator import study
>>> table = study("line_energy", out_dir="results/line_energy")   # doctest: +SKIP
>>> table[["value(line_voltage)", "motor_1.Rq", "energy_from_line_J"]]  # doctest: +SKIP
"""
from __future__ import annotations

import datetime as _datetime
import json
import time
from pathlib import Path

import pandas as pd

from .execute import default_workers, execute
from .load import load_study
from .record import where_text, write_execution
from .report import build_study_report
from .runs import build_tasks, completed_row
from .samples import design_points
from .table import build_table, write_table


def study(study: str | Path | dict, out_dir: str | Path | None = None, client=None,
          workers: int | None = None, scheduler: str | None = None, progress: bool = True,
          plots: bool = True) -> pd.DataFrame:
    """Run a study (a built-in name such as ``"line_energy"``, a path, or a dict) and
    return its table, one row per run (also written to ``out_dir`` as study.parquet
    and study.csv, with the plots under ``plots/``, a folder per run under ``runs/``,
    ``execution.json`` (when, where, how long, with which software) and ``report.html``,
    the study's page: its design, the sortable table and the plots).

    Where the runs execute: on ``client`` (a ``distributed.Client`` you already
    have), else on the Dask scheduler at ``scheduler`` (``"tcp://host:8786"``), else
    on an embedded ``LocalCluster`` of ``workers`` processes (default: one per core);
    ``workers=0`` runs them one after the other in this process, without Dask.

    The study is checked completely first: a bad one raises ScenarioError and writes
    nothing. Runs already complete in ``out_dir`` (same resolved scenario) are not
    run again, so an interrupted study resumes where it stopped.
    """
    spec = load_study(study)
    out = Path(out_dir) if out_dir is not None else Path("results") / spec.path.stem
    tasks = build_tasks(spec, design_points(spec), out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(spec.raw, indent=2) + "\n", encoding="utf-8")
    started_utc = _datetime.datetime.now(_datetime.timezone.utc)
    started = time.perf_counter()
    already_complete = sum(completed_row(task) is not None for task in tasks)
    rows = execute(tasks, workers=workers, scheduler=scheduler, client=client, progress=progress, title=spec.name)
    table = build_table(spec, rows)
    write_table(table, out)
    drawn = []
    if plots:
        from .plots import plot_study  # matplotlib only when drawing
        drawn = plot_study(spec, table, out)
    write_execution(out, spec, started_utc, time.perf_counter() - started, runs=len(tasks),
                    already_complete=already_complete, where=where_text(workers, scheduler, client, default_workers()),
                    plots=drawn)
    build_study_report(out)
    return table
