"""What the FMI 2.0 Co-Simulation and Model Exchange adapters share: instantiation,
setting parameters, initialization mode, the input and output blocks, termination.

FMI functions are fmpy's raw ctypes function pointers (no Python wrappers, no
per-call logging), called from closures that hold everything in local cells.
"""
from __future__ import annotations

import ctypes
from ctypes import c_double, c_int, c_uint
from typing import Callable

import numpy as np
from fmpy import fmi2

from ..errors import FMULoadError
from ..exchange import ComponentLayout
from ..modeldesc import Variable
from ..system import Component
from .blocks import CTYPES, Block, buffer_view, check_status, input_block
from .logger import FmuLogs
from .state import FmuStateCalls, StateMethods

_TYPE_NAMES = {"real": "Real", "integer": "Integer", "boolean": "Boolean"}


class Fmi2Instance(StateMethods):
    """One FMI 2.0 instance; subclasses add how it advances in time (:meth:`make_do_step`)."""

    fmpy_class = fmi2.FMU2Slave

    def __init__(self, comp: Component, unzip_dir: str, logs: FmuLogs, logging_on: bool):
        self.comp = comp
        self.name = comp.name
        self.logs = logs
        md = comp.md
        interface = md.coSimulation if comp.interface == "cs" else md.modelExchange
        try:
            self.fmu = self.fmpy_class(guid=md.guid, unzipDirectory=unzip_dir,
                                       modelIdentifier=interface.modelIdentifier, instanceName=comp.name)
            self.fmu.instantiate(callbacks=logs.callbacks, loggingOn=logging_on)
        except Exception as e:  # fmpy raises plain Exceptions when a library or instance fails
            raise FMULoadError(comp.name, "fmi2Instantiate", 0.0, f"{comp.spec.fmu_path.name} cannot be loaded: {e}") from e
        self.c = self.fmu.component
        self.f = self.fmu._functions  # raw ctypes pointers, argtypes set by fmpy
        self.time = 0.0
        self.initialized = False
        self.states = FmuStateCalls(2, self.f, self.c, self.check)

    def check(self, status: int, call: str, t: float) -> None:
        check_status(self.name, self.logs, status, call, t)

    # -- setup and initialization --------------------------------------------
    def setup(self, t0: float, t1: float) -> None:
        self.check(self.f["fmi2SetupExperiment"](self.c, 0, 0.0, t0, 1, t1), "fmi2SetupExperiment", t0)
        self.time = t0
        for var, value in self.comp.settings:
            self.set_value(var, value, t0)

    def set_value(self, var: Variable, value, t: float) -> None:
        vr = (c_uint * 1)(var.vr)
        if var.kind == "real":
            status = self.f["fmi2SetReal"](self.c, vr, 1, (c_double * 1)(value))
        elif var.kind == "integer":
            status = self.f["fmi2SetInteger"](self.c, vr, 1, (c_int * 1)(value))
        elif var.kind == "boolean":
            status = self.f["fmi2SetBoolean"](self.c, vr, 1, (c_int * 1)(1 if value else 0))
        else:
            status = self.f["fmi2SetString"](self.c, vr, 1, (ctypes.c_char_p * 1)(str(value).encode()))
        check_status(self.name, self.logs, status, f"setting {var.name} = {value!r}", t, var.name)

    def enter_initialization(self, t: float) -> None:
        self.check(self.f["fmi2EnterInitializationMode"](self.c), "fmi2EnterInitializationMode", t)

    def exit_initialization(self, t: float) -> None:
        self.check(self.f["fmi2ExitInitializationMode"](self.c), "fmi2ExitInitializationMode", t)
        self.initialized = True

    def terminate(self) -> None:
        # fmi2Terminate is not allowed before initialization ended (an instance that
        # failed to initialize is only freed)
        if self.initialized:
            self.f["fmi2Terminate"](self.c)

    def free(self) -> None:
        if self.c is not None:
            self.states.free()
            self.f["fmi2FreeInstance"](self.c)
            self.c = None
        self.fmu.freeLibrary()

    # -- exchange blocks -------------------------------------------------------
    def bind(self, buffers: dict[str, np.ndarray], layout: ComponentLayout) -> None:
        """Pre-build the value-reference and value arrays of this instance."""
        self.buffers = buffers
        self.out_blocks, self.in_blocks, self.extra_blocks = {}, {}, {}
        real = layout.kinds.get("real")
        self.real_output_start = real.output_start if real is not None else 0
        self.real_output_names = list(real.output_names) if real is not None else []
        for kind, kl in layout.kinds.items():
            ctype = CTYPES[kind]
            self.out_blocks[kind] = Block(kl.output_vrs, buffer_view(buffers[kind], kl.output_start, len(kl.output_vrs), ctype))
            self.extra_blocks[kind] = Block(kl.extra_vrs, buffer_view(buffers[kind], kl.extra_start, len(kl.extra_vrs), ctype))
            self.in_blocks[kind] = input_block(kl.input_vrs, kl.input_slots, ctype)

    def _function(self, kind: str, op: str):
        return self.f[f"fmi2{op}{_TYPE_NAMES[kind]}"]

    def make_set_inputs(self) -> Callable[[float], None]:
        """set_inputs(t): gather this instance's inputs from the buffers and set them."""
        c, check, take = self.c, self.check, np.take
        parts = []
        for kind, blk in self.in_blocks.items():
            if blk.n:
                parts.append((self.buffers[kind], blk.src, blk.view, self._function(kind, "Set"), blk.vr, blk.n, blk.values))
        if len(parts) == 1:
            (buf, src, view, fset, vr, n, values), = parts

            def set_inputs(t):
                take(buf, src, out=view)
                s = fset(c, vr, n, values)
                if s:
                    check(s, "fmi2Set (inputs)", t)
            return set_inputs

        def set_inputs_many(t):
            for buf, src, view, fset, vr, n, values in parts:
                take(buf, src, out=view)
                s = fset(c, vr, n, values)
                if s:
                    check(s, "fmi2Set (inputs)", t)
        return set_inputs_many

    def make_get_outputs(self, extra: bool = False) -> Callable[[float], None]:
        """get_outputs(t): read this instance's outputs (or recorded extras) straight
        into the buffers."""
        c, check = self.c, self.check
        blocks = self.extra_blocks if extra else self.out_blocks
        parts = [(self._function(kind, "Get"), blk.vr, blk.n, blk.values) for kind, blk in blocks.items() if blk.n]
        if not parts:
            return lambda t: None
        if len(parts) == 1:
            (fget, vr, n, values), = parts

            def get_outputs(t):
                s = fget(c, vr, n, values)
                if s:
                    check(s, "fmi2Get (outputs)", t)
            return get_outputs

        def get_outputs_many(t):
            for fget, vr, n, values in parts:
                s = fget(c, vr, n, values)
                if s:
                    check(s, "fmi2Get (outputs)", t)
        return get_outputs_many
