"""A co-simulation master written out by hand for the tests: the FMUs driven directly
through fmpy's FMU2Slave in one plain loop, independent of the orchestrator's exchange
buffers, schedules and engines. It does what docs/design.md and orchestrator/stepping.py
say the master does, in the most literal form:

* parameters set after instantiation, then initialization mode with the connections
  resolved by sweeps in stepping order until the exchanged values stop changing, then
  one more exchange after initialization;
* Gauss-Seidel: at base step k the components due step one after the other in the
  given order, each from the outputs just published by those before it; Jacobi: all
  due components step from the values at t_k, then all publish;
* a component with step multiple m steps at k = 0, m, 2m, ... over m base steps (the
  last one ends at the stop time), its inputs set only then and held in between; its
  outputs are published as soon as it has stepped.

Only constant signals (what the tests' systems use).
"""
from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from orchestrator.fmus import fmu_path


@dataclass
class ReferenceComponent:
    model_identifier: str
    parameters: dict = field(default_factory=dict)
    step_multiple: int = 1


@dataclass
class ReferenceRun:
    """Outputs after each base step (row k is time k h), and, per component, the
    (k, inputs) it was given before each of its steps."""

    columns: dict[str, np.ndarray]
    inputs_set: dict[str, list[tuple[int, dict[str, float]]]]


class _Unit:
    """One FMU instance with its variables by name."""

    def __init__(self, name: str, spec: ReferenceComponent, unzip_root: str):
        path = fmu_path(spec.model_identifier)
        self.name, self.spec = name, spec
        self.md = read_model_description(path)
        unzip_dir = extract(path, unzipdir=f"{unzip_root}/{name}")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()

    def set(self, name: str, value) -> None:
        var = self.vars[name]
        if var.type == "Real":
            self.fmu.setReal([var.valueReference], [float(value)])
        elif var.type == "Boolean":
            self.fmu.setBoolean([var.valueReference], [bool(value)])
        else:
            self.fmu.setInteger([var.valueReference], [int(value)])

    def get(self, name: str):
        var = self.vars[name]
        if var.type == "Real":
            return self.fmu.getReal([var.valueReference])[0]
        if var.type == "Boolean":
            return float(self.fmu.getBoolean([var.valueReference])[0])
        return self.fmu.getInteger([var.valueReference])[0]

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output"]


def run_reference(components: dict[str, ReferenceComponent], connections: list[str],
                  constants: dict[str, float], order: list[str], method: str, step_s: float,
                  n_steps: int, init_sweeps: int = 20) -> ReferenceRun:
    """Run the system for n_steps base steps of step_s from t = 0 and return every
    output after every base step. ``connections``: "a.y -> b.u"; ``constants``:
    {"b.u": value} inputs held constant (the scenario's constant signals)."""
    links = []  # (source component, source var, target component, target var)
    for line in connections:
        source, target = (s.strip() for s in line.split("->"))
        (a, y), (b, u) = source.split(".", 1), target.split(".", 1)
        links.append((a, y, b, u))
    unzip_root = tempfile.mkdtemp(prefix="reference_loop_")
    units = {name: _Unit(name, spec, unzip_root) for name, spec in components.items()}
    try:
        published: dict[tuple[str, str], float] = {}

        def inputs_of(name: str) -> dict[str, float]:
            values = {u: published[(a, y)] for a, y, b, u in links if b == name}
            values.update({ref.split(".", 1)[1]: v for ref, v in constants.items() if ref.split(".", 1)[0] == name})
            return values

        def set_inputs(name: str) -> dict[str, float]:
            values = inputs_of(name)
            for var, value in values.items():
                units[name].set(var, value)
            return values

        def publish(name: str) -> None:
            for out in units[name].outputs():
                published[(name, out)] = units[name].get(out)

        for name, unit in units.items():
            unit.fmu.setupExperiment(startTime=0.0, stopTime=n_steps * step_s)
            for var, value in unit.spec.parameters.items():
                unit.set(var, value)
        for unit in units.values():
            unit.fmu.enterInitializationMode()
        for name in order:  # outputs before any input is set: the start values
            publish(name)
        previous = None
        for _ in range(init_sweeps):
            for name in order:
                set_inputs(name)
                publish(name)
            if published == previous:
                break
            previous = dict(published)
        for name in order:
            units[name].fmu.exitInitializationMode()
        for name in order:
            set_inputs(name)
            publish(name)

        rows = {f"{n}.{o}": np.zeros(n_steps + 1) for n in order for o in units[n].outputs()}

        def store(row: int) -> None:
            for (n, o), value in published.items():
                rows[f"{n}.{o}"][row] = value

        store(0)
        inputs_set = {name: [] for name in order}
        for k in range(n_steps):
            t = k * step_s
            due = [n for n in order if k % components[n].step_multiple == 0]
            for name in due:
                m = components[name].step_multiple
                h = m * step_s if k + m <= n_steps else (n_steps - k) * step_s
                inputs_set[name].append((k, set_inputs(name)))
                units[name].fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                if method == "gauss-seidel":
                    publish(name)
            if method == "jacobi":
                for name in due:
                    publish(name)
            store(k + 1)
        return ReferenceRun(rows, inputs_set)
    finally:
        for unit in units.values():
            unit.fmu.freeInstance()
        shutil.rmtree(unzip_root, ignore_errors=True)
