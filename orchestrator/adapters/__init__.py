"""FMI adapters: one class per FMI version and interface behind one small protocol.

The master drives every instance through :class:`Instance`, in this order (as
libcosim drives its slaves)::

    bind(buffers, layout)            once: where its inputs and outputs live
    setup(start_s, stop_s)           parameters and start values
    enter_initialization(t0)
      set_inputs(t0) / get_outputs(t0)    the initialization sweeps
    exit_initialization(t0)
    per communication step it takes part in:
      set_inputs(t)                  gather inputs from the buffers, set them
      do_step(t, h)                  advance from t to t + h
      get_outputs(t + h)             read outputs into the buffers
    terminate()
    free()                           always, also after an error

FMU state (rollback and snapshots, :mod:`.state`): ``can_get_and_set_state()``,
``make_state_keeping()`` gives ``save(t)`` / ``restore(t)`` over one state slot (for
repeating a step; ``make_do_step(timing, rollback=True)`` tells the FMU an earlier
state may be set), ``serialize_state(t)`` / ``restore_serialized_state(data, t)``
for snapshot files, and ``adapter_state()`` / ``set_adapter_state(state, t)`` for
what an adapter keeps beside the FMU state.

``set_inputs``, ``get_outputs`` and ``do_step`` are closures made once by
``make_set_inputs()``, ``make_get_outputs(extra=False)`` and ``make_do_step(timing)``
so the stepping loop calls prepared ctypes functions only. ``fmi_calls()`` gives a
compiled engine (:mod:`orchestrator.native`) the instance pointer and FMI function
addresses to make the same calls itself (:class:`~.blocks.FmiCalls`), or None when the
instance is not stepped by plain FMI calls (Model Exchange: the master integrates it). Errors are reported as
:class:`~orchestrator.errors.SimulationError` (an FMI call failed) or
:class:`~orchestrator.errors.FMULoadError` (the FMU cannot be loaded).

Adapters: :class:`Fmi2CoSimulation`, :class:`Fmi2ModelExchange` (with the master's
RK4), :class:`Fmi3CoSimulation`, each a thin version of one base parametrised by FMI
version (:mod:`.fmi`); :mod:`.logger` bridges FMU logging to Python logging.
"""
from __future__ import annotations

import shutil
from typing import Callable, Protocol

import fmpy
import numpy as np

from ..components import Component
from ..errors import FMULoadError
from ..exchange import ComponentLayout
from ..modeldesc import needed_to_load
from .blocks import FmiCalls
from .fmi2_cs import Fmi2CoSimulation
from .fmi2_me import Fmi2ModelExchange
from .fmi3_cs import Fmi3CoSimulation
from .logger import fmu_logs, restore_default_fmu_logger


class Instance(Protocol):
    """What the master needs of one component instance (see the module docstring)."""

    name: str

    def bind(self, buffers: dict[str, np.ndarray], layout: ComponentLayout) -> None: ...
    def setup(self, start_s: float, stop_s: float) -> None: ...
    def enter_initialization(self, t: float) -> None: ...
    def exit_initialization(self, t: float) -> None: ...
    def make_set_inputs(self) -> Callable[[float], None]: ...
    def make_get_outputs(self, extra: bool = False) -> Callable[[float], None]: ...
    def make_do_step(self, timing: list | None = None, rollback: bool = False) -> Callable[[float, float], None]: ...
    def fmi_calls(self) -> FmiCalls | None: ...
    def set_value(self, var, value, t: float) -> None: ...
    def can_get_and_set_state(self) -> bool: ...
    def make_state_keeping(self) -> tuple[Callable[[float], None], Callable[[float], None]]: ...
    def serialize_state(self, t: float) -> bytes: ...
    def restore_serialized_state(self, data: bytes, t: float) -> None: ...
    def adapter_state(self) -> dict: ...
    def set_adapter_state(self, state: dict, t: float) -> None: ...
    def terminate(self) -> None: ...
    def free(self) -> None: ...


class InstanceFactory(Protocol):
    """Opens the instances of a run and releases what they share afterwards."""

    def open(self, component: Component) -> Instance: ...
    def close(self) -> None: ...


def adapter_class(component: Component):
    """The adapter for a component's FMI version and interface."""
    if component.fmi_major == 3:
        return Fmi3CoSimulation
    return Fmi2ModelExchange if component.interface == "me" else Fmi2CoSimulation


class FmuFactory:
    """Opens real FMUs: unpacks each FMU file once (what loading it needs), routes FMU
    logging to Python logging for the run, and removes the unpacked folders on :meth:`close`."""

    def __init__(self, logging_on: bool = False, start_s: float = 0.0):
        self.logging_on = logging_on
        self.start_s = start_s
        self.logs = fmu_logs()
        self.logs.activate()
        self._unzip_dirs: dict[str, str] = {}

    def open(self, component: Component) -> Instance:
        self.logs.last_error.pop(component.name, None)
        key = str(component.spec.fmu_path)
        if key not in self._unzip_dirs:
            try:
                self._unzip_dirs[key] = fmpy.extract(key, include=needed_to_load(component.md))
            except Exception as e:  # zipfile and OS errors: the archive cannot be unpacked
                raise FMULoadError(component.name, "unpacking the FMU", self.start_s, f"{key}: {e}") from e
        try:
            return adapter_class(component)(component, self._unzip_dirs[key], self.logs, self.logging_on)
        except FMULoadError as e:  # the adapters do not know the start time
            raise FMULoadError(e.component, e.what, self.start_s, e.problem) from e.__cause__

    def close(self) -> None:
        for folder in self._unzip_dirs.values():
            shutil.rmtree(folder, ignore_errors=True)
        self._unzip_dirs = {}
        restore_default_fmu_logger()


__all__ = ["Instance", "InstanceFactory", "FmiCalls", "FmuFactory", "adapter_class", "Fmi2CoSimulation",
           "Fmi2ModelExchange", "Fmi3CoSimulation", "restore_default_fmu_logger"]
