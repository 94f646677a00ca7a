"""The system to simulate: components (FMUs), connections, signal feeds, checked.

:func:`build_system` reads every FMU's modelDescription.xml and checks the scenario
against it before anything runs: FMI version and usable interface, unknown variables,
parameters vs start values, output->input direction, inputs fed twice, type and unit
agreement. Each problem raises :class:`~orchestrator.errors.ScenarioError` naming the
file, the JSON path and what is wrong. Unconnected inputs are a warning.

It also derives the Gauss-Seidel stepping order from the connection graph, respecting
direct feedthrough (ModelStructure/Outputs dependencies).
"""
from __future__ import annotations

import logging
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import fmpy
from fmpy.model_description import ModelDescription, read_model_description

from .errors import ScenarioError
from .modeldesc import (EXCHANGEABLE_KINDS, INTEGER_RANGES, Variable, binary_problem, feedthrough, fmi_version,
                        has_binary, read_variables)
from .scenario import ComponentSpec, Scenario, SignalSpec, VarRef

log = logging.getLogger(__name__)


@dataclass
class Component:
    name: str
    spec: ComponentSpec
    md: ModelDescription
    fmi_major: int
    interface: str  # "cs" or "me"
    variables: dict[str, Variable]
    #: output name -> names of the inputs it depends on directly (feedthrough)
    feedthrough: dict[str, set[str]]
    #: (variable, value) set before initialization, parameters and start values
    settings: list[tuple[Variable, Any]] = field(default_factory=list)
    #: variable name -> where its setting comes from (JSON path, or the --set option)
    setting_paths: dict[str, str] = field(default_factory=dict)

    @property
    def step_multiple(self) -> int:
        return self.spec.step_multiple

    def outputs(self, kind: str | None = None) -> list[Variable]:
        return [v for v in self.variables.values()
                if v.causality == "output" and (kind is None or v.kind == kind)]

    def inputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "input"]


@dataclass
class Connection:
    source: Variable
    target: Variable


@dataclass
class SignalFeed:
    spec: SignalSpec
    targets: list[Variable]
    kind: str  # kind of the targets
    position: Variable | None = None  # track tables: the position output


@dataclass
class System:
    scenario: Scenario
    components: dict[str, Component]
    connections: list[Connection]
    signals: list[SignalFeed]
    order: list[str]  # Gauss-Seidel order (also the initialization sweep order)
    record: list[Variable]
    warnings: list[str] = field(default_factory=list)
    #: a rough wall time of the run on this machine class [s] (see run_size)
    expected_wall_s: float = 0.0

    def feeder_of(self, target: Variable) -> Connection | SignalFeed | None:
        for c in self.connections:
            if c.target is target:
                return c
        for s in self.signals:
            if any(t is target for t in s.targets):
                return s
        return None


# ---------------------------------------------------------------------------------
# reading one FMU


def read_component(spec: ComponentSpec, file: Path) -> Component:
    """Model description of one component, checked to be drivable by this master."""
    jp = f"$.components.{spec.name}.fmu"
    try:
        version = fmi_version(spec.fmu_path)
    except (zipfile.BadZipFile, KeyError, ElementTree.ParseError, OSError) as e:
        raise ScenarioError(file, jp, f"{spec.fmu_path} is not a readable FMU: {e}") from None
    if not (version.startswith("2.") or version.startswith("3.")):
        raise ScenarioError(file, jp, f"{spec.fmu_path.name} is FMI {version}; the master drives FMI 2.0 and 3.0 FMUs only")
    try:
        md = read_model_description(str(spec.fmu_path), validate=False)
    except Exception as e:  # fmpy raises plain Exceptions for broken descriptions
        raise ScenarioError(file, jp, f"{spec.fmu_path} is not a readable FMU: {e}") from None
    wanted = spec.interface
    offers = [i for i, x in (("cs", md.coSimulation), ("me", md.modelExchange)) if x is not None]
    if wanted == "co-simulation":
        candidates = ["cs"]
    elif wanted == "model-exchange":
        candidates = ["me"]
    else:
        candidates = ["cs", "me"]
    interface = None
    for c in candidates:
        if c not in offers:
            continue
        mi = (md.coSimulation if c == "cs" else md.modelExchange).modelIdentifier
        if has_binary(spec.fmu_path, md, mi):
            interface = c
            break
    if interface is None:
        names = {"cs": "Co-Simulation", "me": "Model Exchange"}
        offered = ", ".join(names[o] for o in offers) or "no interface"
        raise ScenarioError(
            file, jp,
            f"{spec.fmu_path.name} has no interface the master can drive here "
            f"(asked for {wanted}; it offers {offered}; a binary for {fmpy.platform} is needed)",
        )
    if md.fmiMajorVersion == 3 and interface == "me":
        raise ScenarioError(file, jp, f"{spec.fmu_path.name}: FMI 3.0 Model Exchange is not supported; use its Co-Simulation interface")
    model_identifier = (md.coSimulation if interface == "cs" else md.modelExchange).modelIdentifier
    problem = binary_problem(spec.fmu_path, md, model_identifier)
    if problem:
        raise ScenarioError(file, jp, f"{spec.fmu_path.name} cannot be loaded: {problem}")
    variables = read_variables(md, spec.name)
    return Component(spec.name, spec, md, md.fmiMajorVersion, interface, variables, feedthrough(md))


