"""FMU calls from a hostile or careless importer: FMU states of
another model, truncated and corrupted serialized states, non-finite and absurd
communication times, double frees, handles of another FMU, and many instantiate/free
cycles. Each must end in an error status with a message (or, for FreeInstance, in
nothing at all), never in a crash, a corrupted heap or a poisoned instance.

The hostile input is built here: states are taken from a different model or FMI
version and passed in, serialized bytes are cut short or patched where a field's value
is found (a distinctive value set first, so it occurs exactly once). These tests, with
the API misuse tests of test_fmu_conformance.py (marker fmu_misuse), also run against
a build with AddressSanitizer and UndefinedBehaviorSanitizer (.ci/sanitize), which
turns any out-of-bounds access, double free or overflowing cast into a failure."""
from __future__ import annotations

import ctypes
import os
import struct
import subprocess
import sys
import textwrap
import zipfile

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE, fmi2FMUstate
from fmpy.fmi3 import FMU3Slave

from tests.support.fmu_exercise import Loaded, start_cs
from tools.agreement.exercises import EXERCISES
from orchestrator.fmus import ALL_IDENTIFIERS, fmu_dir, fmu_path

pytestmark = pytest.mark.fmu_misuse

FMI_ERROR = 3


@pytest.fixture
def loaded(model_identifier):
    fmu = Loaded(fmu_path(model_identifier))
    yield fmu
    fmu.cleanup()


@pytest.fixture
def others():
    """Every other built-in FMU (FMI 2.0), extracted, for foreign states and handles."""
    fmus = {m: Loaded(fmu_path(m)) for m in ALL_IDENTIFIERS}
    yield fmus
    for fmu in fmus.values():
        fmu.cleanup()


def outputs(fmu, s, ex):
    return s.getReal([fmu.vr(n) for n in ex.outputs])


def run_steps(fmu, s, ex, t, n):
    for _ in range(n):
        s.doStep(t, ex.step)
        t += ex.step
    return t


# ---- FMU states of another FMU (item 3) ---------------------------------------------

def test_state_of_another_model_is_refused(loaded, model_identifier, others, capsys):
    """SetFMUstate, GetFMUstate (overwriting), SerializeFMUstate and FreeFMUstate with a
    state another model made: each refused, the instance and the state untouched."""
    ex = EXERCISES[model_identifier]
    s = start_cs(loaded, ex)
    t = run_steps(loaded, s, ex, 0.0, 20)
    before = outputs(loaded, s, ex)
    for name, other in others.items():
        if name == model_identifier:
            continue
        o = start_cs(other, EXERCISES[name], name="other")
        foreign = o.getFMUstate()
        assert s.dll.fmi2SetFMUstate(s.component, foreign) == FMI_ERROR
        target = fmi2FMUstate(foreign.value)
        assert s.dll.fmi2GetFMUstate(s.component, ctypes.byref(target)) == FMI_ERROR
        buffer = ctypes.create_string_buffer(1 << 16)
        assert s.dll.fmi2SerializeFMUstate(s.component, foreign, buffer, len(buffer)) == FMI_ERROR
        assert s.dll.fmi2FreeFMUstate(s.component, ctypes.byref(target)) == FMI_ERROR
        assert target.value == foreign.value, "a refused free must leave the state alone"
        o.setFMUstate(foreign)   # still a valid state of its own model
        o.freeFMUstate(foreign)
        o.terminate()
        o.freeInstance()
    out = capsys.readouterr().out
    assert "fmi2SetFMUstate: the FMU state belongs to another FMU" in out
    assert "fmi2FreeFMUstate: the FMU state belongs to another FMU" in out
    assert outputs(loaded, s, ex) == before
    run_steps(loaded, s, ex, t, 5)
    s.terminate()
    s.freeInstance()


