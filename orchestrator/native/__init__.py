"""The native engine: the master's stepping pass run by a compiled kernel.

The master (:mod:`orchestrator.master`) stays in Python: it instantiates and
initializes the FMUs, lays out the exchange buffers (:mod:`orchestrator.exchange`),
decides what is recorded and prepares a ``Stepping`` (:mod:`orchestrator.stepping`).
The kernel (``kernel.c``, built by the same CMake project as the FMUs and loaded with
ctypes) runs it, in three modules by job:

* :mod:`.binding`: the ctypes mirrors of the kernel's structs and codes, and the
  library, loaded once with its layout checked;
* :mod:`.plan`: what the kernel can step (:func:`coupling_reason`,
  :func:`unsupported_reason`) and the kernel's plan of a Stepping, built once;
* :mod:`.threads`: how many threads step a Jacobi macro step and which components
  each steps;
* :mod:`.engine`: :class:`NativeEngine`, which runs chunks of base steps in the kernel
  and turns its failures into the Python engine's errors.

The kernel's arithmetic is the Python pass's (:func:`orchestrator.stepping.advance`
and the finisher), expression for expression, so both engines give the same results
bit for bit (tests/orchestrator/test_engines.py).
"""
from __future__ import annotations

from .binding import ABI_VERSION, LIBRARY_NAME, MAX_THREADS, MAX_WARNINGS, library_path, load_library
from .engine import NativeEngine
from .plan import KERNEL_METHODS, NativePlan, coupling_reason, unsupported_reason
from .threads import MIN_COMPONENTS_PER_THREAD, check_threads, default_threads, thread_count

__all__ = ["ABI_VERSION", "KERNEL_METHODS", "LIBRARY_NAME", "MAX_THREADS", "MAX_WARNINGS", "MIN_COMPONENTS_PER_THREAD",
           "NativeEngine", "NativePlan", "check_threads", "coupling_reason", "default_threads", "library_path",
           "load_library", "thread_count", "unsupported_reason"]
