"""``report.html`` of a study: one self-contained page with what was varied, the study
table (one row per run, sortable by a click on a column header), its plots and the
software that ran it.

It is built from the study's folder alone (``study.json``, ``study.csv``,
``execution.json``, the PNGs under ``plots/``, the run folders), so
``python -m orchestrator report DIR`` rebuilds it at any time. It reuses the run
report's building blocks (report.build): the template environment and style sheet,
the number formats and the embedding of PNGs.
"""
from __future__ import annotations

import datetime as _datetime
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ..listing import format_number
from ..report import REPORT_NAME, ReportError
from ..report.build import Figure, embed_png, quantity, template_environment, write_page
from .record import EXECUTION_NAME, read_execution
from .runs import run_folder
from .spec import parse_kpi, parse_quantity

STUDY_FILE = "study.json"
TABLE_FILE = "study.csv"
#: shown in a cell with no value (a failed run's KPIs)
NO_VALUE = "\u2013"

#: what each statistic of a recorded variable is (studies.kpis.statistic)
STATISTIC_MEANINGS = {
    "final": "value at the end of the run of",
    "min": "minimum of",
    "max": "maximum of",
    "mean": "time average of",
    "rms": "root mean square over time of",
    "max_abs": "largest absolute value of",
}


def is_study_folder(folder: str | Path) -> bool:
    """A study's folder has its ``study.json`` (its table may still be missing)."""
    return (Path(folder) / STUDY_FILE).is_file()


@dataclass
class Column:
    """A column of the study table: its name in study.csv, its header, and how it sorts."""

    name: str
    header: str
    sort: str  # "number" or "text"
    role: str  # "run", "quantity", "status", "wall_time", "kpi"
    title: str = ""


