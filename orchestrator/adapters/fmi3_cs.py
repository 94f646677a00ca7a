"""FMI 3.0 Co-Simulation: Float64, Int32 and Boolean exchanged; ``fmi3DoStep``.

What differs from FMI 2.0 beyond names and types (:data:`.fmi.FMI3`): the experiment
(start and stop time) goes to ``fmi3EnterInitializationMode``, log messages come
through one callback without the instance name, and ``fmi3DoStep`` reports through
output arguments, one of them the FMU's request to terminate.
"""
from __future__ import annotations

from ctypes import byref, c_bool, c_double

from fmpy import fmi3

from .fmi import FMI3, FmiCoSimulation


class Fmi3CoSimulation(FmiCoSimulation):
    """An FMI 3.0 Co-Simulation instance."""

    version = FMI3
    fmpy_class = fmi3.FMU3Slave
    instantiate_call = "fmi3InstantiateCoSimulation"

    def instantiate(self, logging_on: bool) -> None:
        logs, name = self.logs, self.name.encode()

        def log_message(env, status, category, message):
            logs.log_message(env, name, status, category, message)
        self.fmu.instantiate(loggingOn=logging_on, logMessage=log_message)

    def setup(self, t0: float, t1: float) -> None:
        self._stop_s = t1
        super().setup(t0, t1)

    def enter_initialization(self, t: float) -> None:
        status = self.f["fmi3EnterInitializationMode"](self.c, False, 0.0, t, True, self._stop_s)
        self.check(status, "fmi3EnterInitializationMode", t)

    def do_step_outputs(self) -> tuple[tuple, c_bool]:
        """eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime;
        the second is the request to terminate."""
        event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double()
        return (byref(event), byref(terminate), byref(early), byref(last)), terminate
