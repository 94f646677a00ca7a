"""What a system is made of: components (one FMU each, its model description read and
checked to be drivable by this master), the connections between their variables, and
the signals feeding their inputs; :func:`find_variable` resolves a scenario's
``instance.variable`` reference among the components."""
from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import fmpy
from fmpy.model_description import ModelDescription, read_model_description

from .errors import ScenarioError
from .modeldesc import Variable, binary_problem, feedthrough, fmi_version, has_binary, read_variables
from .scenario import ComponentSpec, SignalSpec, VarRef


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



def read_model(spec: ComponentSpec, file: Path) -> ModelDescription:
    """The model description of a component's FMU file, checked to be FMI 2.0 or 3.0."""
    jp = f"$.components.{spec.name}.fmu"
    try:
        version = fmi_version(spec.fmu_path)
    except (zipfile.BadZipFile, KeyError, ElementTree.ParseError, OSError) as e:
        raise ScenarioError(file, jp, f"{spec.fmu_path} is not a readable FMU: {e}") from None
    if not (version.startswith("2.") or version.startswith("3.")):
        raise ScenarioError(file, jp, f"{spec.fmu_path.name} is FMI {version}; the master drives FMI 2.0 and 3.0 FMUs only")
    try:
        return read_model_description(str(spec.fmu_path), validate=False)
    except Exception as e:  # fmpy raises plain Exceptions for broken descriptions
        raise ScenarioError(file, jp, f"{spec.fmu_path} is not a readable FMU: {e}") from None


def read_component(spec: ComponentSpec, file: Path, models: dict[str, ModelDescription] | None = None) -> Component:
    """Model description of one component, checked to be drivable by this master.
    ``models``: the descriptions read so far, by FMU file, so that components of one
    FMU (the motor groups) read it once; the description is not changed by anyone."""
    jp = f"$.components.{spec.name}.fmu"
    models = {} if models is None else models
    key = str(spec.fmu_path)
    if key not in models:
        models[key] = read_model(spec, file)
    md = models[key]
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


def find_variable(components: dict[str, Component], ref: VarRef, file: Path, jp: str) -> Variable:
    """The variable ``ref`` names; ScenarioError at ``jp`` when its component or the
    variable does not exist."""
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