def read_study_doc(folder: Path) -> dict:
    path = folder / STUDY_FILE
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ReportError(f"{path}: not readable JSON ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("kpis"), list) or not isinstance(doc.get("vary"), dict):
        raise ReportError(f"{path}: not a study (a study has 'vary' and 'kpis')")
    return doc


def paired_groups(vary: dict) -> list[dict]:
    paired = vary.get("paired", [])
    return [paired] if isinstance(paired, dict) else list(paired)


def varied_names(doc: dict) -> list[str]:
    """The varied quantities in the table's order: grid, paired groups, random."""
    vary = doc["vary"]
    names = list(vary.get("grid", {}))
    for group in paired_groups(vary):
        names += list(group)
    return names + list((vary.get("random") or {}).get("quantities", {}))


def read_table(folder: Path, doc: dict) -> pd.DataFrame:
    path = folder / TABLE_FILE
    if not path.is_file():
        raise ReportError(f"{folder}: a study's folder without its {TABLE_FILE}: the study did not finish; "
                          "run it again into this folder to complete it (completed runs are kept)")
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise ReportError(f"{path}: not readable as a table ({e})") from None
    needed = ["run", *varied_names(doc), "status", "error", "wall_time_s", "run_id", *doc["kpis"]]
    missing = [name for name in needed if name not in table.columns]
    if missing:
        raise ReportError(f"{path}: no column {missing[0]!r} of {folder / STUDY_FILE} "
                          "(the table is from another study)")
    return table


def quantity_meaning(name: str) -> str:
    """What a varied quantity sets, in words (studies.spec.parse_quantity)."""
    quantity_ = parse_quantity(name, "")
    if quantity_.kind == "variable":
        instance, variable = quantity_.target.split(".", 1)
        return f"parameter or start value {variable} of {instance}"
    if quantity_.kind == "scale":
        return f"factor on the values of signal {quantity_.target}"
    if quantity_.kind == "value":
        return f"value of the constant signal {quantity_.target}"
    return "rail condition (dry, wet, low) of the signal feeding the rail_condition inputs"


def kpi_meaning(name: str) -> str:
    kpi = parse_kpi(name)
    if kpi.statistic is None:
        return f"summary.json key {'.'.join(kpi.summary_path)}"
    return f"{STATISTIC_MEANINGS[kpi.statistic]} the recorded variable {kpi.variable}"


def value_text(value: Any) -> str:
    """A varied value as written in the study: a rail-condition sequence as [dry, wet]."""
    if isinstance(value, list):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    return format_number(value)


def distribution_text(dist: dict) -> str:
    kind = dist["distribution"]
    if kind == "normal":
        return f"normal, mean {format_number(dist['mean'])}, standard deviation {format_number(dist['std'])}"
    name = "log-uniform" if kind == "log_uniform" else "uniform"
    return f"{name} from {format_number(dist['low'])} to {format_number(dist['high'])}"


def design(doc: dict) -> tuple[list[dict], str]:
    """The rows of the 'what was varied' table, and how the runs are made of them
    (``4 (grid) x 20 (random samples) = 80 runs``)."""
    vary = doc["vary"]
    rows: list[dict] = []
    factors: list[tuple[int, str]] = []  # (runs, how they are made) per block
    grid = vary.get("grid", {})
    for name, values in grid.items():
        rows.append({"block": "grid", "quantity": name, "meaning": quantity_meaning(name),
                     "values_text": ", ".join(value_text(v) for v in values)})
    if grid:
        factors.append((math.prod(len(values) for values in grid.values()),
                        " \u00d7 ".join(str(len(values)) for values in grid.values()) + " (grid)"))
    groups = paired_groups(vary)
    for index, group in enumerate(groups):
        block = "paired" if len(groups) == 1 else f"paired group {index + 1}"
        for name, values in group.items():
            rows.append({"block": block, "quantity": name, "meaning": quantity_meaning(name),
                         "values_text": ", ".join(value_text(v) for v in values)})
        n_entries = len(next(iter(group.values()), []))
        factors.append((n_entries, f"{n_entries} ({block}, taken together)"))
    random = vary.get("random")
    if random:
        for name, dist in random["quantities"].items():
            rows.append({"block": "random", "quantity": name, "meaning": quantity_meaning(name),
                         "values_text": distribution_text(dist)})
        samples = random["samples"]
        factors.append((samples, f"{samples} (random samples, seed {random['seed']}, numpy PCG64)"))
    total = math.prod(runs for runs, _ in factors)
    return rows, " \u00d7 ".join(how for _, how in factors) + f" = {total} run{'s' if total != 1 else ''}"


def table_columns(doc: dict, table: pd.DataFrame) -> list[Column]:
    def sort_of(name: str) -> str:
        values = table[name].dropna()
        return "number" if pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values) \
            else "text"

    columns = [Column("run", "run", "number", "run", "the run's number, in the order of the design")]
    columns += [Column(name, name, sort_of(name), "quantity", quantity_meaning(name)) for name in varied_names(doc)]
    columns += [Column("status", "status", "text", "status", "ok, or failed (its error on the line below)"),
                Column("wall_time_s", "wall time [s]", "number", "wall_time",
                       "the whole run in its worker: set-up, stepping, KPIs, writing its folder")]
    columns += [Column(name, name, "number", "kpi", kpi_meaning(name)) for name in doc["kpis"]]
    return columns


def cell(value: Any, column: Column) -> dict[str, str]:
    """A table cell: the text shown, and the exact value it sorts by (``data-value``)."""
    missing = value is None or (isinstance(value, float) and math.isnan(value))
    if missing:
        return {"text": NO_VALUE if column.role in ("kpi", "wall_time") else "", "value": "", "title": ""}
    if column.sort == "text":
        return {"text": str(value), "value": str(value), "title": ""}
    exact = format_number(value)
    text = f"{value:.3g}" if column.role == "wall_time" else quantity(value, "").text
    return {"text": text, "value": exact, "title": exact}


def study_rows(table: pd.DataFrame, columns: list[Column], folder: Path) -> list[dict]:
    rows = []
    for record in table.to_dict("records"):
        run_dir = run_folder(str(record["run_id"]))
        report = f"{run_dir}/{REPORT_NAME}"
        rows.append({
            "run": record["run"],
            "failed": record["status"] != "ok",
            "error": record["error"] if isinstance(record["error"], str) else "",
            "cells": [{**cell(record[c.name], c), "role": c.role, "sort": c.sort} for c in columns],
            "run_dir": run_dir,
            "folder_name": run_dir.rsplit("/", 1)[-1],
            "report": report if (folder / report).is_file() else None,
        })
    return rows