# ---------------------------------------------------------------------------------
# checks


def _lookup(components: dict[str, Component], ref: VarRef, file: Path, jp: str) -> Variable:
    comp = components.get(ref.instance)
    if comp is None:
        raise ScenarioError(file, jp, f"unknown component {ref.instance!r}; components are " + ", ".join(components))
    var = comp.variables.get(ref.variable)
    if var is None:
        raise ScenarioError(
            file, jp,
            f"{comp.spec.fmu_path.name} ({ref.instance}) has no variable {ref.variable!r}",
        )
    return var


def _check_value_type(var: Variable, value: Any, file: Path, jp: str) -> Any:
    ok = {
        "real": isinstance(value, (int, float)) and not isinstance(value, bool),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "boolean": isinstance(value, bool),
        "string": isinstance(value, str),
    }.get(var.kind, False)
    if not ok:
        raise ScenarioError(file, jp, f"type mismatch: {var.ref} is {var.fmi_type}, got {value!r} ({type(value).__name__})")
    value = float(value) if var.kind == "real" else value
    check_in_range(var, value, file, jp)
    return value


def range_problem(var: Variable, value: Any) -> str | None:
    """Why value is outside what var declares (integer type range, enumeration items,
    min and max), or None when it is inside."""
    if var.kind == "integer":
        low, high = INTEGER_RANGES.get(var.fmi_type, (-2**31, 2**31 - 1))
        if not low <= value <= high:
            return f"{value} does not fit {var.ref} ({var.fmi_type}, {low} to {high})"
        if var.enumeration is not None and value not in var.enumeration:
            return f"{value} is not one of the values {var.ref} declares (" + ", ".join(map(str, var.enumeration)) + ")"
    if var.kind in ("real", "integer"):
        unit = f" {var.unit}" if var.unit and var.unit != "1" else ""  # "1": dimensionless
        if var.minimum is not None and value < var.minimum:
            return f"{value:g} is below the minimum {var.minimum:g}{unit} that {var.ref} declares"
        if var.maximum is not None and value > var.maximum:
            return f"{value:g} is above the maximum {var.maximum:g}{unit} that {var.ref} declares"
    return None


def check_in_range(var: Variable, value: Any, file: Path, jp: str) -> None:
    """Raise ScenarioError when value is outside what var declares (see range_problem)."""
    problem = range_problem(var, value)
    if problem:
        raise ScenarioError(file, jp, problem)


def _settable_as(var: Variable) -> str | None:
    """'parameter', 'start value', or None when the variable cannot be set before init."""
    if var.variability == "constant":
        return None
    if var.causality in ("parameter", "structuralParameter"):
        return "parameter"
    if var.causality == "input":
        return "start value"
    if var.causality in ("output", "local") and var.initial in ("exact", "approx"):
        return "start value"
    return None


def _collect_settings(comp: Component, file: Path) -> None:
    spec = comp.spec
    base = f"$.components.{spec.name}"
    entries = [(n, v, f"{base}.parameters.{n}", "parameter") for n, v in spec.parameters.items()]
    entries += [(n, v, f"{base}.start_values.{n}", "start value") for n, v in spec.start_values.items()]
    entries += [(n, v, f"--set {spec.name}.{n}", None) for n, v in spec.overrides.items()]
    settings: dict[str, tuple[Variable, Any]] = {}
    for name, value, jp, asked in entries:
        var = comp.variables.get(name)
        if var is None:
            raise ScenarioError(file, jp, f"{spec.fmu_path.name} ({spec.name}) has no variable {name!r}")
        can = _settable_as(var)
        if can is None:
            # a state output calculated from a start parameter (docs/design.md, decision 16)
            hint = f"; set the parameter {name}_start instead" if f"{name}_start" in comp.variables else ""
            raise ScenarioError(file, jp, f"{var.ref} cannot be set (causality {var.causality}, "
                                          f"variability {var.variability}, initial {var.initial}){hint}")
        if asked is not None and asked != can:
            where = "parameters" if can == "parameter" else "start_values"
            raise ScenarioError(file, jp, f"{var.ref} is not a {asked} (causality {var.causality}); put it under {where}")
        settings[name] = (var, _check_value_type(var, value, file, jp))
        comp.setting_paths[name] = jp
    comp.settings = list(settings.values())


