"""The system to simulate, built and checked before anything runs: :func:`build_system`
reads every FMU's modelDescription.xml (:mod:`.components`: FMI version and a usable
interface), checks the scenario against them (:mod:`.checks`: unknown variables,
parameters vs start values, output->input direction, inputs fed twice, type and unit
agreement) and the size of the run (:mod:`.runsize`: a recording that fits in memory),
and orders the components for Gauss-Seidel stepping (:mod:`.ordering`). Each problem
raises :class:`~orchestrator.errors.ScenarioError` naming the file, the JSON path and
what is wrong. Unconnected inputs, algebraic loops and a long run are warnings.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

from .checks import checked_feeds, collect_settings, range_problem, recorded_variables
from .components import Component, Connection, SignalFeed, read_component
from .modeldesc import Variable
from .ordering import algebraic_loops, gauss_seidel_order, loop_warnings, stepping_order
from .runsize import SECONDS_PER_COMPONENT_STEP, SECONDS_PER_SOLVER_STEP, check_run_size
from .scenario import Scenario

log = logging.getLogger(__name__)

#: besides the System and its building: the names of the modules it is built with that
#: the rest of the package and the tests import from here
__all__ = ["System", "build_system", "parameter_values", "Component", "Connection", "SignalFeed",
           "gauss_seidel_order", "algebraic_loops", "range_problem",
           "SECONDS_PER_COMPONENT_STEP", "SECONDS_PER_SOLVER_STEP"]


@dataclass
class System:
    scenario: Scenario
    components: dict[str, Component]
    connections: list[Connection]
    signals: list[SignalFeed]
    order: list[str]  # Gauss-Seidel order (also the initialization sweep order)
    record: list[Variable]
    warnings: list[str] = field(default_factory=list)
    #: a rough wall time of the run on this machine class [s] (see runsize.run_size)
    expected_wall_s: float = 0.0

    def feeder_of(self, target: Variable) -> Connection | SignalFeed | None:
        for c in self.connections:
            if c.target is target:
                return c
        for s in self.signals:
            if any(t is target for t in s.targets):
                return s
        return None


def build_system(sc: Scenario) -> System:
    """Read the FMUs and check the scenario against them (no FMU is instantiated)."""
    file = sc.path
    models: dict = {}  # each FMU file's description, read once
    components = {name: read_component(spec, file, models) for name, spec in sc.components.items()}
    for comp in components.values():
        collect_settings(comp, file)
    connections, signals, unconnected = checked_feeds(sc, components)
    record = recorded_variables(sc, components, file)
    expected_wall_s, size_warnings = check_run_size(sc, components, len(record))
    order = stepping_order(sc, components, connections)
    warnings = loop_warnings(components, connections) + size_warnings
    if unconnected:
        warnings.append("unconnected inputs (they keep their start values): " + ", ".join(unconnected))
    for w in warnings:
        log.warning("%s: %s", file, w)
    return System(sc, components, connections, signals, order, record, warnings, expected_wall_s)


def parameter_values(system: System) -> dict[str, float]:
    """'instance.parameter' -> the value the run uses (scenario setting or FMU start)."""
    out: dict[str, float] = {}
    for comp in system.components.values():
        for v in comp.variables.values():
            if v.causality == "parameter" and v.start is not None:
                try:
                    out[v.ref] = float({"true": 1, "false": 0}.get(str(v.start).lower(), v.start))
                except ValueError:
                    pass
        for v, value in comp.settings:
            if isinstance(value, (int, float, bool)):
                out[v.ref] = float(value)
    return out
