"""The Model Exchange interfaces driven the way a foreign master's plain integrator
drives them (docs/design.md, decision 28).

Every FMU of a shipped scenario in Model Exchange, one classical RK4 over all their
states together, inputs set only at communication points (held over the step, as a
Jacobi master or a solver restarted at each communication point holds them), and no
event iteration after setting them. Events are only what such an integrator sees: a
time event, the FMU's request from fmi2CompletedIntegratorStep, or an event indicator
whose sign differs from its value at the start of the integration interval (read after
the inputs were set, as a root finder restarted there reads it; an indicator at exactly
0 has no sign and is counted, as CVODE counts a root function that stays 0). Each
event is handled at the end of the RK4 step in which it shows. The orchestrator's own
Model Exchange adapter is not used: the point is a master that is not ours.
"""
from __future__ import annotations

import json
import math
import shutil
from contextlib import contextmanager
from ctypes import POINTER, c_double

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model

from orchestrator import api
from orchestrator.fmus import fmu_path
from orchestrator.scenario import resolve_scenario_path
from orchestrator.signals import signal_function

#: time events within this of the end of an RK4 step are handled at that end [s]
TIME_EVENT_TOLERANCE_S = 1e-12
#: initialization sweeps over the connections (the longest input chain of the
#: scenarios, controller -> motor -> supply/vehicle, is three components long)
INIT_SWEEPS = 4


def _double_pointer(a: np.ndarray):
    return a.ctypes.data_as(POINTER(c_double))