def _check_connection(src: Variable, dst: Variable, file: Path, jp: str) -> None:
    text = f"{src.ref} -> {dst.ref}"
    if src.causality == "input" and dst.causality == "input":
        raise ScenarioError(file, jp, f"{text} connects two inputs; the left side must be an output")
    if src.causality == "output" and dst.causality == "output":
        raise ScenarioError(file, jp, f"{text} connects two outputs; the right side must be an input")
    if src.causality != "output":
        raise ScenarioError(file, jp, f"{text}: {src.ref} is not an output (causality {src.causality})")
    if dst.causality != "input":
        raise ScenarioError(file, jp, f"{text}: {dst.ref} is not an input (causality {dst.causality})")
    if src.kind not in EXCHANGEABLE_KINDS:
        raise ScenarioError(file, jp, f"{text}: {src.fmi_type} variables cannot be exchanged")
    if src.kind != dst.kind:
        raise ScenarioError(file, jp, f"type mismatch: {src.ref} is {src.fmi_type}, {dst.ref} is {dst.fmi_type}")
    if src.unit and dst.unit and src.unit != dst.unit:
        raise ScenarioError(file, jp, f"unit mismatch: {src.ref} is in {src.unit!r}, {dst.ref} in {dst.unit!r}")


def _check_signal(sig: SignalSpec, components: dict[str, Component], file: Path) -> SignalFeed:
    targets = []
    for i, ref in enumerate(sig.targets):
        jp = f"{sig.json_path}.to[{i}]"
        var = _lookup(components, ref, file, jp)
        if var.causality != "input":
            raise ScenarioError(file, jp, f"signal {sig.name} feeds {var.ref}, which is not an input (causality {var.causality})")
        if var.kind not in EXCHANGEABLE_KINDS:
            raise ScenarioError(file, jp, f"signal {sig.name}: {var.fmi_type} inputs cannot be fed")
        if sig.unit and var.unit and sig.unit != var.unit:
            raise ScenarioError(file, jp, f"unit mismatch: signal {sig.name} is in {sig.unit!r}, {var.ref} in {var.unit!r}")
        targets.append(var)
    kinds = {t.kind for t in targets}
    if len(kinds) > 1:
        raise ScenarioError(file, f"{sig.json_path}.to", f"type mismatch: signal {sig.name} feeds inputs of different types ({', '.join(sorted(kinds))})")
    kind = kinds.pop()
    if kind in ("integer", "boolean"):
        values = [sig.value] if sig.kind == "constant" else sig.values
        for j, v in enumerate(values):
            ok = (isinstance(v, bool) or v in (0, 1)) if kind == "boolean" else (
                isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())
            if not ok:
                key = "value" if sig.kind == "constant" else f"values[{j}]"
                raise ScenarioError(file, f"{sig.json_path}.{key}",
                                    f"type mismatch: signal {sig.name} feeds {kind} input(s) and {v!r} is not a whole number")
        if sig.kind != "constant" and sig.interpolation != "step":
            raise ScenarioError(file, f"{sig.json_path}.interpolation",
                                f"signal {sig.name} feeds {kind} input(s): interpolation must be 'step'")
    elif sig.kind == "constant" and isinstance(sig.value, bool):
        raise ScenarioError(file, f"{sig.json_path}.value", f"type mismatch: signal {sig.name} feeds Real input(s) and {sig.value!r} is a Boolean")
    values = [sig.value] if sig.kind == "constant" else sig.values
    for j, v in enumerate(values):
        key = "value" if sig.kind == "constant" else f"values[{j}]"
        for target in targets:
            number = int(v) if kind == "integer" else v
            check_in_range(target, number, file, f"{sig.json_path}.{key}")
    feed = SignalFeed(sig, targets, kind)
    if sig.kind == "track_table":
        jp = f"{sig.json_path}.position"
        pos = _lookup(components, sig.position, file, jp)
        if pos.causality != "output" or pos.kind != "real":
            raise ScenarioError(file, jp, f"track position {pos.ref} must be a Real output (it is {pos.fmi_type}, causality {pos.causality})")
        if pos.unit and pos.unit != "m":
            raise ScenarioError(file, jp, f"unit mismatch: track position {pos.ref} is in {pos.unit!r}, expected 'm'")
        feed.position = pos
    return feed


