"""Plots of a study, chosen by its shape (PNG files under ``plots/``).

- a random block: a histogram per KPI (one per combination of the other varied
  quantities, overlaid) and a scatter matrix of the sampled quantities and the KPIs;
- otherwise, a KPI against the first varied quantity, one line per value of the
  second (further quantities each get their own line too);
- a 2-D design (two axes: grid quantities, each paired group counting as one): also a
  heat map per KPI.

Only completed runs are drawn. Each plot comes with its caption (what it shows, in
words), which the study's report prints under it.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from pandas.plotting import scatter_matrix  # noqa: E402

from .samples import dimensions  # noqa: E402
from .spec import Study  # noqa: E402

#: Most lines or overlaid histograms drawn in one figure; more would be unreadable.
MAX_SERIES = 12


@dataclass(frozen=True)
class StudyPlot:
    """A plot file and what it shows."""

    path: Path
    caption: str


def _file_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _series_text(table: pd.DataFrame, by: list[str], each: str) -> str:
    """``, one line per value of rail_conditions`` (and how many were left out)."""
    if not by:
        return ""
    n_groups = table.groupby(by).ngroups
    left_out = f" (the first {MAX_SERIES} of {n_groups})" if n_groups > MAX_SERIES else ""
    return f", one {each} per value of {' and '.join(by)}{left_out}"


def _groups(table: pd.DataFrame, by: list[str]):
    """(label, rows) per combination of the ``by`` columns (one group if none)."""
    if not by:
        return [("", table)]
    groups = list(table.groupby(by, sort=True))[:MAX_SERIES]
    return [(", ".join(f"{b} = {v}" for b, v in zip(by, key if isinstance(key, tuple) else (key,))), rows)
            for key, rows in groups]


def kpi_lines(study: Study, table: pd.DataFrame, kpi: str, axes: list[str], out: Path) -> StudyPlot:
    x, rest = axes[0], axes[1:]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, rows in _groups(table, rest):
        rows = rows.sort_values(x)
        ax.plot(rows[x].astype(str) if rows[x].dtype == object else rows[x], rows[kpi], "o-", label=label or None)
    ax.set_xlabel(x)
    ax.set_ylabel(kpi)
    ax.set_title(f"{study.name}: {kpi}")
    ax.grid(True, alpha=0.3)
    if rest:
        ax.legend(fontsize=8)
    caption = (f"{kpi} against {x}{_series_text(table, rest, 'line')}, over the {len(table)} completed runs.")
    return StudyPlot(_save(fig, out / f"lines_{_file_name(kpi)}.png"), caption)


def kpi_heat_map(study: Study, table: pd.DataFrame, kpi: str, axes: list[str], out: Path) -> StudyPlot:
    x, y = axes
    grid = table.pivot_table(index=y, columns=x, values=kpi, aggfunc="mean")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    image = ax.imshow(grid.to_numpy(dtype=float), origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(grid.columns)), [f"{v:.4g}" if isinstance(v, float) else str(v) for v in grid.columns])
    ax.set_yticks(range(len(grid.index)), [f"{v:.4g}" if isinstance(v, float) else str(v) for v in grid.index])
    values = grid.to_numpy(dtype=float)
    for (i, j), value in np.ndenumerate(values):
        if np.isfinite(value):
            ax.text(j, i, f"{value:.4g}", ha="center", va="center", fontsize=7, color="w")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{study.name}: {kpi}")
    fig.colorbar(image, ax=ax, label=kpi)
    caption = (f"Heat map of {kpi} over {x} (columns) and {y} (rows), one cell per combination; "
               "a blank cell has no completed run.")
    return StudyPlot(_save(fig, out / f"heatmap_{_file_name(kpi)}.png"), caption)


def kpi_histogram(study: Study, table: pd.DataFrame, kpi: str, by: list[str], out: Path) -> StudyPlot:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    finite = table[kpi][np.isfinite(table[kpi])]
    bins = np.histogram_bin_edges(finite, bins="auto") if len(finite) else 10
    for label, rows in _groups(table, by):
        ax.hist(rows[kpi].dropna(), bins=bins, alpha=0.55, label=label or None)
    ax.set_xlabel(kpi)
    ax.set_ylabel("runs")
    ax.set_title(f"{study.name}: {kpi} over {len(table)} runs")
    if by:
        ax.legend(fontsize=8)
    series = _series_text(table, by, "histogram") + (", overlaid" if by else "")
    caption = f"Histogram of {kpi} over the {len(table)} completed runs{series}."
    return StudyPlot(_save(fig, out / f"histogram_{_file_name(kpi)}.png"), caption)


def sample_scatter_matrix(study: Study, table: pd.DataFrame, columns: list[str], by: list[str],
                          out: Path) -> StudyPlot:
    colours = None
    if by:
        keys = table[by].astype(str).agg(", ".join, axis=1)
        palette = {k: plt.cm.tab10(i % 10) for i, k in enumerate(sorted(keys.unique()))}
        colours = keys.map(palette).tolist()
    size = 2.2 * len(columns)
    axes = scatter_matrix(table[columns].astype(float), figsize=(size, size), c=colours, diagonal="hist",
                          alpha=0.8, s=14)
    fig = axes[0, 0].figure
    for a in axes.ravel():
        a.xaxis.label.set_fontsize(7)
        a.yaxis.label.set_fontsize(7)
    fig.suptitle(f"{study.name}: samples and KPIs" + (f" (colour: {', '.join(by)})" if by else ""))
    caption = (f"Scatter matrix of {', '.join(columns)} over the {len(table)} completed runs, "
               "histograms on the diagonal" + (f"; the colour is the value of {' and '.join(by)}." if by else "."))
    return StudyPlot(_save(fig, out / "scatter_matrix.png"), caption)


def plot_study(study: Study, table: pd.DataFrame, out_dir: Path) -> list[StudyPlot]:
    done = table[table["status"] == "ok"]
    if done.empty:
        return []
    out = out_dir / "plots"
    out.mkdir(parents=True, exist_ok=True)
    kpis = [kpi.name for kpi in study.kpis]
    axes = dimensions(study)
    plots = []
    if study.random:
        sampled = list(study.random["quantities"])
        for kpi in kpis:
            plots.append(kpi_histogram(study, done, kpi, axes, out))
        plots.append(sample_scatter_matrix(study, done, sampled + kpis, axes, out))
        return plots
    for kpi in kpis:
        plots.append(kpi_lines(study, done, kpi, axes, out))
        if len(axes) == 2:
            plots.append(kpi_heat_map(study, done, kpi, axes, out))
    return plots
