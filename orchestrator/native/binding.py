"""The stepping kernel's binding: the ctypes mirrors of the C structs of
``kernel.h``, field for field, the kernel's codes, and the library, found and loaded
once with its layout checked against these mirrors."""
from __future__ import annotations

import ctypes
import os
import sys
from ctypes import POINTER, Structure, c_bool, c_double, c_int32, c_int64, c_uint32, c_void_p
from pathlib import Path

import numpy as np

#: The kernel library's file name, without the platform's extension.
LIBRARY_NAME = "traction_kernel"
_EXTENSIONS = (".so", ".dylib", ".dll")
#: KERNEL_ABI_VERSION of kernel.c: the struct layout below.
ABI_VERSION = 3

#: the value kinds, in the order of the kernel's per-kind arrays
KINDS = ("real", "integer", "boolean")
KIND_INDEX = {k: i for i, k in enumerate(KINDS)}
#: KernelSignal.interpolation of each signal table interpolation
INTERPOLATION_CODES = {"constant": 0, "step": 1, "linear": 2}

# KernelState.failure and .call (kernel.h)
FAILURE_OK, FAILURE_FMI_STATUS, FAILURE_TERMINATE, FAILURE_NOT_FINITE = 0, 1, 2, 3
CALL_SET, CALL_GET, CALL_DO_STEP = 1, 2, 3
#: the FMI function behind each KernelState.call, per FMI version
CALL_NAMES = {
    2: {CALL_SET: "fmi2Set (inputs)", CALL_GET: "fmi2Get (outputs)", CALL_DO_STEP: "fmi2DoStep"},
    3: {CALL_SET: "fmi3Set (inputs)", CALL_GET: "fmi3Get (outputs)", CALL_DO_STEP: "fmi3DoStep"},
}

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
        ("n_threads", c_int32), ("group_first", POINTER(c_int32)), ("scratch_size", c_int64),
        ("workers", c_void_p),
    ]


MAX_WARNINGS = 16
#: KERNEL_MAX_THREADS: the most threads a plan is stepped by
MAX_THREADS = 64


class KernelWarning(Structure):
    _fields_ = [("component", c_int32), ("call", c_int32), ("time", c_double)]


class KernelState(Structure):
    _fields_ = [
        ("k_done", c_int64), ("row", c_int64),
        ("failure", c_int32), ("component", c_int32), ("call", c_int32), ("status", c_int32), ("time", c_double),
        ("n_warnings", c_int32), ("warnings_dropped", c_int64), ("warnings", KernelWarning * MAX_WARNINGS),
    ]


def pointer_to(array: np.ndarray, ctype):
    """A ctypes pointer to the first element of a contiguous numpy array."""
    return array.ctypes.data_as(POINTER(ctype))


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
        lib.kernel_threads_start.restype = c_int32
        lib.kernel_threads_start.argtypes = [POINTER(KernelPlan)]
        lib.kernel_threads_stop.restype = None
        lib.kernel_threads_stop.argtypes = [POINTER(KernelPlan)]
        lib.kernel_empty_interval_s.restype = c_double
        lib.kernel_empty_interval_s.argtypes = [c_int32]
        _LIBRARY = lib
    return _LIBRARY