def _recorded_variables(sc: Scenario, components: dict[str, Component], file: Path) -> list[Variable]:
    if sc.record == "outputs":
        out = []
        for comp in components.values():
            out += [v for v in comp.outputs() if v.kind in EXCHANGEABLE_KINDS]
            out += [v for v in comp.inputs() if v.kind in EXCHANGEABLE_KINDS]
        return out
    out = []
    for i, ref in enumerate(sc.record):
        var = _lookup(components, ref, file, f"$.recording.variables[{i}]")
        if var.kind not in EXCHANGEABLE_KINDS:
            raise ScenarioError(file, f"$.recording.variables[{i}]", f"{var.ref} is {var.fmi_type}; only Real, Integer and Boolean variables are recorded")
        if var not in out:
            out.append(var)
    return out


# ---------------------------------------------------------------------------------
# size of the run

#: Master cost of one component's communication step (set inputs, doStep, get
#: outputs through ctypes) and cost of one ode5 sub-step inside our FMUs, fitted to
#: runs of paper1 and paper2 (solver_step 0.25 ms and 10 us) on the shared 2-core
#: development machine: an estimate for the warning, not a promise.
SECONDS_PER_COMPONENT_STEP = 15e-6
SECONDS_PER_SOLVER_STEP = 1.5e-6
#: Warn above this expected wall time [s].
SLOW_RUN_WARNING_S = 60.0
#: The recording buffers may take at most this share of the physical memory
#: (building the table and writing CSV need about as much again).
MEMORY_SHARE = 0.4


def physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not on this platform
        return None


def _solver_step(comp: Component) -> float | None:
    """The component's internal fixed step: its 'solver_step' setting or start value."""
    for var, value in comp.settings:
        if var.name == "solver_step":
            return float(value)
    var = comp.variables.get("solver_step")
    if var is not None and var.kind == "real" and var.start is not None:
        return float(var.start)
    return None