class PlainMeSystem:
    """All components of a prepared system (:func:`orchestrator.api.prepare`) as FMI 2.0
    Model Exchange instances under one fixed-step RK4 (module docstring)."""

    def __init__(self, system, rk4_step_s: float):
        self.system = system
        sc = system.scenario
        self.h = sc.step_s
        self.n_sub = max(1, round(self.h / rk4_step_s))
        self.dt = self.h / self.n_sub
        self.t_start = sc.start_time_s
        self.steps_done = 0  # communication points passed: t = t_start + k*h, not a sum of steps
        self.t = sc.start_time_s
        self.names = list(system.order)
        self.dirs, self.fmus, self.ranges = [], {}, {}
        self.zero_indicators: list[tuple[str, int, float]] = []
        self.events: list[tuple[float, str, str]] = []
        nx_total = 0
        for name in self.names:
            comp = system.components[name]
            md = comp.md
            unzip = fmpy.extract(str(comp.spec.fmu_path))
            self.dirs.append(unzip)
            fmu = FMU2Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.modelExchange.modelIdentifier,
                            instanceName=name)
            fmu.instantiate()
            fmu.setupExperiment(startTime=sc.start_time_s, stopTime=sc.stop_time_s)
            for var, value in comp.settings:
                self._set(fmu, var, value)
            self.fmus[name] = fmu
            nx = md.numberOfContinuousStates
            self.ranges[name] = (nx_total, nx_total + nx, md.numberOfEventIndicators)
            nx_total += nx
        self.nx = nx_total
        self.x = np.zeros(nx_total)
        self.k = [np.zeros(nx_total) for _ in range(4)]
        self.xs = np.zeros(nx_total)
        self.z = {n: np.zeros(max(1, self.ranges[n][2])) for n in self.names}
        self.z_ref = {n: np.zeros(max(1, self.ranges[n][2])) for n in self.names}
        self.next_event = {n: math.inf for n in self.names}
        self.feeds = [(c.source, c.target) for c in system.connections]
        self.signals = [(signal_function(s), s.targets, s.position) for s in system.signals]

    # -- values -------------------------------------------------------------------
    @staticmethod
    def _set(fmu, var, value) -> None:
        if var.kind == "real":
            fmu.setReal([var.vr], [float(value)])
        elif var.kind == "integer":
            fmu.setInteger([var.vr], [int(value)])
        elif var.kind == "boolean":
            fmu.setBoolean([var.vr], [bool(value)])
        else:
            raise ValueError(f"{var.ref}: kind {var.kind} not driven by this test")

    def get(self, var):
        fmu = self.fmus[var.component]
        if var.kind == "real":
            return fmu.getReal([var.vr])[0]
        if var.kind == "integer":
            return fmu.getInteger([var.vr])[0]
        return fmu.getBoolean([var.vr])[0]

    def value(self, ref: str):
        component, name = ref.split(".", 1)
        return self.get(self.system.components[component].variables[name])

    def set_inputs(self) -> None:
        """Connections and signals at the present communication point."""
        for source, target in self.feeds:
            self._set(self.fmus[target.component], target, self.get(source))
        for f, targets, position in self.signals:
            y = f(self.get(position) if position is not None else self.t)
            for target in targets:
                self._set(self.fmus[target.component], target, y)

    # -- initialization -------------------------------------------------------------
    def initialize(self) -> None:
        for fmu in self.fmus.values():
            fmu.enterInitializationMode()
        for _ in range(INIT_SWEEPS):
            self.set_inputs()
        for fmu in self.fmus.values():
            fmu.exitInitializationMode()
        for name in self.names:
            self._event(name, initial=True)

    # -- events -----------------------------------------------------------------------
    def _event(self, name: str, initial: bool = False, why: str = "") -> None:
        fmu = self.fmus[name]
        a, b, nz = self.ranges[name]
        if not initial:
            fmu.enterEventMode()
            self.events.append((self.t, name, why))
        needed = True
        changed = False
        while needed:
            needed, terminate, _, values_changed, defined, t_next = fmu.newDiscreteStates()
            assert not terminate, f"{name} asked to terminate at t={self.t}"
            changed |= values_changed
        fmu.enterContinuousTimeMode()
        if b > a and (initial or changed):
            xc = np.zeros(b - a)
            fmu.getContinuousStates(_double_pointer(xc), b - a)
            self.x[a:b] = xc
        self.next_event[name] = t_next if defined else math.inf
        if nz:
            fmu.getEventIndicators(_double_pointer(self.z_ref[name]), nz)

    def _read_indicator_references(self) -> None:
        """The indicators at the start of an integration interval (after the inputs
        were set): what a root finder restarted there compares with."""
        for name in self.names:
            nz = self.ranges[name][2]
            if nz:
                self.fmus[name].getEventIndicators(_double_pointer(self.z_ref[name]), nz)

    # -- integration ------------------------------------------------------------------
    def _derivatives(self, t: float, x: np.ndarray, dx: np.ndarray) -> None:
        for name in self.names:
            a, b, _ = self.ranges[name]
            fmu = self.fmus[name]
            fmu.setTime(t)
            if b > a:
                fmu.setContinuousStates(_double_pointer(x[a:]), b - a)
                fmu.getDerivatives(_double_pointer(dx[a:]), b - a)

    def _rk4(self, t: float, dt: float) -> None:
        x, xs, (k1, k2, k3, k4) = self.x, self.xs, self.k
        self._derivatives(t, x, k1)
        np.multiply(k1, 0.5 * dt, out=xs); xs += x
        self._derivatives(t + 0.5 * dt, xs, k2)
        np.multiply(k2, 0.5 * dt, out=xs); xs += x
        self._derivatives(t + 0.5 * dt, xs, k3)
        np.multiply(k3, dt, out=xs); xs += x
        self._derivatives(t + dt, xs, k4)
        x += (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        for name in self.names:  # the FMUs at the accepted point
            a, b, _ = self.ranges[name]
            self.fmus[name].setTime(t + dt)
            if b > a:
                self.fmus[name].setContinuousStates(_double_pointer(x[a:]), b - a)

    def _after_step(self) -> None:
        for name in self.names:
            fmu = self.fmus[name]
            requested, terminate = fmu.completedIntegratorStep()
            assert not terminate, f"{name} asked to terminate at t={self.t}"
            nz = self.ranges[name][2]
            why = "step event" if requested else ""
            if nz:
                z, z_ref = self.z[name], self.z_ref[name]
                fmu.getEventIndicators(_double_pointer(z), nz)
                for i in np.flatnonzero(z[:nz] == 0.0):
                    self.zero_indicators.append((name, int(i), self.t))
                crossed = np.flatnonzero(np.sign(z[:nz]) != np.sign(z_ref[:nz]))
                if crossed.size and not why:
                    why = f"indicator {int(crossed[0])}"
                z_ref[:nz] = z[:nz]
            if not why and self.t >= self.next_event[name] - TIME_EVENT_TOLERANCE_S:
                why = "time event"
            if why:
                self._event(name, why=why)

    def communication_step(self) -> None:
        self.set_inputs()
        self._read_indicator_references()
        t0 = self.t
        for i in range(self.n_sub):
            ti = t0 + i * self.dt
            self._rk4(ti, self.dt)
            self.t = t0 + (i + 1) * self.dt if i + 1 < self.n_sub else self.t_start + (self.steps_done + 1) * self.h
            self._after_step()
        self.steps_done += 1

    def run(self, stop_s: float, record: list[str]) -> dict[str, np.ndarray]:
        """Integrate to stop_s; the recorded variables at every communication point."""
        rows = {ref: [] for ref in ["time", *record]}
        n = round((stop_s - self.t) / self.h)
        for k in range(n + 1):
            rows["time"].append(self.t)
            for ref in record:
                rows[ref].append(float(self.value(ref)))
            if k < n:
                self.communication_step()
        return {ref: np.array(v) for ref, v in rows.items()}

    def close(self) -> None:
        for fmu in self.fmus.values():
            fmu.terminate()
            fmu.freeInstance()
            fmu.freeLibrary()
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)


