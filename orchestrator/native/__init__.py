"""The native engine: the master's macro-step loop run by a compiled kernel.

The master (:mod:`orchestrator.master`) stays in Python: it instantiates and
initializes the FMUs, lays out the exchange buffers and decides what is recorded.
This module turns that layout into a *plan* for the C kernel (``kernel.c``, built by
the same CMake project as the FMUs and loaded with ctypes): the components in
stepping order with their step multiples, the FMI function pointers resolved once,
per component and kind the input value references with the buffer slots they are
gathered from and the output value references with the first slot of their block,
the signal tables, and the recorded slots. The kernel then runs chunks of macro steps
(gather inputs, set, doStep, get outputs, signals, the NaN/inf check, recording);
between chunks Python updates the progress bar and sees Ctrl-C, and after a failure
it raises the same :class:`~orchestrator.master.SimulationError` as the Python loop.

The kernel's arithmetic is the Python loop's, expression for expression, so both
engines give the same results bit for bit (tests/test_engines.py).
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
#: FMI function names per version and kind: (setter, getter).
_ACCESSORS = {
    2: {"real": ("fmi2SetReal", "fmi2GetReal"), "integer": ("fmi2SetInteger", "fmi2GetInteger"),
        "boolean": ("fmi2SetBoolean", "fmi2GetBoolean")},
    3: {"real": ("fmi3SetFloat64", "fmi3GetFloat64"), "integer": ("fmi3SetInt32", "fmi3GetInt32"),
        "boolean": ("fmi3SetBoolean", "fmi3GetBoolean")},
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


def unsupported_reason(system) -> str | None:
    """Why the kernel cannot step this system (None when it can)."""
    for name, comp in system.components.items():
        if comp.interface != "cs":
            return f"{name} is a Model Exchange component (integrated by the Python master)"
        if comp.fmi_major not in (2, 3):
            return f"{name} is FMI {comp.fmi_major}"
    try:
        load_library()
    except OSError as e:
        return str(e)
    return None


#: The engines Master.run steps with.
ENGINES = ("native", "python")


def check_engine(engine: str) -> None:
    """Raises ValueError for an engine name other than ENGINES."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be 'native' or 'python', not {engine!r}")


def engine_for(system, engine: str) -> str:
    """The engine that will step the system: ``native`` when asked for and possible,
    else ``python`` (with one log line saying why)."""
    check_engine(engine)
    if engine == "python":
        return engine
    reason = unsupported_reason(system)
    if reason is not None:
        log.info("native engine not used: %s; stepping with the Python engine", reason)
        return "python"
    return "native"


# ---------------------------------------------------------------------------------
# the plan


def _address(fn) -> int:
    """Address of an fmpy ctypes function object."""
    return ctypes.cast(fn, c_void_p).value


def _pointer(array: np.ndarray, ctype):
    return array.ctypes.data_as(POINTER(ctype))


