"""The native engine: the master's macro-step loop run by a compiled kernel.

The master (:mod:`orchestrator.master`) stays in Python: it instantiates and
initializes the FMUs, lays out the exchange buffers (:mod:`orchestrator.exchange`),
decides what is recorded and prepares a ``Stepping``. :class:`NativeEngine` turns that
Stepping, once, into a *plan* for the C kernel (``kernel.c``, built by the same CMake
project as the FMUs and loaded with ctypes): the components in stepping order with
their step multiples, the instance pointers and FMI function addresses of their
adapters (:class:`~orchestrator.adapters.FmiCalls`), per component and kind the input
value references with the buffer slots they are gathered from and the output value
references with the first slot of their block, the signal tables, the recorded slots
and the recorded extras. Called as an engine, ``engine(stepping, k_begin, k_end)``, it
runs those steps in the kernel (gather inputs, set, doStep, get outputs, signals, the
NaN/inf check, recording) in pieces of about :data:`CHUNK_SECONDS`, so that Python
sees Ctrl-C and logs the FMUs' Warning statuses in between, and leaves
``stepping.k_done`` and ``stepping.row`` as the Python engines do; after a failure it
raises the same :class:`~orchestrator.errors.SimulationError` as they do.

The kernel's arithmetic is the Python loop's, expression for expression, so both
engines give the same results bit for bit (tests/orchestrator/test_engines.py).
"""
from __future__ import annotations

import ctypes
import logging
import os
import sys
import time
from ctypes import POINTER, Structure, c_bool, c_double, c_int32, c_int64, c_uint32, c_void_p
from pathlib import Path

import numpy as np

from ..adapters import FmiCalls
from ..errors import SimulationError
from ..exchange import BUFFER_DTYPES, check_finite

log = logging.getLogger(__name__)

#: The kernel library's file name, without the platform's extension.
LIBRARY_NAME = "traction_kernel"
_EXTENSIONS = (".so", ".dylib", ".dll")
#: KERNEL_ABI_VERSION of kernel.c: the struct layout below.
ABI_VERSION = 2

KINDS = ("real", "integer", "boolean")
_KIND_INDEX = {k: i for i, k in enumerate(KINDS)}
_INTERPOLATION = {"constant": 0, "step": 1, "linear": 2}

# KernelState.failure and .call (kernel.h)
FAILURE_OK, FAILURE_FMI_STATUS, FAILURE_TERMINATE, FAILURE_NOT_FINITE = 0, 1, 2, 3
CALL_SET, CALL_GET, CALL_DO_STEP = 1, 2, 3
_CALL_NAMES = {
    2: {CALL_SET: "fmi2Set (inputs)", CALL_GET: "fmi2Get (outputs)", CALL_DO_STEP: "fmi2DoStep"},
    3: {CALL_SET: "fmi3Set (inputs)", CALL_GET: "fmi3Get (outputs)", CALL_DO_STEP: "fmi3DoStep"},
}
#: Seconds of stepping per chunk: short enough for a live progress bar and Ctrl-C,
#: long enough that the Python work between chunks does not show.
CHUNK_SECONDS = 0.2

# ---------------------------------------------------------------------------------
# the C structs (kernel.h), field for field

_N_KINDS = 3


class KernelBlock(Structure):
    _fields_ = [("n", c_int64), ("vr", POINTER(c_uint32)), ("src", POINTER(c_int64)), ("first", c_int64)]


class KernelComponent(Structure):
    _fields_ = [
        ("fmi_version", c_int32), ("step_multiple", c_int32),
        ("instance", c_void_p), ("do_step", c_void_p),
        ("set", c_void_p * _N_KINDS), ("get", c_void_p * _N_KINDS),
        ("inputs", KernelBlock * _N_KINDS), ("outputs", KernelBlock * _N_KINDS), ("extras", KernelBlock * _N_KINDS),
        ("do_step_time_s", c_double), ("exchange_time_s", c_double),
        ("do_steps_timed", c_int64), ("exchange_calls_timed", c_int64),
    ]


