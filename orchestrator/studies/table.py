"""The study table: one row per run, written as study.parquet and study.csv."""
from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from .spec import Study

TABLE_FILES = ("study.parquet", "study.csv")


def build_table(study: Study, rows: list[dict]) -> pd.DataFrame:
    """Columns: run, the varied quantities, status, error, wall_time_s (the whole
    task in the worker), run_time_s (its orchestrator.run call: the run's own time),
    run_id, the KPIs."""
    columns = (["run", *study.quantities, "status", "error", "wall_time_s", "run_time_s", "run_id"]
               + [kpi.name for kpi in study.kpis])
    table = pd.DataFrame(rows, columns=columns)
    for kpi in study.kpis:
        table[kpi.name] = table[kpi.name].astype(float)
    return table.set_index("run")


def write_table(table: pd.DataFrame, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, write in (("study.parquet", table.to_parquet),
                        ("study.csv", lambda p: table.to_csv(p, float_format="%.10g"))):
        path = out_dir / name
        part = path.with_name(path.name + ".part")
        write(part)
        os.replace(part, path)
        written.append(path)
    return written
