"""One FMU loaded for the FMU-level tests (extracted once, variables by name), and its
Co-Simulation instance started at an operating point of tools/agreement/exercises.py."""
from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave

from tools.agreement.exercises import Exercise


class Loaded:
    """An FMU extracted once, with name -> variable lookup."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.dir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="fmu-"))
        self.vars = {v.name: v for v in self.md.modelVariables}

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def slave(self, name: str = "inst") -> FMU2Slave:
        return FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                         modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

    def model(self, name: str = "inst") -> FMU2Model:
        return FMU2Model(guid=self.md.guid, unzipDirectory=self.dir,
                         modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName=name)

    def set_values(self, fmu, values: dict) -> None:
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                fmu.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                fmu.setInteger([v.valueReference], [int(value)])
            else:
                fmu.setBoolean([v.valueReference], [bool(value)])

    def cleanup(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


def start_cs(fmu: Loaded, ex: Exercise, name: str = "inst") -> FMU2Slave:
    """Instantiate and initialize a Co-Simulation instance at the exercise's point."""
    s = fmu.slave(name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    fmu.set_values(s, ex.start_values)
    fmu.set_values(s, ex.inputs)
    s.exitInitializationMode()
    return s


def raw(fmu_instance, fname: str):
    """The raw ctypes function of an fmpy instance (for NULL-argument misuse tests)."""
    return getattr(fmu_instance.dll, fname)


NULL = ctypes.c_void_p(None)