# ---- indicators at the standstill point, FMU by FMU ------------------------------------

@contextmanager
def _me_instance(model_identifier: str, start: dict):
    """(instance, model description) of one FMU in Model Exchange, in continuous-time
    mode at t = 0 after initialization with the `start` values and the initial event
    iteration; the other inputs at their start values (all zero: at rest)."""
    path = str(fmu_path(model_identifier))
    md = fmpy.read_model_description(path)
    variables = {v.name: v for v in md.modelVariables}
    unzip = fmpy.extract(path)
    fmu = FMU2Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName=model_identifier)
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        for name, value in start.items():
            v = variables[name]
            if v.type == "Real":
                fmu.setReal([v.valueReference], [float(value)])
            else:
                fmu.setInteger([v.valueReference], [int(value)])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        while fmu.newDiscreteStates()[0]:
            pass
        fmu.enterContinuousTimeMode()
        yield fmu, md
        fmu.terminate()
        fmu.freeInstance()
    finally:
        fmu.freeLibrary()
        shutil.rmtree(unzip, ignore_errors=True)


def _standstill_indicators(model_identifier: str, start: dict) -> np.ndarray:
    """The event indicators at t = 0 of _me_instance."""
    with _me_instance(model_identifier, start) as (fmu, md):
        z = np.zeros(md.numberOfEventIndicators)
        fmu.getEventIndicators(_double_pointer(z), len(z))
    return z


ESTABLISHED_FIELD = 22.78157  # A, uf/Rf of Table 1: the scenarios' i_f_start