class KernelSignal(Structure):
    _fields_ = [
        ("kind", c_int32), ("interpolation", c_int32), ("slot", c_int64), ("position_slot", c_int64),
        ("n", c_int64), ("xs", POINTER(c_double)), ("vs", POINTER(c_double)), ("value", c_double),
    ]


class KernelPlan(Structure):
    _fields_ = [
        ("n_components", c_int32), ("gauss_seidel", c_int32), ("components", POINTER(KernelComponent)),
        ("n_signals", c_int32), ("signals", POINTER(KernelSignal)),
        ("real", POINTER(c_double)), ("integer", POINTER(c_int32)), ("boolean", POINTER(c_int32)),
        ("n_real", c_int64),
        ("scratch_real", POINTER(c_double)), ("scratch_int", POINTER(c_int32)), ("scratch_bool", POINTER(c_bool)),
        ("t0", c_double), ("h", c_double), ("n_steps", c_int64),
        ("decimation", c_int64), ("times", POINTER(c_double)),
        ("n_record", c_int64 * _N_KINDS), ("record_slots", POINTER(c_int64) * _N_KINDS), ("record", c_void_p * _N_KINDS),
        ("n_record_readers", c_int32), ("record_readers", POINTER(c_int32)),
        ("timing", c_int32),
    ]


MAX_WARNINGS = 16


class KernelWarning(Structure):
    _fields_ = [("component", c_int32), ("call", c_int32), ("time", c_double)]


class KernelState(Structure):
    _fields_ = [
        ("k_done", c_int64), ("row", c_int64),
        ("failure", c_int32), ("component", c_int32), ("call", c_int32), ("status", c_int32), ("time", c_double),
        ("n_warnings", c_int32), ("warnings_dropped", c_int64), ("warnings", KernelWarning * MAX_WARNINGS),
    ]


# ---------------------------------------------------------------------------------
# the library


def library_path() -> Path | None:
    """The built kernel: ``TRACTION_KERNEL`` (a file) if set, else next to this module,
    else in the installed package on ``sys.path`` (when this module is imported from a
    source checkout, as the tests do)."""
    env = os.environ.get("TRACTION_KERNEL")
    if env:
        path = Path(env).expanduser()
        return path if path.is_file() else None
    folders = [Path(__file__).resolve().parent]
    folders += [Path(entry or ".") / "orchestrator" / "native" for entry in sys.path]
    for folder in folders:
        for ext in _EXTENSIONS:
            candidate = folder / f"{LIBRARY_NAME}{ext}"
            if candidate.is_file():
                return candidate.resolve()
    return None


_LIBRARY: ctypes.CDLL | None = None


def load_library() -> ctypes.CDLL:
    """The kernel, loaded once; raises OSError when it is missing or of another layout."""
    global _LIBRARY
    if _LIBRARY is None:
        path = library_path()
        if path is None:
            raise OSError(f"the stepping kernel ({LIBRARY_NAME}) is not built: install the package with "
                          "'pip install .' or set TRACTION_KERNEL to the built library")
        # CDLL (not PyDLL): the GIL is released while a chunk runs; FMU log messages
        # come back into Python through ctypes callbacks, which take it again.
        lib = ctypes.CDLL(str(path))
        lib.kernel_abi_version.restype = c_int32
        lib.kernel_abi_version.argtypes = []
        if lib.kernel_abi_version() != ABI_VERSION:
            raise OSError(f"{path}: stepping kernel layout {lib.kernel_abi_version()}, this binding "
                          f"expects {ABI_VERSION}: rebuild the package")
        lib.kernel_struct_size.restype = c_int64
        lib.kernel_struct_size.argtypes = [c_int32]
        mirrors = (KernelBlock, KernelComponent, KernelSignal, KernelPlan, KernelState)
        for which, mirror in enumerate(mirrors):
            if lib.kernel_struct_size(which) != ctypes.sizeof(mirror):
                raise OSError(f"{path}: {mirror.__name__} is {lib.kernel_struct_size(which)} bytes in the "
                              f"kernel, {ctypes.sizeof(mirror)} in its binding: rebuild the package")
        lib.kernel_run.restype = c_int32
        lib.kernel_run.argtypes = [POINTER(KernelPlan), POINTER(KernelState), c_int64]
        lib.kernel_empty_interval_s.restype = c_double
        lib.kernel_empty_interval_s.argtypes = [c_int32]
        _LIBRARY = lib
    return _LIBRARY


