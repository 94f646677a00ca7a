"""The FMI adapter base (orchestrator.adapters.fmi) over fake FMI functions: what the
version changes (FMI 3.0's nValues argument after the values, fmi3Boolean a C bool
copied to and from the int32 exchange buffers where an fmi2Boolean is read straight
into them), doStep's arguments and the FMU's request to terminate, and the clock read
around doStep only when the run is timed.

The fakes are Python callables that take the ctypes arguments the FMU's functions take,
so the closures the adapters build are exercised without loading an FMU."""
from __future__ import annotations

import time

import numpy as np
import pytest

from orchestrator.adapters import Fmi2CoSimulation, Fmi3CoSimulation
from orchestrator.errors import SimulationError
from orchestrator.exchange import BUFFER_DTYPES, ComponentLayout, KindLayout

ADAPTERS = {2: Fmi2CoSimulation, 3: Fmi3CoSimulation}
#: the FMI type name of each kind in the function names of each version
TYPE_NAMES = {2: {"real": "Real", "integer": "Integer", "boolean": "Boolean"},
              3: {"real": "Float64", "integer": "Int32", "boolean": "Boolean"}}


class FakeFmu:
    """FMI get, set and doStep functions that record their calls; ``outputs`` are the
    values a get call writes, per function name."""

    def __init__(self, major: int):
        self.major = major
        self.calls: list[tuple] = []
        self.outputs: dict[str, list] = {}
        self.functions = {}
        for kind, type_name in TYPE_NAMES[major].items():
            self.functions[f"fmi{major}Set{type_name}"] = self._setter(f"fmi{major}Set{type_name}")
            self.functions[f"fmi{major}Get{type_name}"] = self._getter(f"fmi{major}Get{type_name}")
        self.functions[f"fmi{major}DoStep"] = self._do_step

    def _setter(self, name):
        def set_values(c, vr, n, values, *n_values):
            self.calls.append((name, list(vr[:n]), list(values[:n]), n_values))
            return 0
        return set_values

    def _getter(self, name):
        def get_values(c, vr, n, values, *n_values):
            self.calls.append((name, list(vr[:n]), n_values))
            for i, value in enumerate(self.outputs[name]):
                values[i] = value
            return 0
        return get_values

    def _do_step(self, c, t, h, no_earlier_state, *outputs):
        self.calls.append(("doStep", t, h, no_earlier_state, outputs))
        return 0


def instance(major: int, kinds: dict[str, KindLayout], buffers: dict[str, np.ndarray]):
    """An adapter of the version bound to ``buffers`` over a FakeFmu (no FMU loaded)."""
    fake = FakeFmu(major)
    inst = ADAPTERS[major].__new__(ADAPTERS[major])
    inst.name, inst.logs, inst.c, inst.f = "fake", None, None, fake.functions
    inst.bind(buffers, ComponentLayout("fake", 1, 0, kinds))
    return inst, fake


def buffers(**values) -> dict[str, np.ndarray]:
    return {kind: np.array(values.get(kind, [0]), dtype=BUFFER_DTYPES[kind]) for kind in BUFFER_DTYPES}


@pytest.mark.parametrize("major", [2, 3])
def test_inputs_are_gathered_from_the_buffers_and_set_in_the_versions_types(major):
    bufs = buffers(real=[0.5, -2.0], boolean=[0, 1, 0, 1])
    kinds = {"real": KindLayout(input_vrs=[4], input_slots=[1]),
             "boolean": KindLayout(input_vrs=[7, 8, 9], input_slots=[3, 2, 1])}
    inst, fake = instance(major, kinds, bufs)
    inst.make_set_inputs()(0.0)
    n_values = {2: lambda n: (), 3: lambda n: (n,)}[major]
    # fmi2Boolean is an int (1 stays 1); fmi3Boolean a C bool (1 becomes True)
    boolean = [1, 0, 1] if major == 2 else [True, False, True]
    assert fake.calls == [(f"fmi{major}Set{TYPE_NAMES[major]['real']}", [4], [-2.0], n_values(1)),
                          (f"fmi{major}SetBoolean", [7, 8, 9], boolean, n_values(3))]
    assert all(type(v) is type(b) for v, b in zip(fake.calls[1][2], boolean))