STANDSTILL_POINTS = {
    # de-energised (defaults): field being built, armature blocked at v_drive = 0
    "MotorGroup default": ("MotorGroup", {}),
    # the scenarios' start: field established, armature blocked at v_drive = 0
    "MotorGroup field established": ("MotorGroup", {"i_f_start": ESTABLISHED_FIELD}),
    # no torque deadband: the request torque_ref = 0 rests where the band would be 0
    "MotorGroup no deadband": ("MotorGroup", {"i_f_start": ESTABLISHED_FIELD, "torque_deadband": 0.0}),
    # conducting at i_a = 0 is not a rest point (v_drive drives it), but i_a_start > 0 is
    "MotorGroup small start current": ("MotorGroup", {"i_f_start": ESTABLISHED_FIELD, "i_a_start": 0.01}),
    "SlipController tracking": ("SlipController", {}),
    "SlipController slip protection": ("SlipController", {"control_mode": 2}),
    "SlipController slip control": ("SlipController", {"control_mode": 1}),
    # a track table whose first breakpoint is the start position x = 0
    "SignalSource position table": ("SignalSource", {"ch1_axis": 1, "ch1_n": 3, "ch1_x1": 0.0, "ch1_x2": 10.0,
                                                     "ch1_x3": 20.0, "ch1_interpolation": 1}),
}


@pytest.mark.parametrize("point", list(STANDSTILL_POINTS))
def test_no_event_indicator_rests_at_zero(point):
    """At rest (vehicle stopped, no torque asked) every indicator is nonzero: a root
    finder (CVODE) switches off an indicator that stays 0 and then misses its switch
    (docs/design.md, decision 28; before it, MotorGroup's indicator 4 was v_drive = 0)."""
    model_identifier, start = STANDSTILL_POINTS[point]
    z = _standstill_indicators(model_identifier, start)
    assert z.size > 0
    zero = np.flatnonzero(z == 0.0)
    assert zero.size == 0, f"{point}: event indicators {zero.tolist()} are 0 at standstill"


def test_an_input_that_moves_an_indicator_across_zero_asks_for_event_mode():
    """A blocked armature at standstill: torque_ref set in continuous-time mode makes
    v_drive positive at once, so no root finder restarted after the input sees a sign
    change; fmi2CompletedIntegratorStep asks for event mode, and the event starts the
    current (docs/design.md, decision 28). Without an input change it asks nothing."""
    with _me_instance("MotorGroup", {"i_f_start": ESTABLISHED_FIELD, "v_dc": 750.0}) as (fmu, md):
        vr = {v.name: v.valueReference for v in md.modelVariables}
        assert fmu.getBoolean([vr["conducting"]]) == [False]
        fmu.setTime(1e-3)
        assert fmu.completedIntegratorStep() == (False, False)  # nothing moved
        fmu.setReal([vr["torque_ref"]], [500.0])  # N.m: a traction request
        fmu.setTime(2e-3)
        assert fmu.completedIntegratorStep() == (True, False)
        fmu.enterEventMode()
        while fmu.newDiscreteStates()[0]:
            pass
        assert fmu.getBoolean([vr["conducting"]]) == [True]
        fmu.enterContinuousTimeMode()
        fmu.setTime(3e-3)
        assert fmu.completedIntegratorStep() == (False, False)  # handled: no second request


# ---- whole scenarios in Model Exchange -------------------------------------------------

RECORDED = ["vehicle.v", "supply.v_dc", "motor_1.i_a", "motor_2.i_a", "motor_1.conducting", "motor_2.conducting"]

#: Agreement with the orchestrator's Co-Simulation run with the same coupling (Jacobi:
#: every input held over the communication step, as here), so what differs is only the
#: interface: the master's RK4 instead of the FMUs' ode5 (both at or below the FMUs'
#: solver step, their error far below these), and events taken at the end of the RK4
#: step in which they show instead of located inside it. Measured (paper1 0-20 s with
#: 1 ms RK4 steps, realistic1 0-2 s with 0.2 ms): v 1.6e-6 / 2.7e-7 m/s, v_dc 4.6e-4 /
#: 4.8e-3 V, i_a 0.139 / 0.015 A (its bound: ONE_STEP_MARGIN below). The largest share
#: is the conduction start, which the Co-Simulation FMU places at the start of its step
#: (the input that causes it is set there) and the plain integrator at the end of its
#: first RK4 step: paper1's current then rises 0.139 A in that 1 ms, and the DC link
#: rings (L1-C, 225 rad/s) from the shifted current step. The bounds are four to six
#: times the larger measurement.
AGREEMENT = {"vehicle.v": 1e-5, "supply.v_dc": 0.02}
#: An event taken one RK4 step later than located moves a current by at most its change
#: over one step: the armature currents are held to this multiple of the Co-Simulation
#: run's largest change over one communication step (measured 0.25 A in paper1, 0.66 A
#: in realistic1, 6.8 A in the reversal test below, whose delayed restart costs 4.25 A).
ONE_STEP_MARGIN = 1.5


