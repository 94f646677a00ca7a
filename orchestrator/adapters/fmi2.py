"""What FMI 2.0 Co-Simulation and Model Exchange do alike beyond the shared adapter
(:mod:`.fmi`): instantiation with fmpy's callbacks, and the experiment given to
``fmi2SetupExperiment`` before the parameters are set."""
from __future__ import annotations

from fmpy import fmi2

from .fmi import FMI2, FmiInstance


class Fmi2Instance(FmiInstance):
    """One FMI 2.0 instance; subclasses add how it advances in time (:meth:`make_do_step`)."""

    version = FMI2
    fmpy_class = fmi2.FMU2Slave
    instantiate_call = "fmi2Instantiate"

    def instantiate(self, logging_on: bool) -> None:
        self.fmu.instantiate(callbacks=self.logs.callbacks, loggingOn=logging_on)

    def setup(self, t0: float, t1: float) -> None:
        self.check(self.f["fmi2SetupExperiment"](self.c, 0, 0.0, t0, 1, t1), "fmi2SetupExperiment", t0)
        super().setup(t0, t1)

    def enter_initialization(self, t: float) -> None:
        self.check(self.f["fmi2EnterInitializationMode"](self.c), "fmi2EnterInitializationMode", t)
