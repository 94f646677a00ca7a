"""The errors a user can meet, each naming what went wrong and where.

* :class:`ScenarioError`: the scenario cannot run (file, JSON path, problem); raised
  before anything is instantiated, so nothing is written.
* :class:`SimulationError`: the run stopped (component, variable or FMI call, simulation
  time, problem); the results recorded until then are kept and marked incomplete.
* :class:`FMULoadError`: an FMU could not be unpacked, loaded or instantiated (a
  SimulationError at the start time, naming the component).

* :class:`Interrupted`: SIGINT or SIGTERM asked the run to stop; the master ends it
  like a SimulationError (results kept, marked incomplete, with the time reached).

Anything else raised during a run is a bug of this package and propagates as one.
"""
from __future__ import annotations

from pathlib import Path


class ScenarioError(Exception):
    """A scenario that cannot run: names the file, the JSON path and the problem."""

    def __init__(self, file: str | Path, json_path: str, problem: str):
        self.file = str(file)
        self.json_path = json_path
        self.problem = problem
        super().__init__(f"{self.file}: {json_path}: {problem}")


class SimulationError(RuntimeError):
    """The run stopped: names the component, the variable or FMI call, and the time;
    ``variable`` is the variable's name when setting one was refused."""

    def __init__(self, component: str, what: str, time_s: float, problem: str, variable: str | None = None):
        self.component, self.what, self.time_s, self.problem = component, what, time_s, problem
        self.variable = variable
        super().__init__(f"{component}: {what} at t = {time_s:.6g} s: {problem}")


class FMULoadError(SimulationError):
    """An FMU could not be unpacked, loaded or instantiated for a component."""


class Interrupted(Exception):
    """A signal (SIGINT, SIGTERM) asked the running simulation to stop."""

    def __init__(self, signal_number: int):
        self.signal_number = signal_number
        super().__init__(f"stop requested by signal {signal_number}")
