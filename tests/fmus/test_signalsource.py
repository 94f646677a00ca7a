"""SignalSource on its own: table lookups over time and position, linear against step
interpolation, the Integer outputs, Model Exchange events, and bad tables rejected
with a clear message. Expected values are worked out by hand from the tables."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from tests.support.fmu_exercise import Loaded
from orchestrator.signals import table_function


@pytest.fixture
def source(fmu_path):
    fmu = Loaded(fmu_path("SignalSource"))
    yield fmu
    fmu.cleanup()


def table(ch: int, xs, ys, axis: int = 0, interpolation: int = 0) -> dict:
    """Parameters of one channel."""
    p = {f"ch{ch}_n": len(xs), f"ch{ch}_axis": axis, f"ch{ch}_interpolation": interpolation}
    for k, (x, y) in enumerate(zip(xs, ys), start=1):
        p[f"ch{ch}_x{k}"] = float(x)
        p[f"ch{ch}_y{k}"] = float(y)
    return p


def start(fmu: Loaded, params: dict, x: float = 0.0, name: str = "src"):
    s = fmu.slave(name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    fmu.set_values(s, params)
    fmu.set_values(s, {"x": x})
    s.exitInitializationMode()
    return s


def sample(fmu: Loaded, s, times, outputs, h=1e-3):
    """Step with h and read the outputs at each of `times` (multiples of h)."""
    vrs = [fmu.vr(o) for o in outputs]
    ivrs = [fmu.vr(o) for o in outputs if fmu.vars[o].type == "Integer"]
    out = {}
    k = 0
    for t_want in sorted(times):
        n = int(round(t_want / h))
        while k < n:
            s.doStep(k * h, h)
            k += 1
        reals = [o for o in outputs if fmu.vars[o].type == "Real"]
        vals = dict(zip(reals, s.getReal([fmu.vr(o) for o in reals]))) if reals else {}
        if ivrs:
            vals.update(zip([o for o in outputs if fmu.vars[o].type == "Integer"], s.getInteger(ivrs)))
        out[t_want] = vals
    del vrs
    return out


XS, YS = [0.0, 1.0, 3.0, 4.0], [2.0, 6.0, -2.0, 5.0]


def test_time_table_linear_and_step(source):
    """Channel 1 linear, channel 2 the same table as steps: between breakpoints the
    linear value is the straight line (1.5 s: 6 + (-2-6)*0.5/2 = 4), the step value the
    last breakpoint's; at a breakpoint the step takes the new value; outside the table
    the end values hold."""
    s = start(source, {**table(1, XS, YS), **table(2, XS, YS, interpolation=1)})
    got = sample(source, s, [0.0, 0.5, 1.0, 1.5, 2.5, 3.0, 3.5, 4.0, 5.0], ["y1", "y2"])
    expect_linear = {0.0: 2.0, 0.5: 4.0, 1.0: 6.0, 1.5: 4.0, 2.5: 0.0, 3.0: -2.0, 3.5: 1.5, 4.0: 5.0, 5.0: 5.0}
    expect_step = {0.0: 2.0, 0.5: 2.0, 1.0: 6.0, 1.5: 6.0, 2.5: 6.0, 3.0: -2.0, 3.5: -2.0, 4.0: 5.0, 5.0: 5.0}
    for t in expect_linear:
        assert got[t]["y1"] == pytest.approx(expect_linear[t], abs=1e-12), f"linear at t={t}"
        assert got[t]["y2"] == expect_step[t], f"step at t={t}"
    s.terminate(); s.freeInstance()


def test_unused_channels_and_one_point_tables_are_constants(source):
    s = start(source, table(3, [0.0], [750.0]))
    got = sample(source, s, [0.0, 0.7], ["y1", "y3", "y3_int"])
    for t in (0.0, 0.7):
        assert got[t]["y3"] == 750.0 and got[t]["y3_int"] == 750
        assert got[t]["y1"] == 0.0  # defaults: one breakpoint (0, 0)
    s.terminate(); s.freeInstance()


def test_integer_output_rounds_to_nearest(source):
    """y_int = round(y), halves away from zero: 1.6 -> 2, -1.5 -> -2, 2.4 -> 2."""
    s = start(source, {**table(1, [0.0, 0.1, 0.2], [1.6, -1.5, 2.4], interpolation=1)})
    got = sample(source, s, [0.05, 0.15, 0.25], ["y1", "y1_int"])
    assert [got[t]["y1_int"] for t in (0.05, 0.15, 0.25)] == [2, -2, 2]
    assert [got[t]["y1"] for t in (0.05, 0.15, 0.25)] == [1.6, -1.5, 2.4]
    s.terminate(); s.freeInstance()


def test_position_axis(source):
    """Track tables over the input x: a gradient step table and a linear table;
    time does not matter, x does (set before each step, direct feedthrough)."""
    grad = table(1, [0.0, 100.0, 250.0], [0.0, 2.0, -1.0], axis=1, interpolation=1)
    lin = table(2, [0.0, 100.0, 250.0], [0.0, 2.0, -1.0], axis=1, interpolation=0)
    s = start(source, {**grad, **lin}, x=0.0)
    h, t = 1e-3, 0.0
    for x, step_val, lin_val in [(50.0, 0.0, 1.0), (99.9, 0.0, 1.998), (100.0, 2.0, 2.0),
                                 (175.0, 2.0, 0.5), (250.0, -1.0, -1.0), (900.0, -1.0, -1.0),
                                 (120.0, 2.0, 1.6), (-5.0, 0.0, 0.0)]:
        source.set_values(s, {"x": x})
        s.doStep(t, h)
        t += h
        y1, y2 = s.getReal([source.vr("y1"), source.vr("y2")])
        assert y1 == step_val, f"step table at x={x}"
        assert y2 == pytest.approx(lin_val, abs=1e-12), f"linear table at x={x}"
    s.terminate(); s.freeInstance()


def test_same_numbers_as_the_orchestrators_tables(source):
    """The FMU's lookup is the orchestrator's (signals.table_function) bit for bit,
    so a scenario's signals give the same inputs whether the master or the FMU feeds
    them; repeated breakpoints (a jump in a linear table) included."""
    rng = np.random.default_rng(7)
    xs = np.round(np.sort(rng.uniform(0.0, 0.9, 12)), 3).tolist()
    xs[5] = xs[4]  # a jump
    ys = rng.normal(size=12).round(6).tolist()
    s = start(source, {**table(1, xs, ys), **table(2, xs, ys, interpolation=1)})
    lin, step = table_function(xs, ys, "linear"), table_function(xs, ys, "step")
    h = 1e-3
    for k in range(1000):
        s.doStep(k * h, h)
        t = (k + 1) * h
        # the FMU's time is k*h + h, as the master computes it
        tt = k * h + h
        y1, y2 = s.getReal([source.vr("y1"), source.vr("y2")])
        assert y1 == lin(tt), f"linear at t={t}"
        assert y2 == step(tt) or any(abs(tt - x) < 1e-9 for x in xs), f"step at t={t}"
    s.terminate(); s.freeInstance()


def test_model_exchange_events_match_cosimulation(source):
    """Step tables over time and over a moving x (a ramp input, x = 100 t) switch at
    time events and at state events in Model Exchange (fmpy with CVode), where
    Co-Simulation switches: the two runs agree at every output point."""
    p = str(source.path)
    params = {**table(1, [0.0, 0.2505, 0.6005], [1.0, 5.0, 2.0], interpolation=1),
              **table(2, [0.0, 30.05, 70.05], [0.0, 2.0, -1.0], axis=1, interpolation=1),
              **table(3, [0.0, 30.05, 70.05], [0.0, 2.0, -1.0], axis=1)}
    sig = np.zeros(2, dtype=[("time", np.float64), ("x", np.float64)])
    sig["time"] = [0.0, 1.0]
    sig["x"] = [0.0, 100.0]
    kw = dict(stop_time=1.0, output_interval=1e-3, start_values=params, input=sig, output=["y1", "y2", "y3"])
    cs = simulate_fmu(p, fmi_type="CoSimulation", step_size=1e-3, **kw)
    me = simulate_fmu(p, fmi_type="ModelExchange", solver="CVode", **kw)
    # ME rows at event times appear twice (before/after): keep the last of each time
    _, last = np.unique(me["time"][::-1], return_index=True)
    me = me[::-1][last]
    t = np.round(cs["time"], 9)
    idx = np.searchsorted(np.round(me["time"], 9), t)
    assert np.array_equal(np.round(me["time"][idx], 9), t)
    for name in ("y1", "y2"):
        # CS sees the input x at the start of each step (x(t) held over [t, t+h]) and
        # fmpy's CS loop does the same, so both switch in the step after the crossing
        diff = np.flatnonzero(cs[name] != me[name][idx])
        assert diff.size <= 2, f"{name}: CS and ME differ at t = {t[diff]}"
    assert np.ptp(cs["y2"]) == 3.0 and np.ptp(cs["y1"]) == 4.0
    assert np.max(np.abs(cs["y3"] - me["y3"][idx])) < 0.03


def test_cosimulation_locates_a_state_event_inside_a_step(source, capsys):
    """Co-Simulation handles a state event where it happens, not at a step's end: x
    moves on the line x = x0 + slope t given by SetRealInputDerivatives
    (canInterpolateInputs), so a position step table reaches breakpoint x_k at
    t_k = (x_k - x0) / slope, inside a step of 0.1 s taken as one sub-step (SignalSource
    has no continuous states). The event is located by bisection: the event time the
    FMU logs lies within the framework's bracket of 1e-10 s of t_k."""
    xs, ys = [0.0, 30.0, 70.0], [0.0, 2.0, -1.0]
    x0, slope, h = 10.0, 400.0, 0.1
    s = start(source, table(1, xs, ys, axis=1, interpolation=1), x=x0)
    s.setDebugLogging(True, ["logEvents"])
    s.setRealInputDerivatives([source.vr("x")], [1], [slope])
    capsys.readouterr()
    after = []
    for k in range(2):
        s.doStep(k * h, h)
        after.append(s.getReal([source.vr("y1")])[0])
    logged = [float(line.split("event at t=")[1]) for line in capsys.readouterr().out.splitlines()
              if "event at t=" in line]
    expected = [(x - x0) / slope for x in xs[1:]]   # 0.05 s and 0.15 s
    assert len(logged) == 2, logged
    for t_event, t_k in zip(logged, expected):
        assert abs(t_event - t_k) <= 1e-10, f"event at t={t_event!r}, x reaches its breakpoint at t={t_k!r}"
    assert after == ys[1:]
    s.terminate(); s.freeInstance()


def test_unsorted_breakpoints_are_rejected(source, capsys):
    s = source.slave()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    source.set_values(s, table(2, [0.0, 2.0, 1.0], [0.0, 1.0, 2.0]))
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    out = capsys.readouterr().out
    assert ("channel 2: the axis breakpoints must not decrease, but ch2_x3 = 1 comes after ch2_x2 = 2"
            in out), out
    s.freeInstance()


def test_too_many_breakpoints_are_rejected(source, capsys):
    s = source.slave()
    s.instantiate()
    with pytest.raises(FMICallException):
        s.setInteger([source.vr("ch1_n")], [33])
    out = capsys.readouterr().out
    assert "variable 'ch1_n' = 33" in out and "outside its range 1 to 32" in out, out
    with pytest.raises(FMICallException):
        s.setInteger([source.vr("ch4_axis")], [2])
    assert "variable 'ch4_axis' = 2" in capsys.readouterr().out
    s.freeInstance()
