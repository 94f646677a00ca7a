"""The master algorithm: open the instances, initialize them, and step them.

Design for speed (the loop runs 10^5 to 10^6 macro steps):

* All exchanged values live in three flat numpy buffers (Real, Integer, Boolean) laid
  out by :mod:`orchestrator.exchange`: every component's outputs occupy one contiguous
  block, and the ctypes array an FMI get call fills *is* that block.
* A component's inputs are gathered with one ``numpy.take(..., out=)`` into a
  pre-built ctypes array, then set with one FMI set call (:mod:`orchestrator.adapters`).
* Results go into pre-allocated numpy arrays.

Algorithms: Jacobi (every component due at a step advances from the same exchanged
values, then all their outputs are read) and Gauss-Seidel (components advance one
after the other in the order of :func:`orchestrator.system.gauss_seidel_order`, each
seeing the outputs just produced by those before it); one loop each, chosen once per
run. Multi-rate: a component with ``step_multiple`` m advances at base steps
k = 0, m, 2m, ... over m base steps (the last one possibly shorter), with its inputs
held over that step; its outputs are published as soon as it has stepped.

The stepping loop is an *engine*: a function ``engine(stepping, k_begin, k_end)`` that
runs base steps ``k_begin`` to ``k_end - 1`` of a prepared :class:`Stepping`. The
Python loops below are the default; another engine can run any chunk of steps on the
same buffers and layout.

Coupling accuracy (issue 12), each in its own module over the same Stepping:
:mod:`orchestrator.iterative` (``jacobi-iterative``, ``gauss-seidel-iterative``: each
step repeated from saved FMU states until it settles), :mod:`orchestrator.extrapolation`
(input slopes set with the inputs), :mod:`orchestrator.stepcontrol` (the master
chooses the communication step), :mod:`orchestrator.snapshot` (save and restore the
whole system). These run on the Python engine.

Only the simulation's own errors (:class:`~orchestrator.errors.SimulationError`,
including :class:`~orchestrator.errors.FMULoadError`) end a run with an incomplete
result; anything else is a bug and propagates (the instances are freed first).
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .adapters import FmuFactory, Instance, InstanceFactory
from .errors import SimulationError
from .errors import ScenarioError
from .exchange import BUFFER_DTYPES, ExchangeLayout, build_layout
from .extrapolation import SlopeTracker
from .iterative import ITERATIVE_METHODS, IterativeCoupling
from .stepcontrol import STEP_COLUMN, StepControl
from .modeldesc import EXCHANGEABLE_KINDS
from .progress import progress_meter
from .results import RunData
from .signals import SignalWriter, signal_writers, write_signals
from .snapshot import Snapshot, snapshot_meta, snapshot_step, write_snapshot
from .system import System

log = logging.getLogger(__name__)


@dataclass
class StepEntry:
    """One component in the stepping loop."""

    multiple: int                       # step multiple m
    h_multiple: float                   # m * h, its full communication step
    set_inputs: Callable[[float], None]
    do_step: Callable[[float, float], None]
    get_outputs: Callable[[float], None]
    save_state: Callable[[float], None] | None = None     # rollback (orchestrator.iterative)
    restore_state: Callable[[float], None] | None = None


def inputs_with_derivatives(set_inputs: Callable[[float], None],
                            set_derivatives: Callable[[float], None]) -> Callable[[float], None]:
    """set_inputs(t) that also sets the inputs' slopes over the coming step."""
    def set_inputs_and_slopes(t: float) -> None:
        set_inputs(t)
        set_derivatives(t)
    return set_inputs_and_slopes


