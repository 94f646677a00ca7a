"""Driver on its own (fmpy, Co-Simulation and Model Exchange) driving a point-mass
train integrated here, and in closed loop with our real train (realistic1's
PowerSupply, two MotorGroups, VehicleDynamics and SlipController, the Driver feeding
controller.v_ref): every stop within 0.5 m of its stopping point, the dwell kept, the
departure at the timetabled time or as soon as possible when late, the turnback at the
terminus. Expected stopping points, dwell ends and departures come from the route
parameters, computed here (docs/design.md, decision 29)."""
from __future__ import annotations

import copy
import ctypes
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import orchestrator
from tests.support.fmu_exercise import Loaded
from orchestrator.fmus import fmu_path
from orchestrator.scenario import resolve_scenario_path

STOPPING_TOLERANCE = 0.5  # m: the stopping accuracy asked of a driver at every stop
V_STOP = 0.1              # m/s: the Driver's default arrival speed (v_stop)
STOP_WINDOW = 0.5         # m: its default arrival window (stop_window)
A_ACCEL = 1.0             # m/s2: its default comfort acceleration (a_accel)
V_LEAD = 0.3              # m/s: its default lead of the ramp over the train (v_lead)
KP_V = 1.0                # 1/s: the SlipController's default speed-error gain (kp_v)


@dataclass
class Stop:
    x: float          # stopping point along the line [m]
    dwell: float      # least standing time [s]
    departure: float  # timetabled departure [s]


def route_parameters(stops: list[Stop], limits: list[tuple[float, float]], x_line_start: float,
                     direction: int, turnback_time: float) -> dict:
    p = {"n_stops": len(stops), "n_limits": len(limits), "x_line_start": x_line_start,
         "direction": direction, "turnback_time": turnback_time}
    for k, s in enumerate(stops, 1):
        p.update({f"stop{k}_x": s.x, f"stop{k}_dwell": s.dwell, f"stop{k}_departure": s.departure})
    for k, (x0, v) in enumerate(limits, 1):
        p.update({f"limit{k}_x": x0, f"limit{k}_v": v})
    return p


# A route with a turnback: start standing at 100 m, stop at 700 m (the timetable holds
# the train there), the terminus at 1400 m (arrives late; the turnback time sets the
# departure), back to 700 m; an 8 m/s section between 900 m and 1100 m.
POINT_MASS_STOPS = [Stop(100.0, 10.0, 5.0), Stop(700.0, 20.0, 100.0), Stop(1400.0, 20.0, 180.0),
                    Stop(700.0, 20.0, 400.0)]
POINT_MASS_LIMITS = [(0.0, 15.0), (900.0, 8.0), (1100.0, 15.0)]
TURNBACK_TIME = 60.0
TAU = 0.25      # s: the point mass follows v_ref with this lag
A_MAX = 1.5     # m/s2: and at most this acceleration or braking
H = 0.01        # s: step of the loops below
STOP_TIME = 330.0

OUTPUTS = ("v_ref", "x_line", "stop_error", "delay", "arrival_time", "departure_time", "v_limit")
FLAGS = ("station", "travel_direction")


def point_mass_accel(v_ref: float, v: float) -> float:
    return float(np.clip((v_ref - v) / TAU, -A_MAX, A_MAX))


class Recorder:
    """Rows (t, x, v, OUTPUTS..., FLAGS..., dwelling) read from an initialized instance."""

    def __init__(self, fmu: Loaded, instance, params: dict):
        instance.instantiate()
        instance.setupExperiment(startTime=0.0)
        instance.enterInitializationMode()
        fmu.set_values(instance, params)
        instance.exitInitializationMode()
        self.instance = instance
        self.vr_in = [fmu.vr("x"), fmu.vr("v")]
        self.vr_out = [fmu.vr(n) for n in OUTPUTS]
        self.vr_int = [fmu.vr(n) for n in FLAGS]
        self.vr_dwelling = [fmu.vr("dwelling")]
        self.rows = []

    def record(self, t: float, x: float, v: float) -> list[float]:
        i = self.instance
        reals = i.getReal(self.vr_out)
        self.rows.append((t, x, v, *reals, *i.getInteger(self.vr_int), i.getBoolean(self.vr_dwelling)[0]))
        return reals

    def finish(self) -> np.ndarray:
        self.instance.terminate()
        self.instance.freeInstance()
        return np.array(self.rows)


