"""What the stepping kernel can step, and the kernel's plan of a Stepping.

The plan (``KernelPlan``, :mod:`.binding`) holds the components in stepping order with
their step multiples, the instance pointers and FMI function addresses of their
adapters (:class:`~orchestrator.adapters.FmiCalls`), per component and kind the input
value references with the buffer slots they are gathered from and the output value
references with the first slot of their block, the signal tables, the recorded slots
and the recorded extras; it points into the Stepping's buffers and into arrays it
keeps alive itself, and the groups of components its threads step
(:mod:`.threads`)."""
from __future__ import annotations

import ctypes
import os
import weakref
from ctypes import c_bool, c_double, c_int32, c_int64, c_uint32

import numpy as np

from ..exchange import BUFFER_DTYPES
from .binding import (INTERPOLATION_CODES, KIND_INDEX, KINDS, KernelBlock, KernelComponent, KernelPlan, KernelSignal,
                      load_library, pointer_to)
from .threads import group_boundaries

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


class NativePlan:
    """The kernel's plan of a prepared ``orchestrator.stepping.Stepping``, built once,
    with every array it points into (kept alive as long as the plan).

    ``timing``: the kernel times doStep and the FMUs' set/get calls. ``threads``: the
    threads that step it (:func:`.threads.thread_count` decides; more than one only
    under Jacobi); their workers run from :meth:`start_threads` to :meth:`stop_threads`."""

    def __init__(self, stepping, timing: bool = False, threads: int = 1):
        reason = coupling_reason(stepping)
        if reason is not None:
            raise ValueError(f"the native engine cannot step this run: {reason}")
        self.stepping = stepping
        self._keep: list = []  # every array the plan points into, alive as long as the plan
        plan = KernelPlan()
        plan.gauss_seidel = 1 if stepping.gauss_seidel else 0  # else Jacobi
        plan.t0, plan.h, plan.n_steps = stepping.start_s, stepping.step_s, stepping.n_steps
        plan.decimation = stepping.decimation
        plan.timing = 1 if timing else 0
        self._bind_buffers(plan)
        self._bind_components(plan)
        self._bind_signals(plan)
        self._bind_recording(plan)
        self._bind_groups(plan, 1 if stepping.gauss_seidel else threads)
        self.plan = plan
        self._stop = None

    def _bind_groups(self, plan: KernelPlan, threads: int) -> None:
        bounds = group_boundaries([entry.multiple for entry in self.stepping.plan], threads)
        plan.n_threads = len(bounds) - 1
        plan.group_first = pointer_to(self._array(bounds, np.int32), c_int32)

    @property
    def n_threads(self) -> int:
        return self.plan.n_threads

    def start_threads(self) -> None:
        """Starts the plan's worker threads (none for one thread); OSError when the
        system does not give them."""
        if self.plan.n_threads <= 1 or self._stop is not None:
            return
        lib = load_library()
        error = lib.kernel_threads_start(ctypes.byref(self.plan))
        if error:
            raise OSError(error, f"the stepping kernel could not start {self.plan.n_threads - 1} worker threads: "
                                 f"{os.strerror(error)}")
        # the workers are stopped when the plan goes, if nobody stopped them before
        self._stop = weakref.finalize(self, lib.kernel_threads_stop, ctypes.byref(self.plan))

    def stop_threads(self) -> None:
        """Stops and joins the worker threads (nothing when none run)."""
        if self._stop is not None:
            self._stop()
            self._stop = None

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
        plan.real = pointer_to(buffers["real"], c_double)
        plan.integer = pointer_to(buffers["integer"], c_int32)
        plan.boolean = pointer_to(buffers["boolean"], c_int32)
        plan.n_real = len(self.stepping.layout.slot_names["real"])

    def _block(self, vrs: list[int], src=None, first: int = 0) -> KernelBlock:
        vr = self._array(vrs, np.uint32)
        block = KernelBlock(n=len(vrs), vr=pointer_to(vr, c_uint32), first=first)
        if src is not None:
            block.src = pointer_to(self._array(src, np.int64), c_int64)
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
        self.components = components
        plan.n_components = len(entries)
        plan.components = components
        plan.scratch_size = largest
        plan.scratch_real = pointer_to(self._array(np.zeros(largest), np.float64), c_double)
        plan.scratch_int = pointer_to(self._array(np.zeros(largest), np.int32), c_int32)
        plan.scratch_bool = pointer_to(self._array(np.zeros(largest), np.bool_), c_bool)
        # extras are read in the order of the Stepping's extra_getters (declaration order)
        position = {entry.name: i for i, entry in enumerate(entries)}
        readers = [position[name] for name, c in layout.components.items() if c.has_extra]
        plan.n_record_readers = len(readers)
        plan.record_readers = pointer_to(self._array(readers, np.int32), c_int32)

    def _bind_signals(self, plan: KernelPlan) -> None:
        slots, tables = self.stepping.layout.signals, self.stepping.signal_tables
        if len(tables) != len(slots):
            raise ValueError(f"the Stepping has {len(tables)} signal tables for {len(slots)} signal slots")
        signals = (KernelSignal * max(1, len(slots)))()
        for signal, slot, table in zip(signals, slots, tables):
            signal.kind = KIND_INDEX[slot.kind]
            signal.slot = slot.slot
            signal.position_slot = -1 if slot.position_slot is None else slot.position_slot
            signal.interpolation = INTERPOLATION_CODES[table.interpolation]
            signal.value = table.value
            signal.n = len(table.breakpoints)
            if table.breakpoints:
                xs = self._array(table.breakpoints, np.float64)
                vs = self._array(table.values, np.float64)
                signal.xs, signal.vs = pointer_to(xs, c_double), pointer_to(vs, c_double)
        self.signals = signals
        plan.n_signals = len(slots)
        plan.signals = signals

    def _bind_recording(self, plan: KernelPlan) -> None:
        times = self.stepping.times
        if times.dtype != np.float64 or not times.flags.c_contiguous:
            raise TypeError("record times must be contiguous float64")
        plan.times = pointer_to(times, c_double)
        for kind, _buffer, slots, rows in self.stepping.recorded:
            j = KIND_INDEX[kind]
            if not rows.flags.c_contiguous or rows.dtype != BUFFER_DTYPES[kind]:
                raise TypeError(f"record array {kind} is {rows.dtype}, the kernel needs contiguous "
                                f"{np.dtype(BUFFER_DTYPES[kind])}")
            plan.n_record[j] = len(slots)
            plan.record_slots[j] = pointer_to(self._array(slots, np.int64), c_int64)
            plan.record[j] = rows.ctypes.data