def _current_bound(cs_current: np.ndarray) -> float:
    return ONE_STEP_MARGIN * float(np.max(np.abs(np.diff(cs_current))))

#: (stop time [s], RK4 step [s]): paper1's stiffest eigenvalue, the wheel creep of the
#: literal adhesion curve (tau 0.87 ms at standstill, VehicleDynamics solver_step), is
#: inside RK4's stability (|h lambda| < 2.78) at 1 ms; realistic1's per-unit adhesion
#: (tau 87 us) needs h < 0.24 ms. paper1 covers the start and the first breakpoint of the
#: speed profile (10 s); realistic1 the start.
RUNS = {"paper1": (20.0, 1e-3), "realistic1": (2.0, 2e-4)}


def _expected_start_s(system) -> float:
    """When the motors start conducting, from the scenario: SlipController holds the
    vehicle until v_ref reaches v_release (docs/design.md, decision 26's hold); it sees
    v_ref first at or above it at communication point k, releases within that step, its
    torque_ref reaches the motors at the next communication point (inputs held over a
    step), and they start within that step: conducting from communication point k + 2."""
    sc = system.scenario
    controller = system.components["controller"]
    v_release = float(controller.variables["v_release"].start)
    for var, value in controller.settings:
        if var.name == "v_release":
            v_release = float(value)
    v_ref = next(signal_function(s) for s in system.signals if any(t.ref == "controller.v_ref" for t in s.targets))
    k = 0
    while v_ref(sc.start_time_s + k * sc.step_s) < v_release:
        k += 1
    return sc.start_time_s + (k + 2) * sc.step_s


def _first_time(times, flags) -> float | None:
    on = np.flatnonzero(np.asarray(flags) > 0.5)
    return float(times[on[0]]) if on.size else None


@pytest.mark.slow
@pytest.mark.parametrize("scenario", list(RUNS))
def test_plain_model_exchange_integrator_gets_the_cosimulation_run(scenario):
    stop_s, rk4_step_s = RUNS[scenario]
    system = api.prepare(scenario, stop_time_s=stop_s)
    plain = PlainMeSystem(system, rk4_step_s)
    try:
        plain.initialize()
        me = plain.run(stop_s, RECORDED)
    finally:
        plain.close()
    assert not plain.zero_indicators, f"indicators at exactly 0 (component, index, t): {plain.zero_indicators[:5]}"

    expected = _expected_start_s(system)
    doc = json.loads(resolve_scenario_path(scenario).read_text())
    doc["recording"] = {"variables": doc["recording"].get("variables", "outputs"), "decimation": 1}  # every communication point, as the plain run records
    cs = api.run(doc, stop_time_s=stop_s, algorithm="jacobi", plots=False).data
    for motor in ("motor_1", "motor_2"):
        t_me = _first_time(me["time"], me[f"{motor}.conducting"])
        t_cs = _first_time(cs.index.values, cs[f"{motor}.conducting"].values)
        assert t_me == pytest.approx(expected, abs=1e-9), f"{motor} starts conducting at {t_me} s, not {expected} s"
        assert t_cs == pytest.approx(expected, abs=1e-9)
    times = cs.index.values
    at = np.searchsorted(me["time"], times - 1e-9)
    assert np.allclose(me["time"][at], times, atol=1e-9)
    bounds = {**AGREEMENT, **{f"{m}.i_a": _current_bound(cs[f"{m}.i_a"].values) for m in ("motor_1", "motor_2")}}
    for ref, bound in bounds.items():
        diff = np.abs(me[ref][at] - cs[ref].values)
        assert diff.max() <= bound, f"{scenario} {ref}: Model Exchange and Co-Simulation differ by {diff.max():.3g} " \
                                    f"at t={times[diff.argmax()]:.3f} s (bound {bound})"