def test_state_of_the_other_fmi_version_is_refused(model_identifier, tmp_path, capsys):
    """The same model's FMI 3.0 state (malloc'ed, not from the FMI 2.0 importer's
    allocator) given to the FMI 2.0 binary."""
    fmu2 = Loaded(fmu_path(model_identifier))
    path3 = fmu_path(model_identifier, fmi_version=3)
    md3 = read_model_description(str(path3))
    dir3 = extract(str(path3), unzipdir=str(tmp_path))
    try:
        s = start_cs(fmu2, EXERCISES[model_identifier])
        s3 = FMU3Slave(guid=md3.guid, unzipDirectory=dir3, modelIdentifier=md3.coSimulation.modelIdentifier,
                       instanceName="fmi3")
        s3.instantiate()
        state3 = s3.getFMUState()
        assert s.dll.fmi2SetFMUstate(s.component, state3) == FMI_ERROR
        assert "FMI 3.0" in capsys.readouterr().out
        s3.freeFMUState(state3)
        s3.freeInstance()
        s.freeInstance()
    finally:
        fmu2.cleanup()


def test_memory_without_a_state_tag_is_refused(loaded, model_identifier, capsys):
    s = start_cs(loaded, EXERCISES[model_identifier])
    zeros = ctypes.create_string_buffer(1 << 16)
    assert s.dll.fmi2SetFMUstate(s.component, zeros) == FMI_ERROR
    assert s.dll.fmi2SetFMUstate(s.component, None) == FMI_ERROR
    assert "no state tag" in capsys.readouterr().out
    s.freeInstance()


# ---- serialized states: every field checked (item 3) ---------------------------------

def serialized(s):
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    s.freeFMUstate(state)
    return blob


def patched(blob: bytes, old: bytes, new: bytes) -> bytes:
    assert blob.count(old) == 1, "the distinctive value must occur exactly once in the state"
    return blob.replace(old, new)


def refused(s, blob, capsys) -> str:
    with pytest.raises(FMICallException):
        s.deSerializeFMUstate(blob)
    return capsys.readouterr().out