def run_cs(fmu: Loaded, params: dict) -> np.ndarray:
    rec = Recorder(fmu, fmu.slave(), params)
    s = rec.instance
    x = v = t = 0.0
    rec.record(t, x, v)
    while t < STOP_TIME - 1e-9:
        s.setReal(rec.vr_in, [x, v])
        s.doStep(t, H)
        t += H
        # recorded with the inputs the step held (the outputs at t follow from them)
        v_ref = rec.record(t, x, v)[0]
        v += point_mass_accel(v_ref, v) * H
        x += v * H
    return rec.finish()


def run_me(fmu: Loaded, params: dict) -> np.ndarray:
    """A plain fixed-step ME importer: explicit Euler, events where an indicator
    changes sign between steps or a time event falls due, no root location."""
    rec = Recorder(fmu, fmu.model(), params)
    m = rec.instance

    def event_iteration():
        while True:
            needed, _terminate, _nominals, _changed, defined, t_next = m.newDiscreteStates()
            if not needed:
                return t_next if defined else np.inf

    next_time = event_iteration()
    m.enterContinuousTimeMode()
    nx, nz = len(fmu.md.derivatives), fmu.md.numberOfEventIndicators
    xs, der, z, z_prev = np.zeros(nx), np.zeros(nx), np.zeros(nz), np.zeros(nz)
    p = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    m.getContinuousStates(p(xs), nx)
    m.getEventIndicators(p(z_prev), nz)
    x = v = t = 0.0
    v_ref = rec.record(t, x, v)[0]
    while t < STOP_TIME - 1e-9:
        h = min(H, next_time - t) if next_time > t else H
        m.getDerivatives(p(der), nx)
        xs += h * der
        v += point_mass_accel(v_ref, v) * h
        x += v * h
        t += h
        m.setTime(t)
        m.setReal(rec.vr_in, [x, v])
        m.setContinuousStates(p(xs), nx)
        m.getEventIndicators(p(z), nz)
        m.completedIntegratorStep()
        if np.any((z > 0) != (z_prev > 0)) or t >= next_time - 1e-12:
            m.enterEventMode()
            next_time = event_iteration()
            m.enterContinuousTimeMode()
            m.getContinuousStates(p(xs), nx)
            m.getEventIndicators(p(z), nz)
        z_prev[:] = z
        v_ref = rec.record(t, x, v)[0]
    return rec.finish()


COLUMNS = ("t", "x", "v") + OUTPUTS + FLAGS + ("dwelling",)


def columns(rows: np.ndarray) -> dict[str, np.ndarray]:
    return {name: rows[:, i] for i, name in enumerate(COLUMNS)}


