"""The Python API: ``validate`` a scenario, ``run`` it, ``export_ssp`` it. The CLI is
a thin layer over this; this is the one module that ties scenario, system, master,
results, the traction KPIs and figures, and SSP together.

>>> from orchestrator import run
>>> result = run("paper2", out_dir="results/paper2")      # doctest: +SKIP
>>> result.data["vehicle.slip"].tail()                    # doctest: +SKIP
"""
from __future__ import annotations

import logging
from pathlib import Path

from .errors import ScenarioError
from .master import Master
from .report import write_run_report
from .results import Result, build_dataframe, run_summary, write_results
from .exchange import build_layout
from .scenario import Scenario, load_scenario, resolve_scenario_path, scenario_from_document
from .snapshot import check_snapshot_fits, read_snapshot, snapshot_step
from .ssp.reader import load_ssp
from .ssp.writer import write_ssp
from .system import System, build_system, parameter_values
from .traction.kpis import traction_kpis

log = logging.getLogger(__name__)


def load(scenario: str | Path | dict | Scenario, overrides: list[str] | dict | None = None,
         algorithm: str | None = None, step_s: float | None = None,
         stop_time_s: float | None = None) -> Scenario:
    """A checked Scenario from a built-in name, a JSON path, an ``.ssp`` path or a dict
    (an ``.ssp`` is read into a scenario document by :func:`orchestrator.ssp.load_ssp`)."""
    if isinstance(scenario, Scenario):
        return scenario
    if not isinstance(scenario, dict):
        path = resolve_scenario_path(scenario)
        if path.suffix.lower() == ".ssp":
            return scenario_from_document(load_ssp(path), path, overrides, algorithm, step_s, stop_time_s)
    return load_scenario(scenario, overrides=overrides, algorithm=algorithm, step_s=step_s,
                         stop_time_s=stop_time_s)


def prepare(scenario: str | Path | dict | Scenario, overrides: list[str] | dict | None = None,
            algorithm: str | None = None, step_s: float | None = None,
            stop_time_s: float | None = None) -> System:
    """Load a scenario and check it against its FMUs; raises ScenarioError."""
    return build_system(load(scenario, overrides, algorithm, step_s, stop_time_s))


def validate(scenario: str | Path | dict, overrides: list[str] | dict | None = None,
             algorithm: str | None = None, step_s: float | None = None) -> list[str]:
    """Check a scenario without running it. Returns the warnings (e.g. unconnected
    inputs); raises :class:`~orchestrator.errors.ScenarioError` on the first error."""
    return prepare(scenario, overrides, algorithm, step_s).warnings


def run(scenario: str | Path | dict, out_dir: str | Path | None = None,
        overrides: list[str] | dict | None = None, algorithm: str | None = None,
        step_s: float | None = None, stop_time_s: float | None = None,
        plots: bool = True, progress: bool = False, timing: bool = False,
        fmu_logging: bool = False, engine: str = "native", snapshot_at_s: float | None = None,
        snapshot_file: str | Path | None = None, from_snapshot: str | Path | None = None) -> Result:
    """Run a scenario (a built-in name such as ``"paper1"``, a path, or a dict).

    Everything is checked first: a bad scenario raises ScenarioError and writes
    nothing. With ``out_dir``, the table (CSV, Parquet), ``summary.json`` and the
    plots are written there. A run that stops early (FMU error, NaN) returns a Result
    with ``complete=False`` and its ``error``; the files are marked INCOMPLETE.
    ``overrides``: ``["motor_1.Rq=0.1128", ...]`` or ``{"motor_1.Rq": 0.1128}``.
    ``engine``: ``"native"`` (the compiled stepping kernel; a system it cannot step,
    such as one with a Model Exchange component, runs on Python) or ``"python"``
    (the reference loop); both give the same results bit for bit.
    ``snapshot_at_s`` and ``snapshot_file``: save the whole system at that time
    (:mod:`orchestrator.snapshot`); ``from_snapshot``: continue from a snapshot file,
    a fork when the scenario changes signals, tunable parameters or the stop time.
    """
    system = prepare(scenario, overrides, algorithm, step_s, stop_time_s)
    sc = system.scenario
    if (snapshot_at_s is None) != (snapshot_file is None):
        raise ScenarioError(sc.path, "--snapshot-at", "a snapshot needs both its time and its file")
    if snapshot_at_s is not None:
        snapshot_step(system, snapshot_at_s, "--snapshot-at")
    restore = None
    if from_snapshot is not None:
        snapshot = read_snapshot(from_snapshot)
        restore = (snapshot, check_snapshot_fits(snapshot, system, build_layout(system)))
    data = Master(system, logging_on=fmu_logging).run(progress=progress, timing=timing, engine=engine,
                                                      snapshot_at_s=snapshot_at_s,
                                                      snapshot_file=snapshot_file, restore=restore)
    df = build_dataframe(data)
    params = parameter_values(system)
    summary = run_summary(data, sc.name, sc.method, sc.step_s)
    summary.update(traction_kpis(df, params))
    summary["engine"] = data.engine
    if timing:
        summary["fmu_step_time_s"] = data.fmu_step_time_s
    result = Result(scenario=sc.name, data=df, summary=summary, complete=data.complete,
                    error=data.error, warnings=list(system.warnings), units=data.units)
    if out_dir is not None:
        result.out_dir = Path(out_dir)
        result.files = write_results(out_dir, df, summary, data.units)
        if plots and len(df) > 1:
            from .traction.figures import plot_all  # matplotlib only when drawing
            result.files += plot_all(df, Path(out_dir), sc, summary, params)
        result.files += write_run_report(out_dir, system, result)
    return result


def export_ssp(scenario, out_path: str | Path, overrides: list[str] | dict | None = None,
               algorithm: str | None = None, step_s: float | None = None,
               stop_time_s: float | None = None, unconnected_inputs: bool = False) -> Path:
    """Write the scenario (a built-in name, a path, a dict or a loaded Scenario) as a
    System Structure Package. The scenario is checked against its FMUs first (a bad
    scenario raises ScenarioError and writes nothing). ``overrides``, ``algorithm``,
    ``step_s`` and ``stop_time_s`` are applied as for a run. Unconnected inputs get no
    connector unless ``unconnected_inputs`` (see :func:`orchestrator.ssp.writer.build_ssd`).
    Returns the .ssp path."""
    system = prepare(scenario, overrides, algorithm, step_s, stop_time_s)
    return write_ssp(system, out_path, unconnected_inputs)
