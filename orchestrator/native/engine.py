"""The native engine: a Stepping's base steps run by the compiled kernel.

Called as an engine, ``engine(stepping, k_begin, k_end)``, it runs those steps in one
call of the kernel (gather inputs, set, doStep, get outputs, signals, the NaN/inf
check, recording; :func:`orchestrator.stepping.run_in_chunks` decides how many steps
a call takes, so that Python sees Ctrl-C and logs the FMUs' Warning statuses in
between), and leaves ``stepping.k_done`` and ``stepping.row`` as the Python engine
does; after a failure it raises the same :class:`~orchestrator.errors.SimulationError`
as it does.
"""
from __future__ import annotations

import ctypes
import logging

from ..adapters import FmiCalls
from ..errors import SimulationError
from ..exchange import check_finite
from .binding import CALL_NAMES, FAILURE_NOT_FINITE, FAILURE_OK, FAILURE_TERMINATE, KernelState, load_library
from .plan import NativePlan

#: the package's logger: the native engine's messages under one name
log = logging.getLogger("orchestrator.native")


class NativeEngine:
    """An engine over a prepared ``orchestrator.stepping.Stepping`` (after the
    instances were initialized and row 0 recorded): builds the kernel's plan once
    (:class:`~orchestrator.native.plan.NativePlan`), then each call
    ``engine(stepping, k_begin, k_end)`` runs those base steps in C.

    ``timing``: the kernel times doStep and the FMUs' set/get calls
    (:meth:`timing_breakdown_s`). ``threads``: how many threads step each Jacobi
    macro step (:mod:`.threads`); their workers run until :meth:`close`."""

    def __init__(self, stepping, timing: bool = False, threads: int = 1):
        self.native_plan = NativePlan(stepping, timing, threads)
        self.native_plan.start_threads()
        self.stepping = stepping
        self.calls: list[FmiCalls] = [entry.calls for entry in stepping.plan]
        self.names = [entry.name for entry in stepping.plan]
        self.plan = self.native_plan.plan
        self._components = self.native_plan.components   # the kernel's per-component records (and timings)
        self.state = KernelState()
        # what the clock reads for an empty interval, subtracted per timed call
        self._empty_interval_s = load_library().kernel_empty_interval_s(1000) if timing else 0.0

    @property
    def n_threads(self) -> int:
        """The threads that step each macro step."""
        return self.native_plan.n_threads

    def close(self) -> None:
        """Stops the worker threads (the engine steps no more after this)."""
        self.native_plan.stop_threads()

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
        """Base steps k_begin .. k_end - 1 in one kernel call; raises SimulationError as
        the Python engine does (stepping.k_done and .row then say what was done)."""
        if stepping is not self.stepping:
            raise ValueError("a NativeEngine steps the Stepping it was built from")
        state = self.state
        state.k_done, state.row = stepping.k_done, stepping.row
        if state.k_done != k_begin:
            raise ValueError(f"chunk starts at step {k_begin}, but {state.k_done} steps are done")
        failure = load_library().kernel_run(ctypes.byref(self.plan), ctypes.byref(state), k_end)
        stepping.k_done, stepping.row = state.k_done, state.row
        self._log_warnings()
        if failure != FAILURE_OK:
            self._raise(failure)

    def _call_name(self, index: int, call: int) -> str:
        return CALL_NAMES[self.calls[index].fmi_version][call]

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