def dwell_intervals(dwelling: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) sample index of each dwell, in order; last = final sample if the
    train still stands."""
    d = dwelling.astype(int)
    starts = list(np.flatnonzero(np.diff(d) == 1) + 1)
    ends = list(np.flatnonzero(np.diff(d) == -1))
    if d[0]:
        starts.insert(0, 0)
    if len(ends) < len(starts):
        ends.append(len(d) - 1)
    return list(zip(starts, ends))


def line_positions(c: dict, stops: list[Stop], x_line_start: float, direction: int) -> np.ndarray:
    """x_line computed here from the distance run: the direction reverses at each
    departure from a stop whose successor lies behind it."""
    s = np.empty_like(c["x"])
    origin, x0, dirn = x_line_start, 0.0, direction
    intervals = dwell_intervals(c["dwelling"])
    turn_at = {}
    for k, (_, end) in enumerate(intervals):
        if k + 1 < len(stops) and dirn * (stops[k + 1].x - stops[k].x) < 0:
            turn_at[end + 1] = True
            dirn = -dirn
    dirn = direction
    for i in range(len(s)):
        if turn_at.get(i):
            origin, x0, dirn = s[i - 1], c["x"][i - 1], -dirn
        s[i] = origin + dirn * (c["x"][i] - x0)
    return s


def check_stops(c: dict, stops: list[Stop], x_line_start: float, direction: int,
                turnback_time: float, step: float, x_line_tolerance: float = 1e-9) -> list[float]:
    """Every stop served in order: standing within the tolerance of its stopping point,
    the dwell kept, the departure at max(timetable, arrival + dwell (and turnback time
    at a turnback)); returns the standing error per stop (positive past it)."""
    s_line = line_positions(c, stops, x_line_start, direction)
    assert np.allclose(c["x_line"], s_line, rtol=0, atol=x_line_tolerance), "x_line differs from x_line_start + direction*x with turnbacks"
    intervals = dwell_intervals(c["dwelling"])
    assert len(intervals) == len(stops), f"{len(intervals)} stops made, the itinerary has {len(stops)}"
    dirn = direction
    errors = []
    for k, ((first, last), stop) in enumerate(zip(intervals, stops)):
        assert c["station"][first] == k + 1
        stand = s_line[last]
        err = dirn * (stand - stop.x)
        errors.append(err)
        assert abs(err) <= STOPPING_TOLERANCE, f"stop {k + 1} at {stop.x} m: the train stands {err:+.3f} m from it"
        assert c["stop_error"][last] == pytest.approx(err, abs=1e-9)
        # arrival, from the trajectory: first sample in the window slower than v_stop
        t_arr = c["t"][first]
        if k > 0:
            ran = slice(intervals[k - 1][1] + 1, first + 1)
            ok = (dirn * (stop.x - s_line[ran]) <= STOP_WINDOW) & (np.abs(c["v"][ran]) <= V_STOP)
            assert ok.any(), f"stop {k + 1}: the train never came to a halt in the window"
            t_seen = c["t"][ran][np.argmax(ok)]
            assert abs(t_arr - t_seen) <= step + 1e-9, f"stop {k + 1}: arrival at {t_arr} s, halted at {t_seen} s"
        turnback = k + 1 < len(stops) and dirn * (stops[k + 1].x - stop.x) < 0
        if k + 1 == len(stops):
            assert last == len(c["t"]) - 1, "the train left its last stop"
            continue
        least = stop.dwell + (0.0 if not turnback else max(0.0, turnback_time - stop.dwell))
        expected_departure = max(stop.departure, t_arr + least)
        # the planned departure while dwelling: the same law on the Driver's arrival time
        if k > 0:
            assert abs(c["arrival_time"][first] - t_seen) <= step + 1e-9
        assert c["departure_time"][first] == pytest.approx(
            max(stop.departure, c["arrival_time"][first] + least), abs=1e-9)
        t_dep = c["t"][last + 1]
        assert abs(t_dep - expected_departure) <= step + 1e-9, \
            f"stop {k + 1}: departed at {t_dep} s, the timetable and dwell give {expected_departure} s"
        assert c["delay"][last + 1] == pytest.approx(t_dep - stop.departure, abs=step + 1e-9)
        if turnback:
            dirn = -dirn
        assert c["travel_direction"][last + 1] == dirn
    return errors


def limit_at(limits, s):
    v = limits[0][1]
    for x0, vk in limits:
        if s >= x0:
            v = vk
    return v


@pytest.fixture(scope="module")
def driver_fmu():
    fmu = Loaded(fmu_path("Driver"))
    yield fmu
    fmu.cleanup()


@pytest.mark.slow
@pytest.mark.parametrize("interface", ["cs", "me"])
def test_point_mass_stops_dwells_departs_and_turns_back(driver_fmu, interface):
    params = route_parameters(POINT_MASS_STOPS, POINT_MASS_LIMITS, 100.0, 1, TURNBACK_TIME)
    rows = (run_cs if interface == "cs" else run_me)(driver_fmu, params)
    c = columns(rows)
    errors = check_stops(c, POINT_MASS_STOPS, 100.0, 1, TURNBACK_TIME, H)
    print(f"{interface}: standing errors per stop [m]: " + ", ".join(f"{e:+.3f}" for e in errors))
    # the route's cases all happen: a wait for the timetable at stop 2, a late arrival
    # at the terminus whose turnback time sets the departure
    dep = {k: c["t"][last + 1] for k, (_, last) in enumerate(dwell_intervals(c["dwelling"])[:-1])}
    assert dep[1] == pytest.approx(POINT_MASS_STOPS[1].departure, abs=H)
    assert dep[2] > POINT_MASS_STOPS[2].departure + 1.0
    # v_ref: never above the limit where the train is, rising at most at a_accel
    lim = np.array([limit_at(POINT_MASS_LIMITS, s) for s in c["x_line"]])
    assert np.all(c["v_ref"] <= lim + 1e-9)
    assert np.all(np.diff(c["v_ref"]) <= A_ACCEL * H * (1 + 1e-6) + 1e-12)
    # it slows to the 8 m/s section before entering it (both directions)
    entering = [i for i in range(1, len(lim)) if lim[i] < lim[i - 1]]
    assert len(entering) == 2
    for i in entering:
        assert c["v_ref"][i - 1] <= lim[i] + 0.05
    # standing still while dwelling: v_ref 0
    assert np.all(c["v_ref"][c["dwelling"] == 1][1:] == 0.0)


# ---- bad routes: one clear message when initialization ends ------------------------

@pytest.mark.parametrize("change, message", [
    ({"direction": 0}, "direction must be +1 or -1"),
    ({"limit3_x": 800.0}, "limit3_x = 800 m comes after limit2_x = 900 m"),
    ({"stop2_x": 100.3}, "stop2_x = 100.3 m is within stop_window"),
    ({"stop3_departure": 50.0}, "stop3_departure = 50 s is before stop2_departure = 100 s"),
    ({"x_line_start": 200.0}, "stop1_x = 100 m lies behind the train's start x_line = 200 m"),
])
def test_bad_route_is_refused_with_its_reason(driver_fmu, change, message, capsys):
    params = route_parameters(POINT_MASS_STOPS, POINT_MASS_LIMITS, 100.0, 1, TURNBACK_TIME)
    s = driver_fmu.slave()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        driver_fmu.set_values(s, {**params, **change})
        s.exitInitializationMode()
    assert message in capsys.readouterr().out
    s.freeInstance()


# ---- closed loop with our real train -------------------------------------------------

# Three stations 560-650 m apart after the start, all before realistic1's curve at
# 1978 m: the timetable holds the train at the first, it leaves the second late (as soon
# as its dwell is over).
TRAIN_STOPS = [Stop(0.0, 0.0, 10.0), Stop(650.0, 20.0, 100.0), Stop(1300.0, 20.0, 170.0),
               Stop(1900.0, 20.0, 400.0)]
TRAIN_LIMITS = [(0.0, 16.0)]
TRAIN_STOP_TIME = 260.0


def driver_scenario(tmp_path: Path) -> Path:
    """realistic1 with the Driver instead of its time profile of v_ref."""
    doc = json.loads(resolve_scenario_path("realistic1").read_text())
    doc = copy.deepcopy(doc)
    doc["name"] = "driver_closed_loop"
    doc["description"] = "realistic1's train driven by the Driver over three stations"
    del doc["signals"]["speed_profile"]
    doc["components"]["driver"] = {
        "fmu": "Driver", "parameters": route_parameters(TRAIN_STOPS, TRAIN_LIMITS, 0.0, 1, 0.0)}
    doc["connections"] += ["vehicle.x -> driver.x", "vehicle.v -> driver.v", "driver.v_ref -> controller.v_ref"]
    doc["stop_time_s"] = TRAIN_STOP_TIME
    doc["recording"] = {"variables": "outputs", "decimation": 10}
    path = tmp_path / "driver_closed_loop.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.slow
def test_real_train_stops_within_half_a_metre_at_every_station(tmp_path):
    r = orchestrator.run(driver_scenario(tmp_path))
    assert r.complete, r.error
    d = r.data
    step = float(d.index[1] - d.index[0])
    # the Driver's own inputs: what it saw of vehicle.x and vehicle.v at each exchange
    c = {"t": d.index.to_numpy(), "x": d["driver.x"].to_numpy(), "v": d["driver.v"].to_numpy(),
         **{n: d[f"driver.{n}"].to_numpy() for n in OUTPUTS + FLAGS + ("dwelling",)}}
    # a recorded output is the one the Driver computed over the last exchange step, from
    # the x it held then: x_line trails the recorded x by at most one step's travel
    exchange_step = r.summary["step_s"]
    errors = check_stops(c, TRAIN_STOPS, 0.0, 1, 0.0, step,
                         x_line_tolerance=float(np.max(np.abs(c["v"]))) * exchange_step * (1 + 1e-9))
    stated = ", ".join(f"stop {k + 1} at {s.x:g} m: {e:+.3f} m" for k, (s, e) in
                       enumerate(zip(TRAIN_STOPS[1:], errors[1:]), 1))
    print("realistic1 train, standing error per station:", stated)
    assert len(errors) == 4
    # standing: the SlipController's hold keeps the train still during each dwell
    for first, last in dwell_intervals(c["dwelling"])[1:]:
        settled = slice(first + int(2.0 / step), last + 1)
        assert np.all(np.abs(c["v"][settled]) < 1e-3)
    # the line's real train ran at its limit in between (it is not creeping)
    assert d["vehicle.v"].max() == pytest.approx(TRAIN_LIMITS[0][1], abs=0.2)
    # comfort: after each stop the field reverses before the drive gives torque; the
    # train catches up asked at most a_accel + kp_v*v_lead, not at a_ref_max (1.5 m/s2)
    assert d["vehicle.a"].max() <= A_ACCEL + KP_V * V_LEAD
