"""The master algorithm: instantiate the FMUs, initialize, and step them.

Design for speed (the loop runs 10^5 to 10^6 macro steps):

* All exchanged values live in three flat numpy buffers (Real, Integer, Boolean).
  Every component's outputs occupy one contiguous block of a buffer, and the ctypes
  array passed to ``fmi2GetReal`` *is* that block (``from_buffer``), so reading the
  outputs writes them straight into the exchange buffer.
* A component's inputs are gathered with one ``numpy.take(..., out=)`` into a
  pre-built ctypes array (viewed by numpy), then set with one ``fmi2SetReal`` call.
* FMI functions are fmpy's raw ctypes function pointers (no Python wrappers, no
  per-call logging), called from closures that hold everything in local cells.
* Results go into pre-allocated numpy arrays.

Algorithms: Jacobi (every component advances from the same exchanged values, then
all outputs are read) and Gauss-Seidel (components advance one after the other in
the order of :func:`orchestrator.system.gauss_seidel_order`, each seeing the outputs
just produced by those before it). Multi-rate: a component with ``step_multiple`` m
advances every m-th base step by m base steps, with its inputs held over that step;
its outputs are published as soon as it has stepped.

Co-Simulation FMUs are stepped with ``doStep``; a Model Exchange FMU is integrated by
the master with classical fixed-step RK4 (events are detected and handled at the end
of the solver step in which they occur; no root finding).
"""
from __future__ import annotations

import ctypes
import logging
import math
import shutil
import time as _time
from bisect import bisect_right
from ctypes import byref, c_double, c_int, c_uint
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import fmpy
from fmpy import fmi2

from . import native
from .system import Component, SignalFeed, System, Variable

log = logging.getLogger(__name__)

_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR,
           4: logging.CRITICAL, 5: logging.INFO}
_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


class SimulationError(RuntimeError):
    """The run stopped: names the component, the variable or FMI call, and the time."""

    def __init__(self, component: str, what: str, time_s: float, problem: str):
        self.component, self.what, self.time_s, self.problem = component, what, time_s, problem
        super().__init__(f"{component}: {what} at t = {time_s:.6g} s: {problem}")


# ---------------------------------------------------------------------------------
# FMU logging -> Python logging


class _FmuLogs:
    """One FMI 2.0 callbacks struct whose logger forwards to Python logging as
    ``orchestrator.fmu.<instance>``; remembers each instance's last error message."""

    def __init__(self):
        self.last_error: dict[str, str] = {}
        self._logger_fn = fmi2.fmi2CallbackLoggerTYPE(self._log)
        cb = fmi2.fmi2CallbackFunctions()
        cb.logger = self._logger_fn
        cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.callbacks = cb
        self._proxy = _logger_proxy()
        if self._proxy is not None:  # formats the variadic message in C (fmpy's proxy)
            self._proxy(byref(cb))

    def activate(self) -> None:
        """Point fmpy's process-wide proxy target at this logger (for a run)."""
        _point_proxy_at(self._logger_fn)

    def _log(self, env, instance_name, status, category, message):
        name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        if status >= 3:
            self.last_error[name] = text
        logging.getLogger(f"orchestrator.fmu.{name}").log(
            _LEVELS.get(status, logging.INFO), "[%s] %s", cat or _STATUS.get(status, status), text)


_PROCESS_LOGS: "_FmuLogs | None" = None


def _logger_proxy():
    try:
        from fmpy.logging import addLoggerProxy
        return addLoggerProxy
    except Exception as e:  # pragma: no cover - platform without the proxy library
        log.debug("fmpy logger proxy unavailable: %s", e)
        return None


def _point_proxy_at(logger_fn) -> None:
    """fmpy's C proxy formats an FMU's variadic log message and forwards it to ONE
    process-wide target, the logger of the callbacks registered last. Registering a
    throw-away struct whose logger is ``logger_fn`` (which must stay alive) makes it
    the target without wrapping a proxy twice."""
    proxy = _logger_proxy()
    if proxy is not None:
        tmp = fmi2.fmi2CallbackFunctions()
        tmp.logger = logger_fn
        proxy(byref(tmp))


#: fmpy's own console logger, kept alive for the life of the process.
_PRINT_LOGGER = fmi2.fmi2CallbackLoggerTYPE(fmpy.fmi1.printLogMessage)


def restore_default_fmu_logger() -> None:
    """Give FMUs that log through fmpy's default callbacks fmpy's console printing
    back (after a run, or after anything that registered a temporary logger, such as
    ``fmpy.simulate_fmu(logger=...)``, whose callback is freed when it returns)."""
    _point_proxy_at(_PRINT_LOGGER)