def study_plots(folder: Path, execution: dict | None) -> list[Figure]:
    """The plots this pass drew, with their captions (execution.json); without the
    record, every PNG under plots/ with its file name."""
    if execution is not None:
        listed = [(entry["file"], entry["caption"]) for entry in execution.get("plots", [])]
    else:
        listed = [(p.relative_to(folder).as_posix(), p.name) for p in sorted((folder / "plots").glob("*.png"))]
    return [embed_png((folder / file).read_bytes(), file, caption) for file, caption in listed
            if (folder / file).is_file()]


def base_scenario(folder: Path, doc: dict, table: pd.DataFrame) -> dict[str, Any]:
    """The base scenario as its runs ran it: name and description from the first run
    folder's scenario.json (the resolved scenario), with the study's stop time and step."""
    resolved: dict = {}
    for run_id in table["run_id"]:
        path = folder / run_folder(str(run_id)) / "scenario.json"
        if path.is_file():
            try:
                resolved = json.loads(path.read_text(encoding="utf-8")).get("scenario", {})
            except json.JSONDecodeError:
                continue
            break
    algorithm = resolved.get("algorithm") or {}
    return {
        "as_written": doc.get("scenario", ""),
        "name": resolved.get("name", doc.get("scenario", "")),
        "description": resolved.get("description", ""),
        "stop_time_s": doc.get("stop_time_s", resolved.get("stop_time_s")),
        "stop_time_set": "stop_time_s" in doc,
        "step_s": doc.get("step_s", algorithm.get("step_s")),
        "step_set": "step_s" in doc,
    }


def duration_text(seconds: float) -> str:
    """``12.3 s``, ``4 min 17 s``, ``2 h 05 min``."""
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 60:
        return f"{seconds:.3g} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def summary_of(table: pd.DataFrame, execution: dict | None) -> dict[str, Any]:
    n_ok = int((table["status"] == "ok").sum())
    summed = float(table["wall_time_s"].dropna().sum())
    return {
        "runs": len(table),
        "complete": n_ok,
        "failed": len(table) - n_ok,
        "wall_time": duration_text(execution["wall_time_s"]) if execution else None,
        "where": (execution or {}).get("where"),
        "already_complete": (execution or {}).get("already_complete", 0),
        "started_utc": (execution or {}).get("started_utc"),
        "runs_summed": duration_text(summed),
    }


def study_report_context(folder: Path) -> dict[str, Any]:
    """Everything the study template shows, from the study's folder."""
    if not folder.is_dir():
        raise ReportError(f"{folder}: no such folder")
    doc = read_study_doc(folder)
    table = read_table(folder, doc)
    try:
        execution = read_execution(folder)
    except json.JSONDecodeError as e:
        raise ReportError(f"{folder / EXECUTION_NAME}: not readable JSON ({e})") from None
    name = (execution or {}).get("name") or doc.get("name") or folder.name
    columns = table_columns(doc, table)
    varied, runs_text = design(doc)
    return {
        "title": f"{name}: study report",
        "name": name,
        "description": (execution or {}).get("description", doc.get("description", "")),
        "scenario": base_scenario(folder, doc, table),
        "varied": varied,
        "runs_text": runs_text,
        "kpis": [{"name": k, "meaning": kpi_meaning(k)} for k in doc["kpis"]],
        "summary": summary_of(table, execution),
        "columns": columns,
        "rows": study_rows(table, columns, folder),
        "plots": study_plots(folder, execution),
        "execution": execution,
        "software": (execution or {}).get("software", {}),
        "built_utc": _datetime.datetime.now(_datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def build_study_report(folder: str | Path) -> Path:
    """Write ``report.html`` into a study's folder from the files there; returns its path."""
    folder = Path(folder)
    html = template_environment().get_template("study_report.html.j2").render(**study_report_context(folder))
    return write_page(folder / REPORT_NAME, html)