def step_schedule(plan: list[StepEntry]) -> list[list[StepEntry]]:
    """The entries due at base step k, indexed by k modulo the least common multiple
    of the step multiples: a component with multiple m is due at k = 0, m, 2m, ...
    (in plan order)."""
    period = math.lcm(*(e.multiple for e in plan)) if plan else 1
    return [[e for e in plan if k % e.multiple == 0] for k in range(period)]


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
    k_done: int = 0
    row: int = 0
    schedule: list[list[StepEntry]] = field(default_factory=list)
    due: list[list[tuple]] = field(default_factory=list)
    finish_step: Callable[[int, float], None] | None = None
    after_step: Callable[[float], None] | None = None   # e.g. the extrapolation's slopes, at t_next

    def __post_init__(self):
        self.schedule = step_schedule(self.plan)
        # the loops unpack plain tuples (faster than attribute access, 10^6 times)
        self.due = [[(e.multiple, e.h_multiple, e.set_inputs, e.do_step, e.get_outputs) for e in entries]
                    for entries in self.schedule]
        self.finish_step = self._make_finish_step()

    def record(self, t: float) -> None:
        """Store the recorded columns at time t as the next row."""
        self.times[self.row] = t
        for get_extra in self.extra_getters:
            get_extra(t)
        for _, buffer, slots, rows in self.recorded:
            np.take(buffer, slots, out=rows[self.row])
        self.row += 1

    def _make_finish_step(self) -> Callable[[int, float], None]:
        """finish_step(k_done, t_next), after base step k_done - 1: the signals at
        t_next, the NaN stop, and recording every ``decimation`` steps and at the end."""
        layout, buffers, signals = self.layout, self.buffers, self.signals
        real = buffers["real"]
        real_exchanged = real[: len(layout.slot_names["real"])]
        decimation, n_steps, record = self.decimation, self.n_steps, self.record
        after_step = self.after_step

        def finish_step(k_done: int, t_next: float) -> None:
            if after_step is not None:
                after_step(t_next)
            for function, slot, buffer, position_slot in signals:
                buffer[slot] = function(t_next if position_slot is None else real[position_slot])
            total = real_exchanged.sum()
            if total - total != 0.0:  # NaN or inf somewhere in the exchanged values
                check_finite(layout, buffers, t_next)
            self.k_done = k_done
            if k_done % decimation == 0 or k_done == n_steps:
                record(t_next)
        return finish_step


def jacobi_steps(run: Stepping, k_begin: int, k_end: int) -> None:
    """Jacobi: the components due advance from the same values, then publish."""
    t0, h, n, schedule, finish = run.start_s, run.step_s, run.n_steps, run.due, run.finish_step
    period = len(schedule)
    for k in range(k_begin, k_end):
        t = t0 + k * h
        due = schedule[k % period]
        for m, h_m, set_inputs, do_step, _ in due:
            set_inputs(t)
            do_step(t, h_m if k + m <= n else (n - k) * h)
        t_next = t0 + (k + 1) * h
        for _, _, _, _, get_outputs in due:
            get_outputs(t_next)
        finish(k + 1, t_next)


def gauss_seidel_steps(run: Stepping, k_begin: int, k_end: int) -> None:
    """Gauss-Seidel: each component due advances and publishes in turn."""
    t0, h, n, schedule, finish = run.start_s, run.step_s, run.n_steps, run.due, run.finish_step
    period = len(schedule)
    for k in range(k_begin, k_end):
        t = t0 + k * h
        t_next = t0 + (k + 1) * h
        for m, h_m, set_inputs, do_step, get_outputs in schedule[k % period]:
            set_inputs(t)
            do_step(t, h_m if k + m <= n else (n - k) * h)
            get_outputs(t_next)
        finish(k + 1, t_next)


#: the Python stepping loop of each master algorithm
PYTHON_ENGINES = {"jacobi": jacobi_steps, "gauss-seidel": gauss_seidel_steps}
Engine = Callable[[Stepping, int, int], None]


def check_finite(layout: ExchangeLayout, buffers: dict[str, np.ndarray], t: float) -> None:
    """Raise SimulationError naming the first exchanged Real value that is NaN or inf."""
    names = layout.slot_names["real"]
    real = buffers["real"]
    bad = np.flatnonzero(~np.isfinite(real[: len(names)]))
    if bad.size:
        name = names[bad[0]]
        comp, _, var = name.partition(".")
        if name.startswith("signal:"):
            comp, var = "signal", name[len("signal:"):]
        raise SimulationError(comp, var, t, f"value is {real[bad[0]]} (not finite)")