def fmu_logs() -> _FmuLogs:
    """The process-wide FMU logger. fmpy's C logger proxy keeps ONE global pointer to
    the Python callback it forwards to, so the callback must live as long as the
    process: a per-run callback, freed after the run, crashed any later FMU that
    logged through fmpy's proxy."""
    global _PROCESS_LOGS
    if _PROCESS_LOGS is None:
        _PROCESS_LOGS = _FmuLogs()
    return _PROCESS_LOGS


# ---------------------------------------------------------------------------------
# layout of the exchange buffers


@dataclass
class Slots:
    """Where every exchanged or recorded value lives in the three buffers."""

    names: dict[str, list[str]] = field(default_factory=lambda: {"real": [], "integer": [], "boolean": []})
    index: dict[str, tuple[str, int]] = field(default_factory=dict)  # 'comp.var' -> (kind, index)

    def add(self, kind: str, name: str) -> int:
        i = len(self.names[kind])
        self.names[kind].append(name)
        self.index.setdefault(name, (kind, i))
        return i


_CTYPES = {"real": c_double, "integer": c_int, "boolean": c_int}
_DTYPES = {"real": np.float64, "integer": np.int32, "boolean": np.int32}


class _Block:
    """Value references and a ctypes value array for one kind of one component."""

    def __init__(self, vrs: list[int], values_ct):
        self.n = len(vrs)
        self.vr = (c_uint * max(1, self.n))(*vrs)
        self.values = values_ct


def _view_block(buf: np.ndarray, start: int, n: int, ctype):
    """ctypes array sharing memory with buf[start:start+n]."""
    return (ctype * max(1, n)).from_buffer(buf, start * buf.itemsize) if n else (ctype * 1)()


# ---------------------------------------------------------------------------------
# signal sources


def _table_function(xs: list[float], vs: list[float], interpolation: str) -> Callable[[float], float]:
    """Piecewise-linear or step (zero-order hold) table, held constant outside."""
    xs = list(xs)
    vs = [float(v) for v in vs]
    n = len(xs)
    if interpolation == "step":
        def step(x: float) -> float:
            i = bisect_right(xs, x) - 1
            return vs[0] if i < 0 else vs[i]
        return step

    def linear(x: float) -> float:
        i = bisect_right(xs, x)
        if i <= 0:
            return vs[0]
        if i >= n:
            return vs[-1]
        x0, x1 = xs[i - 1], xs[i]
        if x1 == x0:
            return vs[i]
        return vs[i - 1] + (vs[i] - vs[i - 1]) * (x - x0) / (x1 - x0)
    return linear


def signal_function(feed: SignalFeed) -> Callable[[float], float]:
    """f(t or x) of one signal source."""
    spec = feed.spec
    if spec.kind == "constant":
        v = float(spec.value)
        return lambda _x: v
    return _table_function(spec.breakpoints, spec.values, spec.interpolation)


# ---------------------------------------------------------------------------------
# one FMI 2.0 instance


