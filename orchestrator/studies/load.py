"""Loading a study: its file checked on its own (spec.py), then against its base
scenario with the first run's values (validated like a scenario)."""
from __future__ import annotations

from pathlib import Path

from ..api import prepare, validate
from ..errors import ScenarioError
from ..exchange import build_layout
from ..snapshot import check_snapshot_fits, read_snapshot
from .runs import resolve_run
from .samples import design_points
from .spec import Study, read_study


def load_study(study: str | Path | dict, base_dir: str | Path | None = None) -> Study:
    """Load and check a study (built-in name, path, or dict; a dict's relative scenario
    path is relative to ``base_dir``, default the current folder); raises ScenarioError."""
    spec = read_study(study, base_dir)
    check_first_run(spec)
    return spec


def check_first_run(study: Study) -> None:
    """Validate the base scenario with each varied variable at its first value, so an
    unknown name or a wrong type stops the study before it starts (a value the FMU
    rejects is the run's error, a row of the table)."""
    first = design_points(study)[0]
    try:
        resolved = resolve_run(study, first)
        validate(resolved["scenario"], overrides=resolved["overrides"])
        if study.from_snapshot is not None:  # the runs may change what a fork may change only
            system = prepare(resolved["scenario"], overrides=resolved["overrides"])
            check_snapshot_fits(read_snapshot(study.from_snapshot), system, build_layout(system))
    except ScenarioError as e:
        timing = {"$.stop_time_s": "$.stop_time_s", "$.algorithm.step_s": "$.step_s"}
        blamed = next((q for q in study.quantities.values() if q.kind == "variable"
                       and f"{q.target.split('.', 1)[1]!r}" in e.problem), None)
        where = timing.get(e.json_path) or (blamed.json_path if blamed else "$.scenario")
        if study.from_snapshot is not None and e.file == str(study.from_snapshot):
            where = f"$.from_snapshot ({e.json_path})"
        raise ScenarioError(study.path, where, f"scenario {study.scenario!r}: {e.problem}") from None