#: the master algorithms the kernel steps (plain fixed-step Jacobi and Gauss-Seidel)
KERNEL_METHODS = ("jacobi", "gauss-seidel")


def coupling_reason(stepping) -> str | None:
    """Why the kernel cannot do this Stepping's coupling (None when it can): it calls
    set, doStep and get only, so neither the steps an iterative method repeats from
    saved FMU states nor the input slopes of extrapolation (set by Python wrappers of
    set_inputs and kept by ``stepping.after_step``)."""
    if stepping.method not in KERNEL_METHODS:
        return f"{stepping.method} repeats each step from saved FMU states"
    if stepping.after_step is not None:
        return "input extrapolation sets the inputs' slopes and keeps them in Python"
    return None


def unsupported_reason(stepping) -> str | None:
    """Why the kernel cannot step this Stepping (None when it can): a coupling it
    does not do (:func:`coupling_reason`), a component that is not stepped by plain
    FMI calls (Model Exchange), or no built kernel."""
    reason = coupling_reason(stepping)
    if reason is not None:
        return reason
    for entry in stepping.plan:
        if entry.calls is None:
            return f"{entry.name} is not a Co-Simulation FMU (a Model Exchange component is integrated by the master)"
    try:
        load_library()
    except OSError as e:
        return str(e)
    return None


# ---------------------------------------------------------------------------------
# the plan


def _pointer(array: np.ndarray, ctype):
    return array.ctypes.data_as(POINTER(ctype))