class Fmi2Instance:
    """An FMI 2.0 instance (Co-Simulation, or Model Exchange integrated by RK4)."""

    def __init__(self, comp: Component, unzip_dir: str, logs: _FmuLogs, logging_on: bool):
        self.comp = comp
        self.name = comp.name
        self.logs = logs
        md = comp.md
        cls = fmi2.FMU2Slave if comp.interface == "cs" else fmi2.FMU2Model
        mi = (md.coSimulation if comp.interface == "cs" else md.modelExchange).modelIdentifier
        self.fmu = cls(guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=mi, instanceName=comp.name)
        self.fmu.instantiate(callbacks=logs.callbacks, loggingOn=logging_on)
        self.c = self.fmu.component
        self.f = self.fmu._functions  # raw ctypes pointers, argtypes set by fmpy
        self.time = 0.0

    # -- status handling -----------------------------------------------------
    def check(self, status: int, call: str, t: float) -> None:
        if status == 0:
            return
        if status == 1:
            logging.getLogger(f"orchestrator.fmu.{self.name}").warning("%s returned Warning at t = %g s", call, t)
            return
        detail = self.logs.last_error.get(self.name, "")
        raise SimulationError(self.name, call, t, f"returned {_STATUS.get(status, status)}"
                              + (f": {detail}" if detail else ""))

    # -- setup -------------------------------------------------------------------
    def setup(self, t0: float, t1: float) -> None:
        self.check(self.f["fmi2SetupExperiment"](self.c, 0, 0.0, t0, 1, t1), "fmi2SetupExperiment", t0)
        self.time = t0
        for var, value in self.comp.settings:
            self.set_value(var, value, t0)

    def set_value(self, var: Variable, value, t: float) -> None:
        vr = (c_uint * 1)(var.vr)
        if var.kind == "real":
            st = self.f["fmi2SetReal"](self.c, vr, 1, (c_double * 1)(value))
        elif var.kind == "integer":
            st = self.f["fmi2SetInteger"](self.c, vr, 1, (c_int * 1)(value))
        elif var.kind == "boolean":
            st = self.f["fmi2SetBoolean"](self.c, vr, 1, (c_int * 1)(1 if value else 0))
        else:
            st = self.f["fmi2SetString"](self.c, vr, 1, (ctypes.c_char_p * 1)(str(value).encode()))
        self.check(st, f"setting {var.name} = {value!r}", t)

    def enter_initialization(self, t: float) -> None:
        self.check(self.f["fmi2EnterInitializationMode"](self.c), "fmi2EnterInitializationMode", t)

    def exit_initialization(self, t: float) -> None:
        self.check(self.f["fmi2ExitInitializationMode"](self.c), "fmi2ExitInitializationMode", t)
        if self.comp.interface == "me":
            self._me_after_init(t)

    def terminate(self) -> None:
        try:
            self.f["fmi2Terminate"](self.c)
        finally:
            self.f["fmi2FreeInstance"](self.c)
            self.c = None

    # -- exchange blocks -------------------------------------------------------
    def bind(self, buffers: dict[str, np.ndarray], out_offsets: dict[str, tuple[int, list[Variable]]],
             in_sources: dict[str, tuple[list[Variable], np.ndarray]],
             extra_offsets: dict[str, tuple[int, list[Variable]]]) -> None:
        """Pre-build the value-reference and value arrays of this instance."""
        self.buffers = buffers
        self.out_blocks, self.in_blocks, self.extra_blocks = {}, {}, {}
        for kind in ("real", "integer", "boolean"):
            start, vars_ = out_offsets[kind]
            self.out_blocks[kind] = _Block([v.vr for v in vars_], _view_block(buffers[kind], start, len(vars_), _CTYPES[kind]))
            start, vars_ = extra_offsets[kind]
            self.extra_blocks[kind] = _Block([v.vr for v in vars_], _view_block(buffers[kind], start, len(vars_), _CTYPES[kind]))
            vars_, src_idx = in_sources[kind]
            values = (_CTYPES[kind] * max(1, len(vars_)))()
            blk = _Block([v.vr for v in vars_], values)
            blk.src = src_idx
            blk.view = np.ctypeslib.as_array(values)[: len(vars_)]
            self.in_blocks[kind] = blk

    def _fns(self, kind: str, op: str):
        name = {"real": "Real", "integer": "Integer", "boolean": "Boolean"}[kind]
        return self.f[f"fmi2{op}{name}"]

    def make_set_inputs(self) -> Callable[[float], None]:
        """set_inputs(t): gather this instance's inputs from the buffers and set them."""
        c, check, take = self.c, self.check, np.take
        parts = []
        for kind, blk in self.in_blocks.items():
            if blk.n:
                parts.append((self.buffers[kind], blk.src, blk.view, self._fns(kind, "Set"), blk.vr, blk.n, blk.values))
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
        """get_outputs(t): read this instance's outputs straight into the buffers."""
        c, check = self.c, self.check
        blocks = self.extra_blocks if extra else self.out_blocks
        parts = [(self._fns(kind, "Get"), blk.vr, blk.n, blk.values) for kind, blk in blocks.items() if blk.n]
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

    def make_advance(self, timing: list | None = None) -> Callable[[float, float], None]:
        """advance(t, h): set inputs, then step (doStep, or RK4 for Model Exchange)."""
        set_inputs = self.make_set_inputs()
        if self.comp.interface == "me":
            integrate = self._make_me_integrator()

            def advance_me(t, h):
                set_inputs(t)
                integrate(t, h)
            return advance_me
        c, check, do_step = self.c, self.check, self.f["fmi2DoStep"]
        if timing is None:
            def advance(t, h):
                set_inputs(t)
                s = do_step(c, t, h, 1)
                if s:
                    check(s, "fmi2DoStep", t)
            return advance
        clock = _time.perf_counter

        def advance_timed(t, h):
            set_inputs(t)
            t0 = clock()
            s = do_step(c, t, h, 1)
            timing[0] += clock() - t0
            if s:
                check(s, "fmi2DoStep", t)
        return advance_timed

    # -- Model Exchange ----------------------------------------------------------
    def _event_iteration(self, t: float) -> None:
        f, c = self.f, self.c
        ei = self._event_info
        ei.newDiscreteStatesNeeded = 1
        ei.terminateSimulation = 0
        while ei.newDiscreteStatesNeeded:
            self.check(f["fmi2NewDiscreteStates"](c, byref(ei)), "fmi2NewDiscreteStates", t)
            if ei.terminateSimulation:
                raise SimulationError(self.name, "fmi2NewDiscreteStates", t, "the FMU asked to terminate the simulation")
        self.check(f["fmi2EnterContinuousTimeMode"](c), "fmi2EnterContinuousTimeMode", t)
        if ei.valuesOfContinuousStatesChanged or not self._me_started:
            self.check(f["fmi2GetContinuousStates"](c, self._x, self._nx), "fmi2GetContinuousStates", t)
        self._next_event = ei.nextEventTime if ei.nextEventTimeDefined else math.inf
        if self._nz:
            f["fmi2GetEventIndicators"](c, self._z_prev, self._nz)

    def _me_after_init(self, t: float) -> None:
        md = self.comp.md
        self._nx = md.numberOfContinuousStates
        self._nz = md.numberOfEventIndicators
        self._x = (c_double * max(1, self._nx))()
        self._z = (c_double * max(1, self._nz))()
        self._z_prev = (c_double * max(1, self._nz))()
        self._event_info = fmi2.fmi2EventInfo()
        self._me_started = False
        self._event_iteration(t)
        self._me_started = True

    def _make_me_integrator(self) -> Callable[[float, float], None]:
        f, c, check = self.f, self.c, self.check
        nx, nz = self._nx, self._nz
        set_time, set_x, get_dx = f["fmi2SetTime"], f["fmi2SetContinuousStates"], f["fmi2GetDerivatives"]
        completed, get_z = f["fmi2CompletedIntegratorStep"], f["fmi2GetEventIndicators"]
        x = self._x
        xn = np.ctypeslib.as_array(x)[:nx]
        xs = (c_double * max(1, nx))()
        xsn = np.ctypeslib.as_array(xs)[:nx]
        ks = [(c_double * max(1, nx))() for _ in range(4)]
        kn = [np.ctypeslib.as_array(k)[:nx] for k in ks]
        tmp = np.zeros(nx)
        zn = np.ctypeslib.as_array(self._z)[:nz]
        zpn = np.ctypeslib.as_array(self._z_prev)[:nz]
        enter_event, terminate = c_int(0), c_int(0)
        solver_step = self.comp.spec.solver_step_s

        def deriv(t, state, k):
            s = set_time(c, t) or set_x(c, state, nx) or get_dx(c, k, nx)
            if s:
                check(s, "fmi2GetDerivatives", t)

        def rk4(t, dt):  # classical Runge-Kutta 4
            deriv(t, x, ks[0])
            np.multiply(kn[0], 0.5 * dt, out=tmp); np.add(xn, tmp, out=xsn)
            deriv(t + 0.5 * dt, xs, ks[1])
            np.multiply(kn[1], 0.5 * dt, out=tmp); np.add(xn, tmp, out=xsn)
            deriv(t + 0.5 * dt, xs, ks[2])
            np.multiply(kn[2], dt, out=tmp); np.add(xn, tmp, out=xsn)
            deriv(t + dt, xs, ks[3])
            # x += dt/6 (k1 + 2 k2 + 2 k3 + k4), in place
            np.add(kn[1], kn[2], out=tmp)
            np.multiply(tmp, 2.0, out=tmp)
            np.add(tmp, kn[0], out=tmp)
            np.add(tmp, kn[3], out=tmp)
            np.multiply(tmp, dt / 6.0, out=tmp)
            np.add(xn, tmp, out=xn)
            s = set_time(c, t + dt) or set_x(c, x, nx)
            if s:
                check(s, "fmi2SetContinuousStates", t + dt)

        def integrate(t, h):
            n_sub = 1 if not solver_step else max(1, int(math.ceil(h / solver_step - 1e-9)))
            dt = h / n_sub
            for i in range(n_sub):
                ti = t + i * dt
                if nx:
                    rk4(ti, dt)
                else:
                    s = set_time(c, ti + dt)
                    if s:
                        check(s, "fmi2SetTime", ti + dt)
                s = completed(c, 1, byref(enter_event), byref(terminate))
                if s:
                    check(s, "fmi2CompletedIntegratorStep", ti + dt)
                if terminate.value:
                    raise SimulationError(self.name, "fmi2CompletedIntegratorStep", ti + dt, "the FMU asked to terminate")
                event = enter_event.value or ti + dt >= self._next_event - 1e-12
                if nz and not event:
                    get_z(c, self._z, nz)
                    event = bool(np.any((zn > 0) != (zpn > 0)))
                    if not event:
                        zpn[:] = zn
                if event:
                    s = f["fmi2EnterEventMode"](c)
                    if s:
                        check(s, "fmi2EnterEventMode", ti + dt)
                    self._event_iteration(ti + dt)
        return integrate


