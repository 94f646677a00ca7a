"""FMI 3.0 Co-Simulation: Float64, Int32 and Boolean exchanged; ``fmi3DoStep``.

``fmi3Boolean`` is a C ``bool``, not the buffers' int32: Boolean inputs and outputs go
through their own ``c_bool`` arrays and are copied to and from the buffer.
"""
from __future__ import annotations

import ctypes
import time
from ctypes import byref, c_double, c_uint
from typing import Callable

import numpy as np

from ..errors import FMULoadError, SimulationError
from ..exchange import ComponentLayout
from ..modeldesc import Variable
from ..system import Component
from .blocks import CTYPES, Block, FmiCalls, buffer_view, check_status, function_address, input_block
from .logger import FmuLogs
from .state import FmuStateCalls, StateMethods

#: kind -> (FMI 3.0 type name in the function names, ctypes element type)
FMI3_TYPES = {"real": ("Float64", c_double), "integer": ("Int32", ctypes.c_int32), "boolean": ("Boolean", ctypes.c_bool)}


class Fmi3CoSimulation(StateMethods):
    """An FMI 3.0 Co-Simulation instance."""

    def __init__(self, comp: Component, unzip_dir: str, logs: FmuLogs, logging_on: bool):
        from fmpy import fmi3
        self.comp = comp
        self.name = comp.name
        self.logs = logs
        md = comp.md
        name = comp.name

        def log_message(env, status, category, message):
            logs.log_message(env, name.encode(), status, category, message)
        try:
            self.fmu = fmi3.FMU3Slave(guid=md.guid, unzipDirectory=unzip_dir,
                                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)
            self.fmu.instantiate(loggingOn=logging_on, logMessage=log_message)
        except Exception as e:  # fmpy raises plain Exceptions when a library or instance fails
            raise FMULoadError(comp.name, "fmi3InstantiateCoSimulation", 0.0,
                               f"{comp.spec.fmu_path.name} cannot be loaded: {e}") from e
        self.c = self.fmu.component
        self.f = self.fmu._functions
        self._flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), c_double())
        self.time = 0.0
        self.initialized = False
        self.states = FmuStateCalls(3, self.f, self.c, self.check)

    def check(self, status: int, call: str, t: float) -> None:
        check_status(self.name, self.logs, status, call, t)

    def setup(self, t0: float, t1: float) -> None:
        self.time, self._t1 = t0, t1
        for var, value in self.comp.settings:
            self.set_value(var, value, t0)

    def set_value(self, var: Variable, value, t: float) -> None:
        vr = (c_uint * 1)(var.vr)
        if var.kind == "string":
            status = self.f["fmi3SetString"](self.c, vr, 1, (ctypes.c_char_p * 1)(str(value).encode()), 1)
        else:
            type_name, ctype = FMI3_TYPES[var.kind]
            status = self.f[f"fmi3Set{type_name}"](self.c, vr, 1, (ctype * 1)(value), 1)
        check_status(self.name, self.logs, status, f"setting {var.name} = {value!r}", t, var.name)

    def enter_initialization(self, t: float) -> None:
        status = self.f["fmi3EnterInitializationMode"](self.c, False, 0.0, t, True, self._t1)
        self.check(status, "fmi3EnterInitializationMode", t)

    def exit_initialization(self, t: float) -> None:
        self.check(self.f["fmi3ExitInitializationMode"](self.c), "fmi3ExitInitializationMode", t)
        self.initialized = True

    def terminate(self) -> None:
        # fmi3Terminate is not allowed before initialization ended (an instance that
        # failed to initialize is only freed)
        if self.initialized:
            self.f["fmi3Terminate"](self.c)

    def free(self) -> None:
        if self.c is not None:
            self.states.free()
            self.f["fmi3FreeInstance"](self.c)
            self.c = None
        self.fmu.freeLibrary()

    def bind(self, buffers: dict[str, np.ndarray], layout: ComponentLayout) -> None:
        """Pre-build the value-reference and value arrays of this instance."""
        self.buffers = buffers
        self.out_blocks, self.in_blocks, self.extra_blocks = {}, {}, {}
        for kind, kl in layout.kinds.items():
            buf = buffers[kind]
            if kind == "boolean":  # own c_bool arrays, copied to buffer[start:start+n]
                for blocks, vrs, start in ((self.out_blocks, kl.output_vrs, kl.output_start),
                                           (self.extra_blocks, kl.extra_vrs, kl.extra_start)):
                    blk = Block(vrs, (ctypes.c_bool * max(1, len(vrs)))())
                    blk.view = np.ctypeslib.as_array(blk.values)[: blk.n]
                    blk.target = buf[start:start + blk.n]
                    blocks[kind] = blk
                self.in_blocks[kind] = input_block(kl.input_vrs, kl.input_slots, ctypes.c_bool)
                continue
            ctype = CTYPES[kind]
            self.out_blocks[kind] = Block(kl.output_vrs, buffer_view(buf, kl.output_start, len(kl.output_vrs), ctype))
            self.extra_blocks[kind] = Block(kl.extra_vrs, buffer_view(buf, kl.extra_start, len(kl.extra_vrs), ctype))
            self.in_blocks[kind] = input_block(kl.input_vrs, kl.input_slots, ctype)

    def make_set_inputs(self) -> Callable[[float], None]:
        c, check = self.c, self.check
        parts = []
        for kind, blk in self.in_blocks.items():
            if blk.n:
                fset = self.f[f"fmi3Set{FMI3_TYPES[kind][0]}"]
                parts.append((kind == "boolean", self.buffers[kind], blk.src, blk.view, fset, blk.vr, blk.n, blk.values))

        def set_inputs(t):
            for is_bool, buf, src, view, fset, vr, n, values in parts:
                if is_bool:
                    view[:] = buf[src] != 0
                else:
                    np.take(buf, src, out=view)
                s = fset(c, vr, n, values, n)
                if s:
                    check(s, "fmi3Set (inputs)", t)
        return set_inputs

    def make_get_outputs(self, extra: bool = False) -> Callable[[float], None]:
        c, check = self.c, self.check
        blocks = self.extra_blocks if extra else self.out_blocks
        parts = []
        for kind, blk in blocks.items():
            if blk.n:
                fget = self.f[f"fmi3Get{FMI3_TYPES[kind][0]}"]
                parts.append((fget, blk.vr, blk.n, blk.values, blk.view if kind == "boolean" else None,
                              getattr(blk, "target", None)))

        def get_outputs(t):
            for fget, vr, n, values, view, target in parts:
                s = fget(c, vr, n, values, n)
                if s:
                    check(s, "fmi3Get (outputs)", t)
                if view is not None:
                    target[:] = view
        return get_outputs

    def fmi_calls(self) -> FmiCalls:
        """The instance and its fmi3DoStep, fmi3Set/Get{Float64,Int32,Boolean}."""
        return FmiCalls(self.name, 3, self.c, function_address(self.f["fmi3DoStep"]),
                        {kind: function_address(self.f[f"fmi3Set{name}"]) for kind, (name, _) in FMI3_TYPES.items()},
                        {kind: function_address(self.f[f"fmi3Get{name}"]) for kind, (name, _) in FMI3_TYPES.items()},
                        self.check)

    def make_do_step(self, timing: list | None = None, rollback: bool = False) -> Callable[[float, float], None]:
        """do_step(t, h): one ``fmi3DoStep`` (inputs already set); ``rollback``: the
        master may set an earlier FMU state afterwards."""
        c, check, do_step = self.c, self.check, self.f["fmi3DoStep"]
        no_earlier_state = not rollback
        event, terminate, early, last = (byref(x) for x in self._flags)
        terminate_flag = self._flags[1]
        clock = time.perf_counter
        spent = timing if timing is not None else [0.0]

        def step(t, h):
            t0 = clock()
            s = do_step(c, t, h, no_earlier_state, event, terminate, early, last)
            spent[0] += clock() - t0
            if s:
                check(s, "fmi3DoStep", t)
            if terminate_flag.value:
                raise SimulationError(self.name, "fmi3DoStep", t, "the FMU asked to terminate the simulation")
        return step
