"""The Python API: ``validate`` a scenario, ``run`` it. The CLI is a thin layer over this.

>>> from orchestrator import run
>>> result = run("paper2", out_dir="results/paper2")      # doctest: +SKIP
>>> result.data["vehicle.slip"].tail()                    # doctest: +SKIP
"""
from __future__ import annotations

import logging
from pathlib import Path

from .master import Master
from .results import Result, build_dataframe, compute_summary, write_results
from .scenario import Scenario, load_scenario
from .system import System, build_system, parameter_values

log = logging.getLogger(__name__)


def prepare(scenario: str | Path | dict | Scenario, overrides: list[str] | dict | None = None,
            algorithm: str | None = None, step_s: float | None = None,
            stop_time_s: float | None = None) -> System:
    """Load a scenario and check it against its FMUs; raises ScenarioError."""
    if isinstance(scenario, Scenario):
        sc = scenario
    else:
        sc = load_scenario(scenario, overrides=overrides, algorithm=algorithm, step_s=step_s,
                           stop_time_s=stop_time_s)
    return build_system(sc)


def validate(scenario: str | Path | dict, overrides: list[str] | dict | None = None,
             algorithm: str | None = None, step_s: float | None = None) -> list[str]:
    """Check a scenario without running it. Returns the warnings (e.g. unconnected
    inputs); raises :class:`~orchestrator.scenario.ScenarioError` on the first error."""
    return prepare(scenario, overrides, algorithm, step_s).warnings


def run(scenario: str | Path | dict, out_dir: str | Path | None = None,
        overrides: list[str] | dict | None = None, algorithm: str | None = None,
        step_s: float | None = None, stop_time_s: float | None = None,
        plots: bool = True, progress: bool = False, timing: bool = False,
        fmu_logging: bool = False, engine: str = "native") -> Result:
    """Run a scenario (a built-in name such as ``"paper1"``, a path, or a dict).

    Everything is checked first: a bad scenario raises ScenarioError and writes
    nothing. With ``out_dir``, the table (CSV, Parquet), ``summary.json`` and the
    plots are written there. A run that stops early (FMU error, NaN) returns a Result
    with ``complete=False`` and its ``error``; the files are marked INCOMPLETE.
    ``overrides``: ``["motor_1.Rq=0.1128", ...]`` or ``{"motor_1.Rq": 0.1128}``.
    ``engine``: ``"native"`` (the compiled stepping kernel; a system it cannot step,
    such as one with a Model Exchange component, runs on Python) or ``"python"``
    (the reference loop); both give the same results bit for bit.
    """
    system = prepare(scenario, overrides, algorithm, step_s, stop_time_s)
    sc = system.scenario
    master = Master(system, logging_on=fmu_logging)
    data = master.run(progress=progress, timing=timing, engine=engine)
    df = build_dataframe(data)
    params = parameter_values(system)
    summary = compute_summary(df, data, sc.name, sc.method, sc.step_s, params)
    summary["engine"] = data.engine
    if timing:
        summary["fmu_step_time_s"] = data.fmu_step_time_s
    result = Result(scenario=sc.name, data=df, summary=summary, complete=data.complete,
                    error=data.error, warnings=list(system.warnings), units=data.units)
    if out_dir is not None:
        result.out_dir = Path(out_dir)
        result.files = write_results(out_dir, df, summary, data.units)
        if plots and len(df) > 1:
            from .plots import plot_all
            result.files += plot_all(df, Path(out_dir), sc, summary, params)
    return result