# ---------------------------------------------------------------------------------
# one FMI 3.0 Co-Simulation instance


class Fmi3Instance(Fmi2Instance):
    """An FMI 3.0 Co-Simulation instance (Float64, Int32 and Boolean exchanged)."""

    _TYPE = {"real": ("Float64", c_double), "integer": ("Int32", ctypes.c_int32), "boolean": ("Boolean", ctypes.c_bool)}

    def __init__(self, comp: Component, unzip_dir: str, logs: _FmuLogs, logging_on: bool):
        from fmpy import fmi3
        self.comp = comp
        self.name = comp.name
        self.logs = logs
        md = comp.md
        self.fmu = fmi3.FMU3Slave(guid=md.guid, unzipDirectory=unzip_dir,
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)
        name = comp.name

        def log_message(env, status, category, message):
            logs._log(env, name.encode(), status, category, message)
        self.fmu.instantiate(loggingOn=logging_on, logMessage=log_message)
        self.c = self.fmu.component
        self.f = self.fmu._functions
        self._flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), c_double())
        self.time = 0.0

    def setup(self, t0: float, t1: float) -> None:
        self.time, self._t1 = t0, t1
        for var, value in self.comp.settings:
            self.set_value(var, value, t0)

    def set_value(self, var: Variable, value, t: float) -> None:
        vr = (c_uint * 1)(var.vr)
        if var.kind == "string":
            st = self.f["fmi3SetString"](self.c, vr, 1, (ctypes.c_char_p * 1)(str(value).encode()), 1)
        else:
            tname, ctype = self._TYPE[var.kind]
            st = self.f[f"fmi3Set{tname}"](self.c, vr, 1, (ctype * 1)(value), 1)
        self.check(st, f"setting {var.name} = {value!r}", t)

    def enter_initialization(self, t: float) -> None:
        st = self.f["fmi3EnterInitializationMode"](self.c, False, 0.0, t, True, self._t1)
        self.check(st, "fmi3EnterInitializationMode", t)

    def exit_initialization(self, t: float) -> None:
        self.check(self.f["fmi3ExitInitializationMode"](self.c), "fmi3ExitInitializationMode", t)

    def terminate(self) -> None:
        try:
            self.f["fmi3Terminate"](self.c)
        finally:
            self.f["fmi3FreeInstance"](self.c)
            self.c = None

    def bind(self, buffers, out_offsets, in_sources, extra_offsets) -> None:
        super().bind(buffers, out_offsets, in_sources, extra_offsets)
        # fmi3Boolean is a C bool: booleans go through their own arrays
        for blocks, offsets in ((self.out_blocks, out_offsets), (self.extra_blocks, extra_offsets)):
            blk = blocks["boolean"]
            start, vars_ = offsets["boolean"]
            blk.values = (ctypes.c_bool * max(1, blk.n))()
            blk.view = np.ctypeslib.as_array(blk.values)[: blk.n]
            blk.target = buffers["boolean"][start:start + blk.n]
        blk = self.in_blocks["boolean"]
        blk.values = (ctypes.c_bool * max(1, blk.n))()
        blk.view = np.ctypeslib.as_array(blk.values)[: blk.n]

    def make_set_inputs(self):
        c, check = self.c, self.check
        parts = []
        for kind, blk in self.in_blocks.items():
            if blk.n:
                fset = self.f[f"fmi3Set{self._TYPE[kind][0]}"]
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

    def make_get_outputs(self, extra: bool = False):
        c, check = self.c, self.check
        blocks = self.extra_blocks if extra else self.out_blocks
        parts = []
        for kind, blk in blocks.items():
            if blk.n:
                fget = self.f[f"fmi3Get{self._TYPE[kind][0]}"]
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

    def make_advance(self, timing: list | None = None):
        set_inputs = self.make_set_inputs()
        c, check, do_step = self.c, self.check, self.f["fmi3DoStep"]
        ev, term, early, last = (byref(x) for x in self._flags)
        terminate_flag = self._flags[1]
        clock = _time.perf_counter
        acc = timing if timing is not None else [0.0]

        def advance(t, h):
            set_inputs(t)
            t0 = clock()
            s = do_step(c, t, h, True, ev, term, early, last)
            acc[0] += clock() - t0
            if s:
                check(s, "fmi3DoStep", t)
            if terminate_flag.value:
                raise SimulationError(self.name, "fmi3DoStep", t, "the FMU asked to terminate the simulation")
        return advance