# ---- a field reversal asked for by an input ----------------------------------------------

REVERSAL_STOP_S = 6.0


def _reversal_scenario() -> dict:
    """One MotorGroup at 50 rad/s on 750 V, asked for 300 N.m of traction, then braking
    (-300 N.m, beyond the 150 N.m deadband: a field reversal after reversal_delay), then
    traction again: each request change is an input step, each reversal brings the
    armature current to zero, blocks it and starts it again (docs/design.md, decisions
    18 and 22)."""
    return {"name": "reversal_by_input", "start_time_s": 0.0, "stop_time_s": REVERSAL_STOP_S,
            "components": {"motor_1": {"fmu": "MotorGroup", "parameters": {"i_f_start": ESTABLISHED_FIELD}}},
            "connections": [],
            "signals": {"torque": {"type": "time_table", "interpolation": "step", "time_s": [0, 0.5, 3.5],
                                   "values": [300.0, -300.0, 300.0], "to": ["motor_1.torque_ref"]},
                        "dc_link": {"type": "constant", "value": 750.0, "to": ["motor_1.v_dc"]},
                        "speed": {"type": "constant", "value": 50.0, "to": ["motor_1.omega_m"]}},
            "algorithm": {"method": "jacobi", "step_s": 1e-3},
            "recording": {"variables": "outputs", "decimation": 1}}


def _switches(times, values) -> list[tuple[float, float]]:
    values = np.asarray(values, dtype=float)
    at = np.flatnonzero(np.diff(values) != 0) + 1
    return [(float(times[i]), float(values[i])) for i in at]


@pytest.mark.slow
def test_plain_integrator_follows_a_field_reversal_asked_for_by_an_input():
    """The torque request crosses the deadband by an input step at a communication point,
    which no root finder restarted there sees as a sign change: the reversal sequence
    and the armature's blocking and restart must still follow, as in Co-Simulation
    (before decision 28 the plain integrator never reversed the field)."""
    doc = _reversal_scenario()
    plain = PlainMeSystem(api.prepare(doc), doc["algorithm"]["step_s"])
    try:
        plain.initialize()
        me = plain.run(REVERSAL_STOP_S, ["motor_1.i_a", "motor_1.conducting", "motor_1.reversal_phase"])
    finally:
        plain.close()
    assert not plain.zero_indicators
    cs = api.run(doc, plots=False).data
    h = doc["algorithm"]["step_s"]
    for ref in ("motor_1.reversal_phase", "motor_1.conducting"):
        me_switches = _switches(me["time"], me[ref])
        cs_switches = _switches(cs.index.values, cs[ref].values)
        assert [v for _, v in me_switches] == [v for _, v in cs_switches], f"{ref}: {me_switches} vs {cs_switches}"
        # an event shows at the end of the RK4 step in which it happens: at most one step later
        for (t_me, _), (t_cs, _) in zip(me_switches, cs_switches):
            assert t_cs - 1e-9 <= t_me <= t_cs + h + 1e-9, f"{ref}: switch at {t_me} s, Co-Simulation {t_cs} s"
    phases = [v for _, v in _switches(cs.index.values, cs["motor_1.reversal_phase"].values)]
    assert phases.count(2.0) == 2  # both reversals happened (braking, then back to traction)
    diff = np.abs(me["motor_1.i_a"] - cs["motor_1.i_a"].values)
    assert diff.max() <= _current_bound(cs["motor_1.i_a"].values), f"i_a differs by {diff.max():.3g} A"