def run_size(sc: Scenario, components: dict[str, Component], n_recorded: int) -> tuple[int, int, int, float]:
    """(base steps, FMU solver sub-steps, recorded rows, bytes of the recording) of a run."""
    n_steps = sc.n_steps
    sub_steps = 0
    for comp in components.values():
        solver_step = _solver_step(comp) if comp.interface == "cs" else comp.spec.solver_step_s
        if solver_step and solver_step > 0:
            h = comp.step_multiple * sc.step_s
            sub_steps += math.ceil(h / solver_step - 1e-9) * (n_steps // comp.step_multiple)
    n_rows = n_steps // sc.decimation + 2
    return n_steps, sub_steps, n_rows, float(n_rows) * (n_recorded + 1) * 8


def _check_run_size(sc: Scenario, components: dict[str, Component], n_recorded: int) -> tuple[float, list[str]]:
    """Refuse a recording that cannot fit in memory; warn about a run that takes long.
    Returns (expected wall time [s], warnings)."""
    n_steps, sub_steps, n_rows, n_bytes = run_size(sc, components, n_recorded)
    memory = physical_memory_bytes()
    if memory and n_bytes > MEMORY_SHARE * memory:
        raise ScenarioError(sc.path, "$.recording.interval_s",
                            f"recording {n_rows:.3g} rows of {n_recorded} variables needs {n_bytes / 2**30:.3g} GiB; "
                            f"this machine has {memory / 2**30:.3g} GiB: record on a longer interval (interval_s), "
                            "fewer variables, or a shorter run")
    expected = (n_steps * len(components) * SECONDS_PER_COMPONENT_STEP + sub_steps * SECONDS_PER_SOLVER_STEP)
    warnings = []
    if expected > SLOW_RUN_WARNING_S:
        warnings.append(f"a long run: {n_steps:.3g} communication steps of {sc.step_s:g} s and {sub_steps:.3g} FMU "
                        f"solver sub-steps, expected to take about {_duration(expected)}")
    return expected, warnings


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if seconds >= 2 * size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


# ---------------------------------------------------------------------------------
# ordering


def gauss_seidel_order(names: list[str], edges: list[tuple[str, str, bool]]) -> tuple[list[str], list[str]]:
    """Stepping order of components from the connection graph.

    ``edges`` are ``(source, target, feedthrough)``: ``feedthrough`` is True when the
    target input feeds one of the target's outputs directly, so the source must be
    stepped before the target. Edges without feedthrough are followed where the
    graph allows (a cycle of them is broken where the fewest predecessors are still
    waiting, ties in declaration order). A cycle of feedthrough edges is an
    algebraic loop: broken the same way, with a warning. Returns (order, warnings).
    """
    strong = {n: set() for n in names}
    weak = {n: set() for n in names}
    for s, t, ft in edges:
        if s == t:
            continue
        (strong if ft else weak)[t].add(s)
    order: list[str] = []
    broken: list[str] = []
    done: set[str] = set()
    while len(order) < len(names):
        pending = [n for n in names if n not in done]
        ready = [n for n in pending if strong[n] <= done]
        if not ready:
            n = min(pending, key=lambda n: (len(strong[n] - done), names.index(n)))
            broken.append(n)
            ready = [n]
        best = min(ready, key=lambda n: (len((weak[n] | strong[n]) - done), names.index(n)))
        order.append(best)
        done.add(best)
    warnings = []
    if broken:
        warnings.append(
            "algebraic loop through direct feedthrough (as the FMUs declare it: an output without "
            "'dependencies' depends on every input); Gauss-Seidel steps " + ", ".join(broken)
            + " with inputs from the previous step")
    return order, warnings


def _edges(components: dict[str, Component], connections: list[Connection]) -> list[tuple[str, str, bool]]:
    edges = []
    for c in connections:
        dst = components[c.target.component]
        ft = any(c.target.name in deps for deps in dst.feedthrough.values())
        edges.append((c.source.component, c.target.component, ft))
    return edges


def algebraic_loops(components: dict[str, Component], connections: list[Connection]) -> list[list[str]]:
    """Cycles of direct feedthrough at the level of variables: connection edges
    (output -> input) and each FMU's declared input -> output dependencies. A cycle is
    a real algebraic loop, which a fixed-step master can only break with a delay.
    Returns each loop once as a list of 'instance.variable' names."""
    graph: dict[str, set[str]] = {}
    for c in connections:
        graph.setdefault(c.source.ref, set()).add(c.target.ref)
    for comp in components.values():
        for out, ins in comp.feedthrough.items():
            for i in ins:
                graph.setdefault(f"{comp.name}.{i}", set()).add(f"{comp.name}.{out}")
    loops, seen_sets = [], set()
    state: dict[str, int] = {}   # 1 on the DFS stack, 2 done
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                cycle = stack[stack.index(m):]
                key = frozenset(cycle)
                if key not in seen_sets:
                    seen_sets.add(key)
                    loops.append(list(cycle))
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return loops


def _check_order(sc: Scenario, names: list[str]) -> list[str]:
    order = sc.order
    if sorted(order) != sorted(names):
        raise ScenarioError(sc.path, "$.algorithm.order",
                            f"order must list every component exactly once ({', '.join(names)}); got {', '.join(order)}")
    return list(order)


# ---------------------------------------------------------------------------------


def build_system(sc: Scenario) -> System:
    """Read the FMUs and check the scenario against them (no FMU is instantiated)."""
    file = sc.path
    components = {name: read_component(spec, file) for name, spec in sc.components.items()}
    for comp in components.values():
        _collect_settings(comp, file)
    fed: dict[str, str] = {}  # target ref -> json path of its feeder

    def mark_fed(var: Variable, jp: str) -> None:
        if var.ref in fed:
            raise ScenarioError(file, jp, f"input {var.ref} is fed twice (also by {fed[var.ref]})")
        fed[var.ref] = jp

    connections = []
    for cs in sc.connections:
        src = _lookup(components, cs.source, file, cs.json_path)
        dst = _lookup(components, cs.target, file, cs.json_path)
        _check_connection(src, dst, file, cs.json_path)
        mark_fed(dst, cs.json_path)
        connections.append(Connection(src, dst))
    signals = []
    for sig in sc.signals.values():
        feed = _check_signal(sig, components, file)
        for i, t in enumerate(feed.targets):
            mark_fed(t, f"{sig.json_path}.to[{i}]")
        signals.append(feed)
    record = _recorded_variables(sc, components, file)
    expected_wall_s, size_warnings = _check_run_size(sc, components, len(record))
    names = list(components)
    if sc.order:
        order = _check_order(sc, names)
    else:
        # the component-level order; whether a loop is real is decided per variable
        order, _ = gauss_seidel_order(names, _edges(components, connections))
    warnings = [
        "algebraic loop through direct feedthrough (" + " -> ".join(loop + loop[:1])
        + "): the master breaks it with a one-step delay"
        for loop in algebraic_loops(components, connections)]
    warnings += size_warnings
    unconnected = [v.ref for comp in components.values() for v in comp.inputs() if v.ref not in fed]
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