# ---------------------------------------------------------------------------------
# the run


@dataclass
class RunData:
    """What the master hands to the results module."""

    time_s: np.ndarray
    columns: dict[str, np.ndarray]
    complete: bool
    error: str | None
    wall_time_s: float
    steps_done: int
    fmu_step_time_s: float | None = None
    units: dict[str, str] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)
    engine: str | None = None  # "native" or "python": the engine that stepped (None: did not get to step)
    loop_time_s: float | None = None  # wall time of the macro-step loop alone (complete runs)
    loop_cpu_time_s: float | None = None  # CPU time of the process over that loop
    #: native engine with timing: seconds inside doStep, inside the FMUs' set/get, and in the clock reads
    timing_breakdown_s: dict[str, float] | None = None


class Master:
    """Steps a checked :class:`~orchestrator.system.System`."""

    def __init__(self, system: System, logging_on: bool = False):
        self.system = system
        self.sc = system.scenario
        self.logging_on = logging_on
        self.instances: dict[str, Fmi2Instance] = {}
        self._unzip_dirs: list[str] = []
        self.record_cols: list[tuple[Variable, str, int]] = []
        self._rec_groups: list = []

    # -- layout -----------------------------------------------------------------
    def _layout(self) -> None:
        sysm = self.system
        slots = Slots()
        self.out_offsets = {}
        for name, comp in sysm.components.items():
            offs = {}
            for kind in ("real", "integer", "boolean"):
                outs = comp.outputs(kind)
                offs[kind] = (len(slots.names[kind]), outs)
                for v in outs:
                    slots.add(kind, v.ref)
            self.out_offsets[name] = offs
        # signals: one slot each
        self.signal_slots = []
        for feed in sysm.signals:
            i = slots.add(feed.kind, f"signal:{feed.spec.name}")
            self.signal_slots.append(i)
        # inputs: where each comes from
        source_of: dict[str, tuple[str, int]] = {}
        for conn in sysm.connections:
            source_of[conn.target.ref] = slots.index[conn.source.ref]
        for feed, i in zip(sysm.signals, self.signal_slots):
            for t in feed.targets:
                source_of[t.ref] = (feed.kind, i)
        self.in_sources = {}
        for name, comp in sysm.components.items():
            per = {}
            for kind in ("real", "integer", "boolean"):
                vars_ = [v for v in comp.inputs() if v.kind == kind and v.ref in source_of]
                per[kind] = (vars_, np.array([source_of[v.ref][1] for v in vars_], dtype=np.intp))
            self.in_sources[name] = per
        # recorded variables that are neither outputs nor fed inputs: read on record steps
        self.extra_offsets = {name: {} for name in sysm.components}
        extra_vars = {name: {k: [] for k in _CTYPES} for name in sysm.components}
        for v in sysm.record:
            if v.ref not in slots.index and v.ref not in source_of:
                extra_vars[v.component][v.kind].append(v)
        for name in sysm.components:
            for kind in ("real", "integer", "boolean"):
                vars_ = extra_vars[name][kind]
                self.extra_offsets[name][kind] = (len(slots.names[kind]), vars_)
                for v in vars_:
                    slots.add(kind, v.ref)
        self.has_extra = {n: any(extra_vars[n][k] for k in _CTYPES) for n in sysm.components}
        self.slots = slots
        self.buffers = {k: np.zeros(max(1, len(slots.names[k])), dtype=_DTYPES[k]) for k in _CTYPES}
        # recording: (kind, slot) of each recorded column
        self.record_cols = []
        for v in sysm.record:
            kind, i = slots.index[v.ref] if v.ref in slots.index else source_of[v.ref]
            self.record_cols.append((v, kind, i))

    # -- instantiate / initialize ------------------------------------------------
    def _instantiate(self) -> None:
        logs = fmu_logs()
        logs.activate()
        for name in self.system.components:
            logs.last_error.pop(name, None)
        self._logs = logs
        unzip_by_path: dict[str, str] = {}
        for name, comp in self.system.components.items():
            key = str(comp.spec.fmu_path)
            if key not in unzip_by_path:
                unzip_by_path[key] = fmpy.extract(key)
                self._unzip_dirs.append(unzip_by_path[key])
            cls = Fmi3Instance if comp.fmi_major == 3 else Fmi2Instance
            inst = cls(comp, unzip_by_path[key], logs, self.logging_on)
            self.instances[name] = inst

    def _write_signals(self, t: float) -> None:
        for fn, slot, buf, pos in self._signal_runtime:
            buf[slot] = fn(t if pos is None else self.buffers["real"][pos])

    def _prepare_signals(self) -> None:
        self._signal_runtime = []
        for feed, slot in zip(self.system.signals, self.signal_slots):
            pos = self.slots.index[feed.position.ref][1] if feed.position is not None else None
            self._signal_runtime.append((signal_function(feed), slot, self.buffers[feed.kind], pos))

    def initialize(self) -> None:
        """Set parameters and start values, then resolve outputs through the
        connections in initialization mode (sweeps in stepping order until the
        exchanged values settle), then leave initialization mode."""
        sc = self.sc
        t0 = sc.start_time_s
        self._layout()
        self._instantiate()
        for name, inst in self.instances.items():
            inst.bind(self.buffers, self.out_offsets[name], self.in_sources[name], self.extra_offsets[name])
        self._prepare_signals()
        for inst in self.instances.values():
            inst.setup(t0, sc.stop_time_s)
        for inst in self.instances.values():
            inst.enter_initialization(t0)
        order = [self.instances[n] for n in self.system.order]
        setters = [(i.make_set_inputs(), i.make_get_outputs()) for i in order]
        previous = None
        for sweep in range(sc.init_iterations):
            for set_inputs, get_outputs in setters:
                self._write_signals(t0)
                set_inputs(t0)
                get_outputs(t0)
            self._write_signals(t0)
            snapshot = np.concatenate([b.astype(float) for b in self.buffers.values()])
            if previous is not None and np.array_equal(snapshot, previous, equal_nan=True):
                break
            previous = snapshot
        else:
            log.warning("initialization: exchanged values still changing after %d sweeps", sc.init_iterations)
        for inst in order:
            inst.exit_initialization(t0)
        for set_inputs, get_outputs in setters:
            set_inputs(t0)
            get_outputs(t0)
        self._write_signals(t0)
        for name, inst in self.instances.items():
            if self.has_extra[name]:
                inst.make_get_outputs(extra=True)(t0)
        self._check_finite(t0)

    # -- checks ------------------------------------------------------------------
    def _check_finite(self, t: float) -> None:
        buf = self.buffers["real"]
        bad = np.flatnonzero(~np.isfinite(buf[: len(self.slots.names["real"])]))
        if bad.size:
            name = self.slots.names["real"][bad[0]]
            comp, _, var = name.partition(".")
            if name.startswith("signal:"):
                comp, var = "signal", name[7:]
            raise SimulationError(comp, var, t, f"value is {buf[bad[0]]} (not finite)")

    def cleanup(self) -> None:
        for inst in self.instances.values():
            if inst.c is not None:
                try:
                    inst.terminate()
                except Exception as e:  # keep cleaning up the others
                    log.debug("terminating %s: %s", inst.name, e)
        for inst in self.instances.values():
            try:
                inst.fmu.freeLibrary()
            except Exception:
                pass
        for d in self._unzip_dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._unzip_dirs = []

    # -- stepping ----------------------------------------------------------------
    def run(self, progress: bool = False, timing: bool = False, engine: str = "native") -> RunData:
        """Initialize and step to the stop time; never raises for a failed step:
        the returned RunData is then marked incomplete and holds what was recorded.
        ``engine``: ``"native"`` (the compiled kernel of orchestrator.native steps the
        loop below; falls back to Python for what it cannot step) or ``"python"`` (the
        loop below, the reference engine)."""
        native.check_engine(engine)
        sc = self.sc
        wall0 = _time.perf_counter()
        n_steps, h, t0 = sc.n_steps, sc.step_s, sc.start_time_s
        dec = sc.decimation
        n_rows = n_steps // dec + 1 + (1 if n_steps % dec else 0)
        error = None
        row = 0
        k_done = 0
        times = np.zeros(n_rows)
        fmu_time = [0.0]
        ran_on = None
        loop_time = loop_cpu = breakdown = None
        try:
            self.initialize()
            # recorded columns grouped per buffer kind, gathered with one take each
            groups = []
            for kind in ("real", "integer", "boolean"):
                idx = np.array([i for _, kk, i in self.record_cols if kk == kind], dtype=np.intp)
                if idx.size:
                    groups.append((kind, self.buffers[kind], idx, np.zeros((n_rows, idx.size), dtype=_DTYPES[kind])))
            self._rec_groups = groups
            extra_getters = [inst.make_get_outputs(extra=True) for n, inst in self.instances.items() if self.has_extra[n]]

            def record(r, t):
                times[r] = t
                for g in extra_getters:
                    g(t)
                for _, buf, idx, arr in groups:
                    np.take(buf, idx, out=arr[r])

            record(0, t0)
            row = 1
            order = self.system.order if sc.method == "gauss-seidel" else list(self.system.components)
            plan = [(self.instances[n].comp.step_multiple, self.instances[n].make_advance(fmu_time if timing else None),
                     self.instances[n].make_get_outputs()) for n in order]
            signals = self._signal_runtime
            real_buf = self.buffers["real"]
            n_real = len(self.slots.names["real"])
            real_view = real_buf[:n_real]
            jacobi = sc.method == "jacobi"
            bar = _progress_bar(n_steps, progress)
            bar_every = max(1, n_steps // 200)
            # -- native engine hook: the compiled kernel runs this loop (orchestrator.native);
            #    the Python loop below then has no steps left.
            ran_on = native.engine_for(self.system, engine)
            stepper = native.NativeStepper(self, order, times, groups, row, timing) if ran_on == "native" else None
            loop_started, loop_cpu_started = _time.perf_counter(), _time.process_time()
            if stepper is not None:
                try:
                    stepper.run(bar)
                finally:
                    row, k_done, fmu_time[0] = stepper.row, stepper.k_done, stepper.fmu_step_time_s
                    breakdown = stepper.timing_breakdown_s() if timing else None
            # -- end of the native engine hook
            for k in range(k_done, n_steps):
                t = t0 + k * h
                if jacobi:
                    for m, advance, _ in plan:
                        if k % m == 0:
                            advance(t, (m if k + m <= n_steps else n_steps - k) * h)
                    t_next = t0 + (k + 1) * h
                    for m, _, get_outputs in plan:
                        if k % m == 0:
                            get_outputs(t_next)
                else:
                    t_next = t0 + (k + 1) * h
                    for m, advance, get_outputs in plan:
                        if k % m == 0:
                            advance(t, (m if k + m <= n_steps else n_steps - k) * h)
                            get_outputs(t_next)
                for fn, slot, buf, pos in signals:
                    buf[slot] = fn(t_next if pos is None else real_buf[pos])
                s = real_view.sum()
                if s - s != 0.0:  # NaN or inf somewhere in the exchanged values
                    self._check_finite(t_next)
                k_done = k + 1
                if k_done % dec == 0 or k_done == n_steps:
                    record(row, t_next)
                    row += 1
                if bar is not None and k_done % bar_every == 0:
                    bar.update(bar_every)
            if bar is not None:
                bar.close()
            loop_time, loop_cpu = _time.perf_counter() - loop_started, _time.process_time() - loop_cpu_started
        except SimulationError as e:
            error = str(e)
            log.error("run stopped: %s", error)
        except Exception as e:  # an FMU that cannot be loaded, or a bug: still keep the data
            error = f"{type(e).__name__}: {e}"
            log.error("run stopped: %s", error)
        finally:
            self.cleanup()
            restore_default_fmu_logger()
        columns = {}
        units, descriptions = {}, {}
        for kind, _, idx, arr in self._rec_groups:
            vars_ = [v for v, kk, _ in self.record_cols if kk == kind]
            for j, v in enumerate(vars_):
                columns[v.ref] = arr[:row, j]
                units[v.ref] = v.unit or ""
                descriptions[v.ref] = v.description
        ordered = {v.ref: columns[v.ref] for v, _, _ in self.record_cols if v.ref in columns}
        return RunData(time_s=times[:row], columns=ordered, complete=error is None, error=error,
                       wall_time_s=_time.perf_counter() - wall0, steps_done=k_done,
                       fmu_step_time_s=fmu_time[0] if timing else None, units=units, descriptions=descriptions,
                       engine=ran_on, loop_time_s=loop_time, loop_cpu_time_s=loop_cpu,
                       timing_breakdown_s=breakdown)


def _progress_bar(n_steps: int, enabled: bool, min_steps: int = 20000):
    """A tqdm bar for long runs (at least min_steps macro steps)."""
    if not enabled or n_steps < min_steps:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=n_steps, unit="step", unit_scale=True, desc="simulating", leave=False)