def test_truncated_extended_and_foreign_bytes_are_refused(loaded, model_identifier, others, capsys):
    ex = EXERCISES[model_identifier]
    s = start_cs(loaded, ex)
    run_steps(loaded, s, ex, 0.0, 10)
    blob = serialized(s)
    for bad in (b"", blob[:16], blob[:len(blob) // 2], blob[:-1], blob + b"\0"):
        assert "bytes where" in refused(s, bad, capsys)
    guid = loaded.md.guid.encode()
    other_guid = guid[:1] + (b"0" if guid[1:2] != b"0" else b"1") + guid[2:]
    assert "not a state of this FMU" in refused(s, patched(blob, guid, other_guid), capsys)
    for name, other in others.items():
        if name != model_identifier:
            o = start_cs(other, EXERCISES[name], name="other")
            assert "DeSerializeFMUstate" in refused(s, serialized(o), capsys)
            o.freeInstance()
    # the instance goes on, and the genuine bytes still restore
    state = s.deSerializeFMUstate(blob)
    s.setFMUstate(state)
    s.freeFMUstate(state)
    s.freeInstance()


SOLVER_STEP_MARK = 1.2345678901234567e-4   # in range (1e-9 .. 1 s), so it occurs once


def test_solver_step_out_of_range_or_nan_is_refused(loaded, model_identifier, capsys):
    """A state whose solver_step is 0 would divide by zero in the next DoStep."""
    ex = EXERCISES[model_identifier]
    s = loaded.slave()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    loaded.set_values(s, {**ex.start_values, **ex.inputs, "solver_step": SOLVER_STEP_MARK})
    s.exitInitializationMode()
    s.doStep(0.0, ex.step)
    blob = serialized(s)
    mark = struct.pack("<d", SOLVER_STEP_MARK)
    for bad, message in ((0.0, "'solver_step' = 0 [s] is outside its range 1e-09 to 1"),
                         (2.0, "'solver_step' = 2 [s] is outside its range"),
                         (float("nan"), "variable 'solver_step' is nan"),
                         (float("-inf"), "variable 'solver_step' is -inf")):
        out = refused(s, patched(blob, mark, struct.pack("<d", bad)), capsys)
        assert "the serialized state is refused: " in out and message in out, out
    s.freeInstance()


CALCULATED = {"MotorGroup": "kp_current", "VehicleDynamics": "Jeqv"}


@pytest.mark.parametrize("model, name", sorted(CALCULATED.items()))
def test_calculated_parameter_that_does_not_follow_is_refused(model, name, capsys):
    """Jeqv = 0 (VehicleDynamics) would divide by zero; a calculated parameter must be
    what the parameters give."""
    fmu = Loaded(fmu_path(model))
    try:
        s = start_cs(fmu, EXERCISES[model])
        value = s.getReal([fmu.vr(name)])[0]
        assert value != 0.0
        blob = serialized(s)
        out = refused(s, patched(blob, struct.pack("<d", value), struct.pack("<d", 0.0)), capsys)
        assert f"calculated parameter '{name}' = 0 does not follow from the parameters" in out, out
        s.freeInstance()
    finally:
        fmu.cleanup()


def test_motor_group_cached_limits_that_do_not_follow_are_refused(capsys):
    """MotorGroup caches its torque limit per v_dc and omega_m (ModelInternal); a state
    whose cache (and the outputs copied from it) was forged is refused."""
    fmu = Loaded(fmu_path("MotorGroup"))
    try:
        s = start_cs(fmu, EXERCISES["MotorGroup"])
        s.doStep(0.0, 1e-3)
        limit = s.getReal([fmu.vr("torque_max_motoring")])[0]
        blob = serialized(s)
        old, new = struct.pack("<d", limit), struct.pack("<d", 2.0 * limit)
        assert blob.count(old) >= 2   # the output and the cache
        out = refused(s, blob.replace(old, new), capsys)
        assert "cached limits" in out and "do not follow from the parameters" in out, out
        s.freeInstance()
    finally:
        fmu.cleanup()


def test_signal_source_segment_outside_its_table_is_refused(capsys):
    """The latched step segment indexes the breakpoint table: an index beyond it would
    read outside the instance."""
    fmu = Loaded(fmu_path("SignalSource"))
    counts = (7, 11, 13, 17, 19, 23)   # all breakpoints at 0: segment n - 1 from t = 0 on
    try:
        s = fmu.slave()
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for c, n in enumerate(counts, start=1):
            fmu.set_values(s, {f"ch{c}_n": n, f"ch{c}_interpolation": 1})
        s.exitInitializationMode()
        s.doStep(0.0, 1e-3)
        blob = serialized(s)
        segments = struct.pack("<6i", *(n - 1 for n in counts))
        for bad in (1000, 7, -2, -2**31):
            forged = struct.pack("<6i", bad, *(n - 1 for n in counts[1:]))
            out = refused(s, patched(blob, segments, forged), capsys)
            assert f"channel 1: latched breakpoint index {bad} is outside -1 to 6" in out, out
        s.freeInstance()
    finally:
        fmu.cleanup()


# ---- DoStep with non-finite or absurd times (item 4) ---------------------------------

def do_step_status(s, t, h) -> int:
    return s.dll.fmi2DoStep(s.component, ctypes.c_double(t), ctypes.c_double(h), 1)


def test_non_finite_and_absurd_steps_are_refused(loaded, model_identifier, capsys):
    ex = EXERCISES[model_identifier]
    s = start_cs(loaded, ex)
    solver_step = s.getReal([loaded.vr("solver_step")])[0]
    before = outputs(loaded, s, ex)
    nan, inf = float("nan"), float("inf")
    cases = [
        (nan, ex.step, "communication point nan is not finite"),
        (inf, ex.step, "communication point inf is not finite"),
        (-inf, ex.step, "communication point -inf is not finite"),
        (0.0, nan, "communication step size nan must be positive and finite"),
        (0.0, inf, "communication step size inf must be positive and finite"),
        (0.0, 0.0, "communication step size 0 must be positive"),
        (0.0, -1.0, "communication step size -1 must be positive"),
        (0.0, 1e300, "communication step size 1e+300 s would take"),
        # (PowerSupply's pre-charge takes even smaller sub-steps than solver_step)
        (0.0, 2e8 * solver_step, f"communication step size {2e8 * solver_step:g} s would take "),
    ]
    for t, h, message in cases:
        assert do_step_status(s, t, h) == FMI_ERROR, (t, h)
        out = capsys.readouterr().out
        assert f"fmi2DoStep: {message}" in out, (t, h, out)
        assert "sub-steps" not in message or "more than the 1e+08 one DoStep may take" in out, out
    assert outputs(loaded, s, ex) == before, "a refused step changed the outputs"
    assert s.getRealStatus(2) == 0.0   # fmi2LastSuccessfulTime: still at the start
    s.doStep(0.0, ex.step)                 # the instance goes on from where it was
    s.freeInstance()


@pytest.mark.parametrize("start, h", [(1e17, 1e-3), (1.7e308, 1e308)])
def test_step_that_does_not_advance_the_time_is_refused(start, h, capsys):
    """At t = 1e17 s a millisecond is below the time's resolution (t + h == t); at
    1.7e308 t + h overflows."""
    fmu = Loaded(fmu_path("SlipController"))
    try:
        s = fmu.slave()
        s.instantiate()
        s.setupExperiment(startTime=start)
        s.enterInitializationMode()
        s.exitInitializationMode()
        assert do_step_status(s, start, h) == FMI_ERROR
        assert "does not advance the time" in capsys.readouterr().out
        s.freeInstance()
    finally:
        fmu.cleanup()


def test_fmi3_do_step_checks_the_same(model_identifier, tmp_path, capsys):
    path = fmu_path(model_identifier, fmi_version=3)
    md = read_model_description(str(path))
    unzipped = extract(str(path), unzipdir=str(tmp_path))
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="fmi3")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    last = ctypes.c_double(-1.0)
    flags = [ctypes.c_bool() for _ in range(3)]
    for t, h in ((float("nan"), 1e-3), (0.0, float("inf")), (0.0, 1e300)):
        status = s.dll.fmi3DoStep(s.component, ctypes.c_double(t), ctypes.c_double(h), True,
                                  *(ctypes.byref(f) for f in flags), ctypes.byref(last))
        assert status == FMI_ERROR and last.value == 0.0, (t, h)
    out = capsys.readouterr().out
    assert "fmi3DoStep: communication point nan is not finite" in out
    assert "fmi3DoStep: communication step size 1e+300 s would take" in out
    s.doStep(0.0, 1e-3)
    s.freeInstance()


# ---- instances: double free, handles of another FMU, many cycles (item 5) ------------

class CountingAllocator:
    """FMI 2.0 memory callbacks that record every allocation and free (and free only
    what they allocated, once), so a double free shows as a count, not a crash."""

    def __init__(self):
        self.libc = ctypes.CDLL(None)
        self.libc.calloc.restype = ctypes.c_void_p
        self.libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        self.libc.free.argtypes = [ctypes.c_void_p]
        self.live, self.frees_of_dead = set(), []
        self.allocations = 0
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = defaultCallbacks.logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(self.allocate)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(self.free)

    def allocate(self, n, size):
        p = self.libc.calloc(n, size)
        self.live.add(p)
        self.allocations += 1
        return p

    def free(self, p):
        if p is None:
            return
        if p not in self.live:
            self.frees_of_dead.append(p)
            return
        self.live.discard(p)
        self.libc.free(p)


def test_double_free_frees_once_and_many_cycles_leave_nothing(loaded, model_identifier):
    ex = EXERCISES[model_identifier]
    memory = CountingAllocator()
    for cycle in range(300):
        s = loaded.slave(f"cycle{cycle}")
        s.instantiate(callbacks=memory.callbacks)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        loaded.set_values(s, ex.start_values)
        s.exitInitializationMode()
        s.doStep(0.0, ex.step)
        state = s.getFMUstate()
        copy = s.deSerializeFMUstate(s.serializeFMUstate(state))
        s.setFMUstate(copy)
        s.freeFMUstate(copy)
        s.freeFMUstate(state)
        s.terminate()
        s.fmi2FreeInstance(s.component)
        s.dll.fmi2FreeInstance(s.component)   # the second free: ignored
        s.freeLibrary()
    assert memory.frees_of_dead == [], "freeMemory was called for memory freed already"
    assert memory.live == set(), f"{len(memory.live)} blocks never freed"
    assert memory.allocations == 300 * 3   # instance, two states per cycle


def test_handle_of_another_fmu_or_garbage_is_refused(loaded, model_identifier, others):
    """A MotorGroup instance passed to PowerSupply's functions (an importer mixing up
    its handles), and a block of zeros: refused, and FreeInstance leaves them alone."""
    name = next(m for m in ALL_IDENTIFIERS if m != model_identifier)
    mine = start_cs(loaded, EXERCISES[model_identifier])
    theirs = start_cs(others[name], EXERCISES[name], name="theirs")
    zeros = ctypes.create_string_buffer(1 << 16)
    for handle in (theirs.component, ctypes.cast(zeros, ctypes.c_void_p)):
        assert mine.dll.fmi2DoStep(handle, ctypes.c_double(0.0), ctypes.c_double(1e-3), 1) == FMI_ERROR
        vr = (ctypes.c_uint * 1)(0)
        value = (ctypes.c_double * 1)()
        assert mine.dll.fmi2GetReal(handle, vr, 1, value) == FMI_ERROR
        mine.dll.fmi2FreeInstance(handle)
    theirs.doStep(0.0, 1e-3)   # still alive: not freed by the wrong library
    theirs.freeInstance()
    mine.doStep(0.0, 1e-3)
    mine.freeInstance()


FMI3_DOUBLE_FREE = textwrap.dedent("""
    import ctypes, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    path = sys.argv[1]
    md = read_model_description(path)
    unzipped = extract(path)
    def slave(name):
        s = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        return s
    s = slave("first")
    s.dll.fmi3FreeInstance(s.component)
    s.dll.fmi3FreeInstance(s.component)          # double free: ignored
    zeros = ctypes.create_string_buffer(4096)
    s.dll.fmi3FreeInstance(ctypes.cast(zeros, ctypes.c_void_p))   # never an instance: ignored
    for k in range(2000):                         # the allocator still works
        t = slave(f"cycle{k}")
        t.enterInitializationMode(startTime=0.0)
        t.exitInitializationMode()
        t.doStep(0.0, 1e-3)
        state = t.getFMUState()
        t.freeFMUState(state)
        t.dll.fmi3FreeInstance(t.component)
    print("survived")
""")


@pytest.mark.slow
def test_fmi3_double_free_does_not_corrupt_the_process(model_identifier):
    """In a child process: without the live-instance list, glibc aborts on the second
    free (or the heap is corrupted and a later allocation crashes)."""
    path = str(fmu_path(model_identifier, fmi_version=3))
    r = subprocess.run([sys.executable, "-c", FMI3_DOUBLE_FREE, path], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and "survived" in r.stdout, (r.returncode, r.stderr[-3000:])


# ---- the sanitizer build (item 6) -----------------------------------------------------

@pytest.mark.skipif(not os.environ.get("TRACTION_SANITIZE"), reason="only in the sanitizer run (.ci/sanitize)")
def test_sanitizer_build_is_what_runs():
    """The sanitizer run really runs instrumented FMUs with the runtime loaded: otherwise
    a clean run would prove nothing."""
    assert hasattr(ctypes.CDLL(None), "__asan_init"), "the AddressSanitizer runtime is not loaded"
    for fmi_version in (2, 3):
        for model in ALL_IDENTIFIERS:
            with zipfile.ZipFile(fmu_path(model, fmi_version)) as z:
                binary = z.read(next(n for n in z.namelist() if n.endswith(f"/{model}.so")))
            for runtime in (b"__asan_report", b"__ubsan_handle_float_cast_overflow",
                            b"__ubsan_handle_divrem_overflow"):
                assert runtime in binary, f"{model} (FMI {fmi_version}.0) is not instrumented: {runtime}"
    assert str(fmu_dir()).startswith(os.environ["TRACTION_SANITIZE"])
