"""The Python stepping pass, written once: what every Python way of stepping a run
(the plain master, iterative coupling, step control) does in one communication step,
and the one chunker that runs any engine over a stretch of base steps.

A communication step is two calls:

* :func:`advance`: the components due at base step k advance from t (Jacobi: every
  one from the same exchanged values, then all their outputs are read;
  Gauss-Seidel: one after the other in stepping order, each publishing as soon as it
  stepped). A component with step multiple m is due at k = 0, m, 2m, ... (the
  :func:`step_schedule`) and advances over m base steps, or what is left of the run;
  its inputs are set only then and held in between (sample-and-hold).
* the finisher (:func:`step_finisher`): the signals at the step's end, on a
  recording step the recorded extras, the NaN/inf stop over the exchanged values,
  then the row.

``orchestrator/native/kernel.c`` is the only other copy of this pass: the compiled
engine, expression for expression the same arithmetic, so both engines give the same
results bit for bit (tests/orchestrator/test_engines.py).

Engines: a function ``engine(stepping, k_begin, k_end)`` runs base steps ``k_begin``
to ``k_end - 1`` of a prepared :class:`Stepping` and leaves ``stepping.k_done`` and
``stepping.row`` as the steps done and rows recorded. :func:`python_steps` is the
plain one; :func:`run_in_chunks` calls any engine chunk after chunk.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import interruption
from .errors import Interrupted
from .exchange import ExchangeLayout, check_finite
from .progress import progress_meter
from .signals import SignalTable, SignalWriter

#: Wall time of one chunk of steps: how late a run reacts to a stop request, and how
#: often the progress bar and the compiled engine's log of FMU warnings catch up.
CHUNK_WALL_S = 0.1
#: Wall time per base step assumed before the first chunk when the system gives no
#: estimate [s]
FIRST_PACE_S = 5e-5
#: Show the progress bar on runs expected to take longer than this [s] or on runs
#: of at least BAR_MIN_STEPS steps.
BAR_AFTER_S = 3.0
BAR_MIN_STEPS = 20000


@dataclass
class StepEntry:
    """One component in the stepping loop."""

    multiple: int                       # step multiple m
    set_inputs: Callable[[float], None]
    do_step: Callable[[float, float], None]
    get_outputs: Callable[[float], None]
    name: str = ""                      # the component
    calls: object | None = None         # its FMI functions (orchestrator.adapters.FmiCalls), for a compiled engine
    save_state: Callable[[float], None] | None = None     # rollback (orchestrator.iterative, .stepcontrol)
    restore_state: Callable[[float], None] | None = None


def step_schedule(plan: list[StepEntry]) -> list[list[tuple[int, StepEntry]]]:
    """(step multiple, entry) of the components due at base step k, indexed by k
    modulo the least common multiple of the step multiples: a component with multiple
    m is due at k = 0, m, 2m, ... (in plan order)."""
    multiples = [entry.multiple for entry in plan]
    period = math.lcm(*multiples) if multiples else 1
    return [[(m, entry) for m, entry in zip(multiples, plan) if k % m == 0] for k in range(period)]


#: (step multiple, set_inputs, do_step, get_outputs) of a component due: the pass
#: unpacks plain tuples (faster than attribute access, 10^6 times)
DueComponent = tuple[int, Callable[[float], None], Callable[[float, float], None], Callable[[float], None]]


def advance(due: list[DueComponent], k: int, n: int, t: float, t_next: float, h: float,
            gauss_seidel: bool) -> None:
    """The components due at base step k of n advance from t and publish their
    outputs at t_next: each over (m if k + m <= n else n - k) base steps of h, with its
    inputs set at t and held over that step. Gauss-Seidel: each sets, steps and
    publishes in turn; Jacobi: all set and step, then all publish."""
    if gauss_seidel:
        for m, set_inputs, do_step, get_outputs in due:
            set_inputs(t)
            do_step(t, (m if k + m <= n else n - k) * h)
            get_outputs(t_next)
        return
    for m, set_inputs, do_step, _ in due:
        set_inputs(t)
        do_step(t, (m if k + m <= n else n - k) * h)
    for _, _, _, get_outputs in due:
        get_outputs(t_next)


@dataclass
class Stepping:
    """A run prepared for stepping: what an engine reads and advances."""

    layout: ExchangeLayout
    buffers: dict[str, np.ndarray]
    plan: list[StepEntry]
    signals: list[SignalWriter]
    start_s: float
    step_s: float
    n_steps: int
    decimation: int
    times: np.ndarray
    recorded: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]  # (kind, buffer, slots, rows)
    extra_getters: list[Callable[[float], None]]
    signal_tables: list[SignalTable] = field(default_factory=list)  # per layout.signals entry
    method: str = "jacobi"               # the scenario's method ("jacobi", "gauss-seidel", or an iterative one)
    gauss_seidel: bool = False           # the method's pass is Gauss-Seidel (else Jacobi)
    k_done: int = 0
    row: int = 0
    schedule: list[list[StepEntry]] = field(default_factory=list)     # the entries due, by k modulo its length
    due: list[list[DueComponent]] = field(default_factory=list)       # the same, as advance() takes them
    finish_step: Callable[[int, float], None] | None = None
    after_step: Callable[[float], None] | None = None   # e.g. the extrapolation's slopes, at t_next

    def __post_init__(self):
        schedule = step_schedule(self.plan)
        self.schedule = [[entry for _, entry in due] for due in schedule]
        self.due = [[(m, e.set_inputs, e.do_step, e.get_outputs) for m, e in due] for due in schedule]
        self.finish_step = step_finisher(self)

    def record(self, t: float) -> None:
        """Read the recorded extras at time t, then store the recorded columns as the next row."""
        self.read_extras(t)
        self.store_row(t)

    def read_extras(self, t: float) -> None:
        for get_extra in self.extra_getters:
            get_extra(t)

    def store_row(self, t: float) -> None:
        self.times[self.row] = t
        for _, buffer, slots, rows in self.recorded:
            np.take(buffer, slots, out=rows[self.row])
        self.row += 1


def step_finisher(run: Stepping, store: Callable[[float], None] | None = None) -> Callable[[int, float], None]:
    """finish_step(k_done, t_next), after base step k_done - 1: the ``after_step``
    hook (input extrapolation's slopes), the signals at t_next; every ``decimation``
    steps and at the end, the recorded extras; the NaN stop (over the exchanged values,
    and on a recorded step over the extras just read, so no row holds a NaN); then
    ``run.k_done`` and the row.

    ``store(t_next)``: what records instead of the run's next row (step control
    interpolates the rows of the fixed grid from both ends of every accepted step);
    then every step is a recording one."""
    layout, buffers, signals = run.layout, run.buffers, run.signals
    real = buffers["real"]
    real_exchanged = real[: len(layout.slot_names["real"])]
    decimation, n_steps, read_extras = run.decimation, run.n_steps, run.read_extras
    every_step = store is not None
    store = store or run.store_row
    after_step = run.after_step

    def finish_step(k_done: int, t_next: float) -> None:
        if after_step is not None:
            after_step(t_next)
        for function, slot, buffer, position_slot in signals:
            buffer[slot] = function(t_next if position_slot is None else real[position_slot])
        recording = every_step or k_done % decimation == 0 or k_done == n_steps
        if recording:
            read_extras(t_next)
        total = real_exchanged.sum()
        if total - total != 0.0:  # NaN or inf somewhere in the exchanged values
            check_finite(layout, buffers, t_next)
        run.k_done = k_done
        if recording:
            store(t_next)
    return finish_step


def python_steps(run: Stepping, k_begin: int, k_end: int) -> None:
    """The Python engine of the plain methods: base steps k_begin .. k_end - 1, each
    advanced and finished."""
    t0, h, n, schedule, finish = run.start_s, run.step_s, run.n_steps, run.due, run.finish_step
    gauss_seidel = run.gauss_seidel
    period = len(schedule)
    for k in range(k_begin, k_end):
        t_next = t0 + (k + 1) * h
        advance(schedule[k % period], k, n, t0 + k * h, t_next, h, gauss_seidel)
        finish(k + 1, t_next)


Engine = Callable[[Stepping, int, int], None]


def run_in_chunks(stepping: Stepping, engine: Engine, k_end: int, progress: bool = False,
                  expected_wall_s: float = 0.0) -> None:
    """Base steps from ``stepping.k_done`` to ``k_end`` by ``engine``, in chunks of about
    CHUNK_WALL_S of wall time at the pace of the chunk before (the system's estimate
    before the first one; at most 1/200 of the run when a progress bar is shown);
    between chunks a stop request (SIGINT/SIGTERM, :mod:`orchestrator.interruption`)
    ends the run. The one place that decides how long a chunk is, for every engine."""
    n_steps, k_begin = stepping.n_steps, stepping.k_done
    n_here = k_end - k_begin
    show_bar = progress and (n_here >= BAR_MIN_STEPS or expected_wall_s * n_here / max(1, n_steps) > BAR_AFTER_S)
    bar = progress_meter(n_here, "step", "simulating", time_per_unit_s=stepping.step_s,
                         start_time_s=stepping.start_s + k_begin * stepping.step_s) if show_bar else None
    longest = max(1, n_steps // 200) if bar is not None else max(1, n_here)
    pace_s = expected_wall_s / n_steps if expected_wall_s > 0 else FIRST_PACE_S
    k = k_begin
    try:
        while k < k_end:
            if interruption.requested() is not None:
                raise Interrupted(interruption.requested())
            k_stop = min(k_end, k + max(1, min(longest, int(CHUNK_WALL_S / pace_s))))
            started = time.perf_counter()
            engine(stepping, k, k_stop)
            pace_s = max(time.perf_counter() - started, 1e-9) / (k_stop - k)
            if bar is not None:
                bar.update(k_stop - k)
            k = k_stop
    finally:
        if bar is not None:
            bar.close()