class Master:
    """Steps a checked :class:`~orchestrator.system.System`.

    ``factory`` opens the instances (default: the real FMUs, :class:`FmuFactory`);
    tests pass one that makes fake instances."""

    def __init__(self, system: System, logging_on: bool = False, factory: InstanceFactory | None = None):
        self.system = system
        self.sc = system.scenario
        self.logging_on = logging_on
        self._factory = factory
        self.factory: InstanceFactory | None = None
        self.instances: dict[str, Instance] = {}
        self.slopes: SlopeTracker | None = None

    # -- initialize --------------------------------------------------------------
    def initialize(self) -> None:
        """Open and bind the instances, set parameters and start values, then resolve
        outputs through the connections in initialization mode (sweeps in stepping
        order until the exchanged values settle), then leave initialization mode."""
        sc, system = self.sc, self.system
        t0 = sc.start_time_s
        self.layout = build_layout(system)
        self.buffers = self.layout.new_buffers()
        self.factory = self._factory or FmuFactory(self.logging_on, t0)
        for name, comp in system.components.items():
            self.instances[name] = self.factory.open(comp)
        for name, inst in self.instances.items():
            inst.bind(self.buffers, self.layout.components[name])
        self.signals = signal_writers(system.signals, self.layout, self.buffers)
        for inst in self.instances.values():
            inst.setup(t0, sc.stop_time_s)
        for inst in self.instances.values():
            inst.enter_initialization(t0)
        order = [self.instances[n] for n in system.order]
        exchanges = [(i.make_set_inputs(), i.make_get_outputs()) for i in order]
        self._initialization_sweeps(exchanges, t0)
        for inst in order:
            inst.exit_initialization(t0)
        for set_inputs, get_outputs in exchanges:
            set_inputs(t0)
            get_outputs(t0)
        write_signals(self.signals, self.buffers["real"], t0)
        for name, inst in self.instances.items():
            if self.layout.components[name].has_extra:
                inst.make_get_outputs(extra=True)(t0)
        check_finite(self.layout, self.buffers, t0)

    def _initialization_sweeps(self, exchanges, t0: float) -> None:
        """Set inputs and read outputs in stepping order until no exchanged value
        changes from one sweep to the next (at most ``init_iterations`` sweeps)."""
        previous = None
        for _ in range(self.sc.init_iterations):
            for set_inputs, get_outputs in exchanges:
                write_signals(self.signals, self.buffers["real"], t0)
                set_inputs(t0)
                get_outputs(t0)
            write_signals(self.signals, self.buffers["real"], t0)
            snapshot = np.concatenate([b.astype(float) for b in self.buffers.values()])
            if previous is not None and np.array_equal(snapshot, previous, equal_nan=True):
                return
            previous = snapshot
        log.warning("initialization: exchanged values still changing after %d sweeps", self.sc.init_iterations)

    def cleanup(self) -> None:
        """Terminate and free every instance, then release what the factory holds."""
        for inst in self.instances.values():
            try:
                inst.terminate()
            except SimulationError as e:  # keep cleaning up the others
                log.debug("terminating %s: %s", inst.name, e)
        for inst in self.instances.values():
            inst.free()
        self.instances = {}
        if self.factory is not None:
            self.factory.close()
            self.factory = None

    # -- run ---------------------------------------------------------------------
    def prepare_stepping(self, timing: list | None) -> Stepping:
        """The stepping state after initialize: plan in stepping order, recording."""
        sc = self.sc
        n_steps, dec = sc.n_steps, sc.decimation
        n_rows = n_steps // dec + 1 + (1 if n_steps % dec else 0)
        recorded = []
        for kind in EXCHANGEABLE_KINDS:
            slots = np.array([c.slot for c in self.layout.recorded if c.kind == kind], dtype=np.intp)
            if slots.size:
                recorded.append((kind, self.buffers[kind], slots, np.zeros((n_rows, slots.size), dtype=BUFFER_DTYPES[kind])))
        plan = []
        rollback = sc.method in ITERATIVE_METHODS or sc.step_control is not None
        slopes = self.slope_tracker() if sc.extrapolation == "linear" else None
        base_method = ITERATIVE_METHODS.get(sc.method, sc.method)
        stepped_before: set[int] = set()  # Gauss-Seidel: real slots already at t + h when a component steps
        for name in self.layout.stepping_order(base_method):
            inst, multiple = self.instances[name], self.layout.components[name].step_multiple
            set_inputs = inst.make_set_inputs()
            set_derivatives = inst.make_set_input_derivatives(slopes, stepped_before) if slopes is not None else None
            if base_method == "gauss-seidel" and sc.method not in ITERATIVE_METHODS:
                real = self.layout.components[name].kinds.get("real")
                if real is not None:
                    stepped_before = stepped_before | set(range(real.output_start, real.output_start + len(real.output_vrs)))
            if set_derivatives is not None:
                set_inputs = inputs_with_derivatives(set_inputs, set_derivatives)
            entry = StepEntry(multiple, multiple * sc.step_s, set_inputs,
                              inst.make_do_step(timing, rollback) if rollback else inst.make_do_step(timing),
                              inst.make_get_outputs())
            if rollback:
                entry.save_state, entry.restore_state = inst.make_state_keeping()
            plan.append(entry)
        extra_getters = [self.instances[n].make_get_outputs(extra=True)
                         for n, c in self.layout.components.items() if c.has_extra]
        return Stepping(self.layout, self.buffers, plan, self.signals, sc.start_time_s, sc.step_s, n_steps, dec,
                        np.zeros(n_rows), recorded, extra_getters,
                        after_step=slopes.after_step if slopes is not None else None)

    def slope_tracker(self) -> SlopeTracker:
        """The slopes of the exchanged Real values for input extrapolation, with the
        FMUs' own derivatives of their state outputs where they give them."""
        real = self.buffers["real"]
        time_signals = [(slot, function) for function, slot, buffer, position_slot in self.signals
                        if buffer is real and position_slot is None]
        self.slopes = SlopeTracker(real, len(self.layout.slot_names["real"]), self.sc.step_s, time_signals)
        for inst in self.instances.values():
            get_derivatives = inst.make_get_output_derivatives(self.slopes.slopes)
            if get_derivatives is not None:
                self.slopes.output_derivative_getters.append(get_derivatives)
        self.slopes.start(self.sc.start_time_s)
        return self.slopes

    def run(self, progress: bool = False, timing: bool = False, engine: Engine | None = None,
            snapshot_at_s: float | None = None, snapshot_file: str | Path | None = None,
            restore: tuple[Snapshot, list] | None = None) -> RunData:
        """Initialize and step to the stop time. A SimulationError (a failed FMI call,
        a NaN, an FMU that cannot be loaded) does not raise: the returned RunData is
        then marked incomplete and holds what was recorded until then.

        ``snapshot_at_s`` with ``snapshot_file``: save the whole system there at that
        time (:mod:`orchestrator.snapshot`) and go on. ``restore``: a snapshot and
        the tunable parameters the fork changes (from
        :func:`~orchestrator.snapshot.check_snapshot_fits`): continue from there."""
        sc = self.sc
        wall0 = time.perf_counter()
        iteration = None
        if sc.method in ITERATIVE_METHODS and sc.extrapolation != "none":
            raise ScenarioError(sc.path, "$.algorithm.extrapolation",
                                f"{sc.method} sets each input to its end-of-step value in the repeated passes; "
                                f"it is not combined with input extrapolation (use \"extrapolation\": \"none\")")
        controller = self.step_controller() if sc.step_control is not None else None
        if sc.method in ITERATIVE_METHODS:
            # rollback needs the Python engine (a native engine passed in is not used)
            if engine is not None:
                log.info("%s runs on the Python engine", sc.method)
            iteration = IterativeCoupling(ITERATIVE_METHODS[sc.method] == "gauss-seidel", sc.iteration_tolerance,
                                          sc.max_iterations)
            engine = iteration
        step_engine = engine or PYTHON_ENGINES[sc.method]
        k_snapshot = snapshot_step(self.system, snapshot_at_s, "--snapshot-at") if snapshot_at_s is not None else None
        if controller is not None and (k_snapshot is not None or restore is not None):
            raise ScenarioError(sc.path, "$.algorithm.step_control", "snapshots are taken on the fixed step grid; "
                                                                     "a step-controlled run cannot save or restore one")
        fmu_time = [0.0] if timing else None
        error = None
        stepping = None
        step_rows = None
        try:
            self.initialize()
            if iteration is not None or controller is not None:
                self.check_rollback_possible()
            stepping = self.prepare_stepping(fmu_time)
            if controller is not None:
                stepping.record(sc.start_time_s)
                step_rows = np.zeros(len(stepping.times))
                controller.run(stepping, self.exchanged_output_slots(), step_rows)
            else:
                self._step_fixed(stepping, step_engine, progress, restore, k_snapshot, snapshot_file)
        except SimulationError as e:
            error = str(e)
            log.error("run stopped: %s", error)
        finally:
            self.cleanup()
        data = self._run_data(stepping, error, time.perf_counter() - wall0, fmu_time)
        if iteration is not None:
            iteration.log_outcome()
            data.coupling = {"iteration": iteration.stats.as_summary()}
        if controller is not None:
            if step_rows is not None:
                data.columns[STEP_COLUMN] = step_rows[: stepping.row]
                data.units[STEP_COLUMN] = "s"
                data.descriptions[STEP_COLUMN] = "communication step that produced this row (step control)"
            controller.log_outcome()
            data.coupling = {"step_control": controller.stats.as_summary()}
        return data

    def _step_fixed(self, stepping: Stepping, engine: Engine, progress: bool, restore: tuple | None,
                    k_snapshot: int | None, snapshot_file) -> None:
        """The fixed-step run: from the start (or a restored snapshot) to the stop,
        saving a snapshot on the way when asked."""
        if restore is not None:
            self.restore_snapshot(stepping, *restore)
        else:
            stepping.record(self.sc.start_time_s)
        if k_snapshot is not None and k_snapshot >= stepping.k_done:
            self._step_all(stepping, engine, progress, k_snapshot)
            self.save_snapshot(stepping, snapshot_file)
        self._step_all(stepping, engine, progress, stepping.n_steps)

    def step_controller(self) -> StepControl:
        """The step control the scenario asks for; ScenarioError for what it cannot run with."""
        sc, control = self.sc, self.sc.step_control
        where = "$.algorithm.step_control"
        if sc.method in ITERATIVE_METHODS or sc.extrapolation != "none":
            raise ScenarioError(sc.path, where, "step control runs plain \"jacobi\" or \"gauss-seidel\" steps "
                                                "without extrapolation")
        multi_rate = [n for n, c in self.system.components.items() if c.spec.step_multiple != 1]
        if multi_rate:
            raise ScenarioError(sc.path, where, f"step control steps all components together; "
                                                f"{', '.join(multi_rate)} have a step_multiple")
        if control["method"] == "energy" and not control.get("bonds"):
            raise ScenarioError(sc.path, f"{where}.bonds", "the energy method needs the power bonds it controls")
        layout = build_layout(self.system)
        names = layout.slot_names["real"]
        outputs = {names[slot]: slot for slot in self.exchanged_output_slots(layout)}
        bonds = []
        for i, pair in enumerate(control.get("bonds", [])):
            for ref in pair:
                if ref not in outputs:
                    raise ScenarioError(sc.path, f"{where}.bonds[{i}]",
                                        f"{ref} is not a Real output of a component of this system")
            bonds.append((f"{pair[0]} x {pair[1]}", outputs[pair[0]], outputs[pair[1]]))
        minimum, maximum = control.get("min_step_s", 1e-5), control.get("max_step_s", 0.05)
        if minimum > maximum:
            raise ScenarioError(sc.path, where, f"min_step_s {minimum:g} s is larger than max_step_s {maximum:g} s")
        return StepControl(control["method"], float(control["tolerance"]), minimum, maximum, bonds,
                           sc.method == "gauss-seidel", lambda t: check_finite(self.layout, self.buffers, t))

    def exchanged_output_slots(self, layout: ExchangeLayout | None = None) -> np.ndarray:
        """The real-buffer slots of the components' exchanged outputs (no signals)."""
        layout = layout or self.layout
        slots = [kl.output_start + j for c in layout.components.values()
                 for kind, kl in c.kinds.items() if kind == "real" for j in range(len(kl.output_vrs))]
        return np.array(slots, dtype=np.intp)

    def check_rollback_possible(self) -> None:
        """ScenarioError when a component cannot get and set its FMU state."""
        for name, inst in self.instances.items():
            if not inst.can_get_and_set_state():
                raise ScenarioError(self.sc.path, "$.algorithm.method",
                                    f"{self.sc.method} repeats steps from saved FMU states, but component {name!r} "
                                    f"({self.system.components[name].spec.fmu}) cannot get and set its state "
                                    f"(canGetAndSetFMUstate is false); use \"jacobi\" or \"gauss-seidel\"")

    # -- snapshots ---------------------------------------------------------------
    def save_snapshot(self, stepping: Stepping, path: str | Path) -> Path:
        """Write the whole system as it stands after ``stepping.k_done`` base steps."""
        t = stepping.start_s + stepping.k_done * stepping.step_s
        states = {name: inst.serialize_state(t) for name, inst in self.instances.items()}
        adapter_states = {name: inst.adapter_state() for name, inst in self.instances.items()}
        meta = snapshot_meta(self.system, self.layout, t, stepping.k_done, stepping.row, adapter_states)
        rows = {kind: recorded[: stepping.row] for kind, _, _, recorded in stepping.recorded}
        master_arrays = {}
        if self.slopes is not None:  # input extrapolation: the finite differences' history
            master_arrays = {"slopes": self.slopes.slopes, "slopes_previous": self.slopes.previous}
        written = write_snapshot(path, meta, self.buffers, stepping.times[: stepping.row], rows, states, master_arrays)
        log.info("snapshot at t = %g s written to %s", t, written)
        return written

    def restore_snapshot(self, stepping: Stepping, snapshot: Snapshot, changed: list) -> None:
        """Set every FMU, the buffers and the recording to the snapshot (after
        initialize), then the tunable parameters the fork changes."""
        t, row = snapshot.time_s, snapshot.meta["row"]
        for name, inst in self.instances.items():
            inst.restore_serialized_state(snapshot.fmu_states[name], t)
            inst.set_adapter_state(snapshot.meta["components"][name]["adapter_state"], t)
        for kind, buffer in self.buffers.items():
            buffer[:] = snapshot.buffers[kind]  # in place: the adapters' ctypes views share this memory
        stepping.times[:row] = snapshot.times
        for kind, _, _, recorded in stepping.recorded:
            recorded[:row] = snapshot.recorded_rows[kind]
        stepping.row, stepping.k_done = row, snapshot.k_done
        if self.slopes is not None:
            self.slopes.slopes[:] = snapshot.master_arrays["slopes"]
            self.slopes.previous[:] = snapshot.master_arrays["slopes_previous"]
        for component, var, value in changed:
            self.instances[component].set_value(var, value, t)
            log.info("fork: %s.%s = %r from t = %g s", component, var.name, value, t)
        for component in dict.fromkeys(c for c, _, _ in changed):  # outputs that feed through the new values
            self.instances[component].make_get_outputs()(t)
        write_signals(self.signals, self.buffers["real"], t)  # a fork's signals from the snapshot time on

    @staticmethod
    def _step_all(stepping: Stepping, engine: Engine, progress: bool, k_end: int) -> None:
        """Base steps from ``stepping.k_done`` to ``k_end``, in chunks of 1/200 of the
        run when a progress bar is shown."""
        n_steps, k_begin = stepping.n_steps, stepping.k_done
        # short runs (under 20 000 steps) show no display
        bar = progress_meter(k_end - k_begin, "step", "simulating", time_per_unit_s=stepping.step_s,
                             start_time_s=stepping.start_s + k_begin * stepping.step_s) \
            if progress and k_end - k_begin >= 20000 else None
        chunk = max(1, n_steps // 200) if bar is not None else max(1, k_end - k_begin)
        try:
            for k in range(k_begin, k_end, chunk):
                k_stop = min(k_end, k + chunk)
                engine(stepping, k, k_stop)
                if bar is not None:
                    bar.update(k_stop - k)
        finally:
            if bar is not None:
                bar.close()

    def _run_data(self, stepping: Stepping | None, error: str | None, wall_s: float,
                  fmu_time: list | None) -> RunData:
        row = stepping.row if stepping is not None else 0
        columns, units, descriptions = {}, {}, {}
        for kind, _, _, rows in (stepping.recorded if stepping is not None else []):
            variables = [c.variable for c in self.layout.recorded if c.kind == kind]
            for j, v in enumerate(variables):
                columns[v.ref] = rows[:row, j]
                units[v.ref] = v.unit or ""
                descriptions[v.ref] = v.description
        ordered = {c.variable.ref: columns[c.variable.ref] for c in self.layout.recorded
                   if c.variable.ref in columns} if stepping is not None else {}
        times = stepping.times[:row] if stepping is not None else np.zeros(0)
        return RunData(time_s=times, columns=ordered, complete=error is None, error=error, wall_time_s=wall_s,
                       steps_done=stepping.k_done if stepping is not None else 0,
                       fmu_step_time_s=fmu_time[0] if fmu_time is not None else None,
                       units=units, descriptions=descriptions)