class NativeEngine:
    """An engine over a prepared ``orchestrator.master.Stepping`` (after the
    instances were initialized and row 0 recorded): builds the kernel's plan once,
    then each call ``engine(stepping, k_begin, k_end)`` runs those base steps in C.

    ``timing``: the kernel times doStep and the FMUs' set/get calls
    (:meth:`timing_breakdown_s`)."""

    def __init__(self, stepping, timing: bool = False):
        reason = coupling_reason(stepping)
        if reason is not None:
            raise ValueError(f"the native engine cannot step this run: {reason}")
        self.stepping = stepping
        self.calls: list[FmiCalls] = [entry.calls for entry in stepping.plan]
        self.names = [entry.name for entry in stepping.plan]
        self._keep: list = []  # every array the plan points into, alive as long as the plan
        plan = KernelPlan()
        plan.gauss_seidel = 1 if stepping.method == "gauss-seidel" else 0  # else Jacobi
        plan.t0, plan.h, plan.n_steps = stepping.start_s, stepping.step_s, stepping.n_steps
        plan.decimation = stepping.decimation
        plan.timing = 1 if timing else 0
        self._bind_buffers(plan)
        self._bind_components(plan)
        self._bind_signals(plan)
        self._bind_recording(plan)
        self.plan = plan
        self.state = KernelState()
        # what the clock reads for an empty interval, subtracted per timed call
        self._empty_interval_s = load_library().kernel_empty_interval_s(1000) if timing else 0.0

    # -- plan pieces ------------------------------------------------------------
    def _array(self, values, dtype) -> np.ndarray:
        array = np.ascontiguousarray(values, dtype=dtype)
        if array.size == 0:
            array = np.zeros(1, dtype=dtype)
        self._keep.append(array)
        return array

    def _bind_buffers(self, plan: KernelPlan) -> None:
        buffers = self.stepping.buffers
        for kind in KINDS:
            buffer = buffers[kind]
            if buffer.dtype != BUFFER_DTYPES[kind] or not buffer.flags.c_contiguous:
                raise TypeError(f"exchange buffer {kind} is {buffer.dtype}, the kernel needs contiguous "
                                f"{np.dtype(BUFFER_DTYPES[kind])}")
        plan.real = _pointer(buffers["real"], c_double)
        plan.integer = _pointer(buffers["integer"], c_int32)
        plan.boolean = _pointer(buffers["boolean"], c_int32)
        plan.n_real = len(self.stepping.layout.slot_names["real"])

    def _block(self, vrs: list[int], src=None, first: int = 0) -> KernelBlock:
        vr = self._array(vrs, np.uint32)
        block = KernelBlock(n=len(vrs), vr=_pointer(vr, c_uint32), first=first)
        if src is not None:
            block.src = _pointer(self._array(src, np.int64), c_int64)
        return block

    def _bind_components(self, plan: KernelPlan) -> None:
        layout = self.stepping.layout
        entries = self.stepping.plan
        components = (KernelComponent * max(1, len(entries)))()
        largest = 1
        for component, entry in zip(components, entries):
            calls = entry.calls
            component.fmi_version = calls.fmi_version
            component.step_multiple = entry.multiple
            component.instance = calls.instance
            component.do_step = calls.do_step
            for kind_index, kind in enumerate(KINDS):
                component.set[kind_index] = calls.setters[kind]
                component.get[kind_index] = calls.getters[kind]
                block = layout.components[entry.name].kinds[kind]
                component.inputs[kind_index] = self._block(block.input_vrs, src=block.input_slots)
                component.outputs[kind_index] = self._block(block.output_vrs, first=block.output_start)
                component.extras[kind_index] = self._block(block.extra_vrs, first=block.extra_start)
                largest = max(largest, len(block.input_vrs), len(block.output_vrs), len(block.extra_vrs))
        self._components = components
        plan.n_components = len(entries)
        plan.components = components
        plan.scratch_real = _pointer(self._array(np.zeros(largest), np.float64), c_double)
        plan.scratch_int = _pointer(self._array(np.zeros(largest), np.int32), c_int32)
        plan.scratch_bool = _pointer(self._array(np.zeros(largest), np.bool_), c_bool)
        # extras are read in the order of the Stepping's extra_getters (declaration order)
        position = {entry.name: i for i, entry in enumerate(entries)}
        readers = [position[name] for name, c in layout.components.items() if c.has_extra]
        plan.n_record_readers = len(readers)
        plan.record_readers = _pointer(self._array(readers, np.int32), c_int32)

    def _bind_signals(self, plan: KernelPlan) -> None:
        slots, tables = self.stepping.layout.signals, self.stepping.signal_tables
        if len(tables) != len(slots):
            raise ValueError(f"the Stepping has {len(tables)} signal tables for {len(slots)} signal slots")
        signals = (KernelSignal * max(1, len(slots)))()
        for signal, slot, table in zip(signals, slots, tables):
            signal.kind = _KIND_INDEX[slot.kind]
            signal.slot = slot.slot
            signal.position_slot = -1 if slot.position_slot is None else slot.position_slot
            signal.interpolation = _INTERPOLATION[table.interpolation]
            signal.value = table.value
            signal.n = len(table.breakpoints)
            if table.breakpoints:
                xs = self._array(table.breakpoints, np.float64)
                vs = self._array(table.values, np.float64)
                signal.xs, signal.vs = _pointer(xs, c_double), _pointer(vs, c_double)
        self._signals = signals
        plan.n_signals = len(slots)
        plan.signals = signals

    def _bind_recording(self, plan: KernelPlan) -> None:
        times = self.stepping.times
        if times.dtype != np.float64 or not times.flags.c_contiguous:
            raise TypeError("record times must be contiguous float64")
        plan.times = _pointer(times, c_double)
        for kind, _buffer, slots, rows in self.stepping.recorded:
            j = _KIND_INDEX[kind]
            if not rows.flags.c_contiguous or rows.dtype != BUFFER_DTYPES[kind]:
                raise TypeError(f"record array {kind} is {rows.dtype}, the kernel needs contiguous "
                                f"{np.dtype(BUFFER_DTYPES[kind])}")
            plan.n_record[j] = len(slots)
            plan.record_slots[j] = _pointer(self._array(slots, np.int64), c_int64)
            plan.record[j] = rows.ctypes.data

    # -- timing -----------------------------------------------------------------------
    @property
    def fmu_step_time_s(self) -> float:
        """Time spent inside the FMUs' doStep (when timing), less what the clock
        itself reads for each timed call."""
        return sum(self.step_times_s().values())

    @property
    def fmu_exchange_time_s(self) -> float:
        """Time spent inside the FMUs' set and get functions of the exchange (when
        timing), less what the clock reads for each timed call."""
        empty = self._empty_interval_s
        return sum(max(0.0, c.exchange_time_s - c.exchange_calls_timed * empty)
                   for c in self._components[: self.plan.n_components])

    @property
    def clock_time_s(self) -> float:
        """Time the timing itself took: two clock reads per timed call."""
        calls = sum(c.do_steps_timed + c.exchange_calls_timed for c in self._components[: self.plan.n_components])
        return 2.0 * calls * self._empty_interval_s

    def timing_breakdown_s(self) -> dict[str, float]:
        """Where a timed run's loop time went, apart from the kernel itself."""
        return {"doStep": self.fmu_step_time_s, "set/get": self.fmu_exchange_time_s, "clock": self.clock_time_s}

    def step_times_s(self) -> dict[str, float]:
        """Time inside doStep per component (when timing)."""
        empty = self._empty_interval_s
        return {name: max(0.0, c.do_step_time_s - c.do_steps_timed * empty)
                for name, c in zip(self.names, self._components)}

    # -- running ------------------------------------------------------------------------
    def __call__(self, stepping, k_begin: int, k_end: int) -> None:
        """Base steps k_begin .. k_end - 1 in pieces of about CHUNK_SECONDS; raises
        SimulationError as the Python engines do (stepping.k_done and .row then say
        what was done)."""
        if stepping is not self.stepping:
            raise ValueError("a NativeEngine steps the Stepping it was built from")
        lib = load_library()
        plan, state = ctypes.byref(self.plan), self.state
        state.k_done, state.row = stepping.k_done, stepping.row
        if state.k_done != k_begin:
            raise ValueError(f"chunk starts at step {k_begin}, but {state.k_done} steps are done")
        piece = self._piece
        while state.k_done < k_end:
            k_first = state.k_done
            started = time.perf_counter()
            failure = lib.kernel_run(plan, ctypes.byref(state), min(k_end, k_first + piece))
            elapsed = time.perf_counter() - started
            stepping.k_done, stepping.row = state.k_done, state.row
            self._log_warnings()
            if failure != FAILURE_OK:
                self._raise(failure)
            # the next piece takes about CHUNK_SECONDS at this piece's pace
            per_step = elapsed / max(1, state.k_done - k_first)
            piece = int(min(max(1000, CHUNK_SECONDS / max(per_step, 1e-9)), 10_000_000))
        self._piece = piece

    _piece = 1000  # steps in the first piece

    def _call_name(self, index: int, call: int) -> str:
        return _CALL_NAMES[self.calls[index].fmi_version][call]

    def _log_warnings(self) -> None:
        state = self.state
        for warning in state.warnings[: state.n_warnings]:
            self.calls[warning.component].check(1, self._call_name(warning.component, warning.call), warning.time)
        if state.warnings_dropped:
            log.warning("%d more Warning statuses in this stretch of the run were not logged one by one",
                        state.warnings_dropped)
        state.n_warnings = 0
        state.warnings_dropped = 0

    def _raise(self, failure: int) -> None:
        state = self.state
        if failure == FAILURE_NOT_FINITE:
            check_finite(self.stepping.layout, self.stepping.buffers, state.time)  # names the variable and raises
            raise SimulationError("master", "NaN/inf check", state.time, "a value is not finite")
        calls = self.calls[state.component]
        call = self._call_name(state.component, state.call)
        if failure == FAILURE_TERMINATE:
            raise SimulationError(calls.name, call, state.time, "the FMU asked to terminate the simulation")
        calls.check(state.status, call, state.time)  # raises with the FMU's last error message
        raise SimulationError(calls.name, call, state.time, f"returned status {state.status}")