class NativeStepper:
    """Runs Master.run's macro-step loop in the kernel, on the master's own layout.

    Built after ``Master.initialize`` (the instances exist, the buffers hold the
    initial values) and after row 0 was recorded: ``order`` is the stepping order
    (component names), ``times`` and ``groups`` are Master.run's record arrays
    (``(kind, buffer, slots, array)`` per recorded kind)."""

    def __init__(self, master, order: list[str], times: np.ndarray, groups: list, row: int, timing: bool):
        self.master = master
        self.order = order
        self.instances = [master.instances[name] for name in order]
        self.k_done = 0
        self.row = row
        self._keep: list = []  # every array the plan points into, alive as long as the plan
        scenario = master.sc
        plan = KernelPlan()
        plan.gauss_seidel = 1 if scenario.method == "gauss-seidel" else 0
        plan.t0, plan.h, plan.n_steps = scenario.start_time_s, scenario.step_s, scenario.n_steps
        plan.decimation = scenario.decimation
        plan.timing = 1 if timing else 0
        self._bind_buffers(plan)
        self._bind_components(plan)
        self._bind_signals(plan)
        self._bind_recording(plan, times, groups)
        self.plan = plan
        self.state = KernelState(k_done=0, row=row)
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
        buffers = self.master.buffers
        for kind, dtype in (("real", np.float64), ("integer", np.int32), ("boolean", np.int32)):
            buf = buffers[kind]
            if buf.dtype != dtype or not buf.flags.c_contiguous:
                raise TypeError(f"exchange buffer {kind} is {buf.dtype}, the kernel needs contiguous {np.dtype(dtype)}")
        plan.real = _pointer(buffers["real"], c_double)
        plan.integer = _pointer(buffers["integer"], c_int32)
        plan.boolean = _pointer(buffers["boolean"], c_int32)
        plan.n_real = len(self.master.slots.names["real"])

    def _block(self, vrs: list[int], src=None, first: int = 0) -> KernelBlock:
        vr = self._array(vrs, np.uint32)
        block = KernelBlock(n=len(vrs), vr=_pointer(vr, c_uint32), first=first)
        if src is not None:
            block.src = _pointer(self._array(src, np.int64), c_int64)
        return block

    def _bind_components(self, plan: KernelPlan) -> None:
        master = self.master
        components = (KernelComponent * len(self.order))()
        largest = 1
        for component, name, inst in zip(components, self.order, self.instances):
            version = inst.comp.fmi_major
            functions = inst.f  # fmpy's ctypes functions of this instance
            component.fmi_version = version
            component.step_multiple = inst.comp.step_multiple
            component.instance = inst.c
            component.do_step = _address(functions["fmi2DoStep" if version == 2 else "fmi3DoStep"])
            for kind_index, kind in enumerate(KINDS):
                setter, getter = _ACCESSORS[version][kind]
                component.set[kind_index] = _address(functions[setter])
                component.get[kind_index] = _address(functions[getter])
                inputs, sources = master.in_sources[name][kind]
                component.inputs[kind_index] = self._block([v.vr for v in inputs], src=sources)
                first, outputs = master.out_offsets[name][kind]
                component.outputs[kind_index] = self._block([v.vr for v in outputs], first=first)
                first, extras = master.extra_offsets[name][kind]
                component.extras[kind_index] = self._block([v.vr for v in extras], first=first)
                largest = max(largest, len(inputs), len(outputs), len(extras))
        self._components = components
        plan.n_components = len(self.order)
        plan.components = components
        plan.scratch_real = _pointer(self._array(np.zeros(largest), np.float64), c_double)
        plan.scratch_int = _pointer(self._array(np.zeros(largest), np.int32), c_int32)
        plan.scratch_bool = _pointer(self._array(np.zeros(largest), np.bool_), c_bool)
        # extras are read in the order of Master.run's extra_getters (the components' order)
        position = {name: i for i, name in enumerate(self.order)}
        readers = [position[name] for name in master.system.components if master.has_extra[name]]
        plan.n_record_readers = len(readers)
        plan.record_readers = _pointer(self._array(readers, np.int32), c_int32)

    def _bind_signals(self, plan: KernelPlan) -> None:
        master = self.master
        feeds = master.system.signals
        signals = (KernelSignal * max(1, len(feeds)))()
        for signal, feed, slot in zip(signals, feeds, master.signal_slots):
            spec = feed.spec
            signal.kind = _KIND_INDEX[feed.kind]
            signal.slot = slot
            signal.position_slot = master.slots.index[feed.position.ref][1] if feed.position is not None else -1
            if spec.kind == "constant":
                signal.interpolation = _INTERPOLATION["constant"]
                signal.value = float(spec.value)
                signal.n = 0
            else:
                signal.interpolation = _INTERPOLATION[spec.interpolation]
                xs = self._array([float(x) for x in spec.breakpoints], np.float64)
                vs = self._array([float(v) for v in spec.values], np.float64)
                signal.n = len(spec.breakpoints)
                signal.xs, signal.vs = _pointer(xs, c_double), _pointer(vs, c_double)
        self._signals = signals
        plan.n_signals = len(feeds)
        plan.signals = signals

    def _bind_recording(self, plan: KernelPlan, times: np.ndarray, groups: list) -> None:
        if times.dtype != np.float64 or not times.flags.c_contiguous:
            raise TypeError("record times must be contiguous float64")
        plan.times = _pointer(times, c_double)
        for kind, _buffer, slots, array in groups:
            j = _KIND_INDEX[kind]
            if not array.flags.c_contiguous or array.dtype != (np.float64 if kind == "real" else np.int32):
                raise TypeError(f"record array {kind} is {array.dtype}, not contiguous float64/int32")
            plan.n_record[j] = len(slots)
            plan.record_slots[j] = _pointer(self._array(slots, np.int64), c_int64)
            plan.record[j] = array.ctypes.data

    # -- running --------------------------------------------------------------------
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
        return sum(max(0.0, c.exchange_time_s - c.exchange_calls_timed * empty) for c in self._components)

    @property
    def clock_time_s(self) -> float:
        """Time the timing itself took: two clock reads per timed call."""
        calls = sum(c.do_steps_timed + c.exchange_calls_timed for c in self._components)
        return 2.0 * calls * self._empty_interval_s

    def timing_breakdown_s(self) -> dict[str, float]:
        """Where a timed run's loop time went, apart from the kernel itself."""
        return {"doStep": self.fmu_step_time_s, "set/get": self.fmu_exchange_time_s, "clock": self.clock_time_s}

    def step_times_s(self) -> dict[str, float]:
        """Time inside doStep per component (when timing)."""
        empty = self._empty_interval_s
        return {name: max(0.0, c.do_step_time_s - c.do_steps_timed * empty)
                for name, c in zip(self.order, self._components)}

    def run(self, bar=None) -> None:
        """Steps to the end of the run in chunks of about CHUNK_SECONDS; raises
        SimulationError (after which k_done and row say what was done)."""
        lib = load_library()
        plan, state = ctypes.byref(self.plan), self.state
        n_steps = self.plan.n_steps
        chunk = 1000
        while state.k_done < n_steps:
            k_begin = state.k_done
            started = time.perf_counter()
            failure = lib.kernel_run(plan, ctypes.byref(state), min(n_steps, k_begin + chunk))
            elapsed = time.perf_counter() - started
            self.k_done, self.row = state.k_done, state.row
            self._log_warnings()
            if bar is not None:
                bar.update(state.k_done - k_begin)
            if failure != FAILURE_OK:
                self._raise(failure)
            # the next chunk takes about CHUNK_SECONDS at this chunk's pace
            per_step = elapsed / max(1, state.k_done - k_begin)
            chunk = int(min(max(1000, CHUNK_SECONDS / max(per_step, 1e-9)), 10_000_000))

    def _log_warnings(self) -> None:
        state = self.state
        for w in state.warnings[: state.n_warnings]:
            inst = self.instances[w.component]
            inst.check(1, _CALL_NAMES[inst.comp.fmi_major][w.call], w.time)
        if state.warnings_dropped:
            log.warning("%d more Warning statuses in this stretch of the run were not logged one by one",
                        state.warnings_dropped)
        state.n_warnings = 0
        state.warnings_dropped = 0

    def _raise(self, failure: int) -> None:
        from ..master import SimulationError

        state = self.state
        if failure == FAILURE_NOT_FINITE:
            self.master._check_finite(state.time)  # names the variable and raises
            raise SimulationError("master", "NaN/inf check", state.time, "a value is not finite")
        inst = self.instances[state.component]
        call = _CALL_NAMES[inst.comp.fmi_major][state.call]
        if failure == FAILURE_TERMINATE:
            raise SimulationError(inst.name, call, state.time, "the FMU asked to terminate the simulation")
        inst.check(state.status, call, state.time)  # raises with the FMU's last error message
        raise SimulationError(inst.name, call, state.time, f"returned status {state.status}")