def test_an_fmi3_boolean_input_is_true_for_any_nonzero_buffer_value():
    inst, fake = instance(3, {"boolean": KindLayout(input_vrs=[1, 2, 3], input_slots=[0, 1, 2])},
                          buffers(boolean=[0, 2, -1]))
    inst.make_set_inputs()(0.0)
    assert fake.calls[0][2] == [False, True, True]


@pytest.mark.parametrize("major", [2, 3])
def test_outputs_land_in_their_buffer_slots_and_nowhere_else(major):
    bufs = buffers(real=[9.0, 9.0, 9.0], integer=[9, 9], boolean=[9, 9, 9, 9])
    kinds = {"real": KindLayout(output_vrs=[1], output_start=1),
             "integer": KindLayout(output_vrs=[2], output_start=0),
             "boolean": KindLayout(output_vrs=[3, 5], output_start=1)}
    inst, fake = instance(major, kinds, bufs)
    names = TYPE_NAMES[major]
    fake.outputs = {f"fmi{major}Get{names['real']}": [3.25], f"fmi{major}Get{names['integer']}": [-7],
                    f"fmi{major}GetBoolean": [True, False]}
    inst.make_get_outputs()(0.0)
    assert bufs["real"].tolist() == [9.0, 3.25, 9.0]
    assert bufs["integer"].tolist() == [-7, 9]
    assert bufs["boolean"].tolist() == [9, 1, 0, 9]
    n_values = (2,) if major == 3 else ()
    assert (f"fmi{major}GetBoolean", [3, 5], n_values) in fake.calls


@pytest.mark.parametrize("major", [2, 3])
def test_recorded_extras_are_read_by_their_own_get_calls(major):
    bufs = buffers(boolean=[0, 0, 0])
    inst, fake = instance(major, {"boolean": KindLayout(output_vrs=[1], output_start=0,
                                                        extra_vrs=[6, 4], extra_start=1)}, bufs)
    fake.outputs = {f"fmi{major}GetBoolean": [True, True]}
    inst.make_get_outputs(extra=True)(0.0)
    assert bufs["boolean"].tolist() == [0, 1, 1]
    assert [call[1] for call in fake.calls] == [[6, 4]]


class CountingClock:
    """Stands for time.perf_counter: each read is 0.25 s after the one before."""

    def __init__(self):
        self.reads = 0

    def __call__(self) -> float:
        self.reads += 1
        return 0.25 * self.reads


@pytest.mark.parametrize("major", [2, 3])
def test_do_step_reads_the_clock_only_when_timing(major, monkeypatch):
    clock = CountingClock()
    monkeypatch.setattr(time, "perf_counter", clock)
    inst, fake = instance(major, {}, buffers())
    step = inst.make_do_step(timing=None)
    for k in range(5):
        step(k * 0.1, 0.1)
    assert clock.reads == 0
    assert len(fake.calls) == 5
    timing = [1.0]
    timed = inst.make_do_step(timing=timing)
    for k in range(4):
        timed(k * 0.1, 0.1)
    assert clock.reads == 8 and timing[0] == pytest.approx(1.0 + 4 * 0.25)


@pytest.mark.parametrize("major", [2, 3])
@pytest.mark.parametrize("rollback", [False, True])
def test_do_step_arguments(major, rollback):
    inst, fake = instance(major, {}, buffers())
    inst.make_do_step(rollback=rollback)(1.5, 0.01)
    name, t, h, no_earlier_state, outputs = fake.calls[0]
    assert (t, h, bool(no_earlier_state)) == (1.5, 0.01, not rollback)
    # fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
    assert len(outputs) == (4 if major == 3 else 0)


def test_an_fmi3_request_to_terminate_stops_the_run():
    inst, fake = instance(3, {}, buffers())

    def do_step_asking_to_terminate(c, t, h, no_earlier_state, event, terminate, early, last):
        terminate._obj.value = True  # what the FMU writes through the pointer
        return 0
    fake.functions["fmi3DoStep"] = do_step_asking_to_terminate
    step = inst.make_do_step()
    with pytest.raises(SimulationError, match="fake: fmi3DoStep at t = 2 s.*asked to terminate"):
        step(2.0, 0.1)
