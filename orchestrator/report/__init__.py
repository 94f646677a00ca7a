"""The report of a run: ``run.json`` (what the run was made of) and ``report.html``
(one self-contained page with the numbers, the energy balance, the figures and the
components), both in the results folder.

:func:`build_report` takes one run's folder; a study's report (its table, sortable,
and its plots) is orchestrator.studies.report, built from these same blocks.
"""
from __future__ import annotations

from pathlib import Path

from ..results import Result
from ..system import System
from .build import REPORT_NAME, ReportError, build_report
from .manifest import MANIFEST_NAME, read_manifest, write_manifest

__all__ = ["MANIFEST_NAME", "REPORT_NAME", "ReportError", "build_report", "read_manifest", "write_manifest",
           "write_run_report"]


def write_run_report(out_dir: str | Path, system: System, result: Result) -> list[Path]:
    """After a run's results are written (``result.files``): its ``run.json``, then
    ``report.html`` built from the folder. Returns both paths."""
    manifest = write_manifest(out_dir, system, result.complete, result.error, [p.name for p in result.files])
    return [manifest, build_report(out_dir)]
