"""The native engine on several threads (orchestrator/native/threads.py and the
kernel's worker pool) against one thread: under Jacobi the same system gives the same
recorded bytes for any thread count, a run that stops names the component, call and
time one thread names (the first in stepping order) and keeps the same rows and
warnings; Gauss-Seidel steps on one thread; a bad thread count is a clear error."""
from __future__ import annotations

import ctypes
import json
import logging

import pytest

import orchestrator
from orchestrator import native
from orchestrator.api import prepare
from orchestrator.cli import main
from orchestrator.master import Master
from orchestrator.results import RunData
from tests.support.replicated import replicated_scenario


def run_threads(scenario, threads: int | None, **options) -> RunData:
    """One native run of a scenario (name or document) on ``threads`` threads."""
    data = Master(prepare(scenario, **options)).run(engine="native", threads=threads)
    assert data.engine == "native", "the native engine fell back to Python"
    return data


def assert_same_bytes(one: RunData, other: RunData) -> None:
    """Same end, same rows, every recorded column the same bytes."""
    assert (other.complete, other.error, other.steps_done) == (one.complete, one.error, one.steps_done)
    assert other.time_s.tobytes() == one.time_s.tobytes()
    assert list(other.columns) == list(one.columns)
    for name, column in one.columns.items():
        assert other.columns[name].tobytes() == column.tobytes(), name


# -- the thread rule and the groups -------------------------------------------------------

def test_default_count_is_the_cores_with_enough_components_per_thread():
    per = native.MIN_COMPONENTS_PER_THREAD
    assert native.default_threads(5, cores=2) == 1            # one train: too small to gain
    assert native.default_threads(2 * per - 1, cores=2) == 1
    assert native.default_threads(2 * per, cores=2) == 2
    assert native.default_threads(100, cores=2) == 2          # never more than the cores
    assert native.default_threads(100, cores=8) == 8
    assert native.thread_count(None, 100, gauss_seidel=True) == 1
    assert native.thread_count(7, 3, gauss_seidel=False) == 3  # no more threads than components


def test_groups_are_contiguous_and_balanced_by_share_of_steps():
    from orchestrator.native.threads import group_boundaries
    assert group_boundaries([1] * 10, 2) == [0, 5, 10]
    assert group_boundaries([1] * 10, 3) == [0, 3, 7, 10]
    # a component stepped every 4th base step weighs a quarter of one stepped every
    # step: 1.5 + 2.0, where halving the count would give 1.0 + 2.5
    assert group_boundaries([4, 4, 4, 4, 4, 4, 1, 1], 2) == [0, 6, 8]
    assert group_boundaries([1, 1], 5) == [0, 1, 2]


# -- bit-identical results -----------------------------------------------------------------

@pytest.mark.parametrize("scenario", ["paper1", "realistic1"])
def test_shipped_scenario_identical_on_1_2_and_3_threads(scenario):
    one = run_threads(scenario, 1, algorithm="jacobi", stop_time_s=10.0)
    assert one.complete and one.threads == 1
    for threads in (2, 3):
        other = run_threads(scenario, threads, algorithm="jacobi", stop_time_s=10.0)
        assert other.threads == threads
        assert_same_bytes(one, other)


def test_many_trains_identical_on_1_and_2_threads_and_each_train_is_the_single_train():
    """Twelve independent copies of realistic1's train (60 FMUs): one and two threads
    record the same bytes, and every copy records what realistic1 alone records (so
    no thread read another's half-written outputs)."""
    doc = replicated_scenario("realistic1", 12, stop_time_s=3.0)
    one, two = run_threads(doc, 1), run_threads(doc, 2)
    assert one.complete and two.threads == 2
    assert_same_bytes(one, two)
    alone = run_threads("realistic1", 1, algorithm="jacobi", stop_time_s=3.0)
    for i in (0, 5, 6, 11):   # both ends of both groups
        for name, column in alone.columns.items():
            assert two.columns[f"t{i}_{name}"].tobytes() == column.tobytes(), (i, name)


# -- failures and warnings: what one thread reports -----------------------------------------

def curve_failures(radii_at: dict[int, float]) -> dict:
    """Four realistic1 trains, train i given a curve radius the vehicle rejects (20 m)
    from time radii_at[i]: the run stops there."""
    doc = replicated_scenario("realistic1", 4, stop_time_s=2.0)
    for i, t in radii_at.items():
        doc["signals"][f"curve_{i}"] = {"type": "time_table", "interpolation": "step", "time_s": [0, t],
                                        "values": [0, 20], "to": [f"t{i}_vehicle.curve_radius"]}
        doc["signals"].pop(f"curve_radius_{i}", None)
    return doc


@pytest.mark.parametrize("radii_at, failing", [
    ({1: 0.7, 3: 0.7}, "t1_vehicle"),   # both groups fail in one step: the first in stepping order
    ({0: 0.9, 3: 0.6}, "t3_vehicle"),   # the second group fails first in time
])
def test_fmu_error_in_a_thread_reported_as_on_one_thread(radii_at, failing):
    doc = curve_failures(radii_at)
    one = run_threads(doc, 1)
    assert not one.complete and one.error.startswith(f"{failing}: ") and "curve_radius" in one.error, one.error
    for threads in (2, 3):
        assert_same_bytes(one, run_threads(doc, threads))


DO_STEP_TYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
GET_TYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)


def wrap_calls(monkeypatch, failing: dict[str, tuple[str, float, int]]) -> None:
    """Makes the native engine's calls of some components return a status from a time
    on: failing[component] = (call, t_from, status), call "do_step" or "get" (the Real
    outputs' getter, in the step whose doStep started at t_from or later). The
    wrappers are ctypes callbacks, so they run in the kernel's worker threads too
    (taking the GIL there, as FMU log messages do)."""
    keep_alive = []
    build = native.NativeEngine.__init__

    def build_and_wrap(self, *args, **kwargs):
        build(self, *args, **kwargs)
        self.keep_alive = keep_alive
        for name, (call, t_from, status) in failing.items():
            component = self._components[self.names.index(name)]
            real_step, real_get, clock = DO_STEP_TYPE(component.do_step), GET_TYPE(component.get[0]), [0.0]

            def do_step(instance, t, h, no_prior, real_step=real_step, clock=clock, call=call, t_from=t_from,
                        status=status):
                clock[0] = t
                result = real_step(instance, t, h, no_prior)
                return status if call == "do_step" and t >= t_from - 1e-9 else result

            def get(instance, vr, n, values, real_get=real_get, clock=clock, call=call, t_from=t_from,
                    status=status):
                result = real_get(instance, vr, n, values)
                return status if call == "get" and clock[0] >= t_from - 1e-9 else result
            wrapped_step, wrapped_get = DO_STEP_TYPE(do_step), GET_TYPE(get)
            keep_alive.extend([wrapped_step, wrapped_get])
            component.do_step = ctypes.cast(wrapped_step, ctypes.c_void_p).value
            component.get[0] = ctypes.cast(wrapped_get, ctypes.c_void_p).value
    monkeypatch.setattr(native.NativeEngine, "__init__", build_and_wrap)


@pytest.mark.parametrize("failing, reported", [
    # one thread makes every set and doStep of a macro step before any get: train 0's
    # output get fails (first group) and train 3's doStep fails (second group) in one
    # step, and train 3's doStep is what one thread reports (a get names the time it
    # reads the outputs at, the step's end)
    ({"t0_vehicle": ("get", 0.5, 3), "t3_vehicle": ("do_step", 0.5, 3)}, "t3_vehicle: fmi2DoStep at t = 0.5 s"),
    ({"t0_vehicle": ("get", 0.5, 3)}, "t0_vehicle: fmi2Get (outputs) at t = 0.501 s"),
    ({"t1_controller": ("get", 0.5, 3), "t2_controller": ("get", 0.5, 3)},
     "t1_controller: fmi2Get (outputs) at t = 0.501 s"),
])
def test_failed_call_in_a_thread_reported_as_on_one_thread(monkeypatch, failing, reported):
    wrap_calls(monkeypatch, failing)
    doc = replicated_scenario("realistic1", 4, stop_time_s=1.0)
    one = run_threads(doc, 1)
    assert not one.complete and one.error.startswith(reported), one.error
    assert_same_bytes(one, run_threads(doc, 2))


def logged_runs(doc: dict, caplog) -> tuple[dict[int, RunData], dict[int, list]]:
    """The runs on one and two threads, and what each logged at WARNING and above
    from the master's and the FMUs' loggers (logger name and message, in order)."""
    runs, logs = {}, {}
    for threads in (1, 2):
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            runs[threads] = run_threads(doc, threads)
        logs[threads] = [(r.name, r.getMessage()) for r in caplog.records if r.name.startswith("orchestrator.")]
    return runs, logs


def test_warnings_from_threads_logged_in_stepping_order(monkeypatch, caplog):
    """Warning statuses from both groups' doSteps (trains 0 and 3, every step from
    0.1 s) are logged as one thread logs them: the same messages in the same order,
    the first KERNEL_MAX_WARNINGS of a chunk one by one."""
    wrap_calls(monkeypatch, {"t0_vehicle": ("do_step", 0.1, 1), "t3_vehicle": ("do_step", 0.1, 1)})
    runs, logs = logged_runs(replicated_scenario("realistic1", 4, stop_time_s=0.3), caplog)
    assert all(data.complete and data.threads == threads for threads, data in runs.items())
    assert logs[1] == logs[2]
    names = [name for name, _ in logs[1]]
    assert names[:2] == ["orchestrator.fmu.t0_vehicle", "orchestrator.fmu.t3_vehicle"]


# -- Gauss-Seidel, and bad counts ------------------------------------------------------------

def test_gauss_seidel_steps_on_one_thread_with_a_log_line(caplog):
    with caplog.at_level(logging.INFO, logger="orchestrator.native"):
        data = run_threads("realistic1", 2, algorithm="gauss-seidel", stop_time_s=2.0)
    assert data.complete and data.threads == 1
    lines = [r.getMessage() for r in caplog.records if "threads" in r.getMessage()]
    assert len(lines) == 1 and "Gauss-Seidel" in lines[0] and "1 thread" in lines[0]
    assert_same_bytes(run_threads("realistic1", 1, algorithm="gauss-seidel", stop_time_s=2.0), data)


@pytest.mark.parametrize("threads", [0, -1, native.MAX_THREADS + 1, 2.5, True])
def test_bad_thread_count_is_a_clear_error(threads):
    with pytest.raises(ValueError, match=r"threads must be"):
        orchestrator.run("paper2", stop_time_s=0.1, threads=threads)


@pytest.mark.parametrize("text", ["0", "-2", str(native.MAX_THREADS + 1), "two"])
def test_cli_bad_threads_exit_2(text, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "paper2", "--stop", "0.1", "--out", str(tmp_path / "out"), "--quiet", "--no-plots",
              "--threads", text])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--threads" in err and f"a whole number from 1 to {native.MAX_THREADS}, not '{text}'" in err
    assert not (tmp_path / "out").exists()


def test_cli_threads_option_same_results(tmp_path):
    doc = tmp_path / "trains.json"
    doc.write_text(json.dumps(replicated_scenario("realistic1", 4, stop_time_s=0.5)))
    for threads in ("1", "2"):
        assert main(["run", str(doc), "--out", str(tmp_path / threads), "--quiet", "--no-plots", "--csv",
                     "--threads", threads]) == 0
        assert json.loads((tmp_path / threads / "summary.json").read_text())["threads"] == int(threads)
    assert (tmp_path / "1" / "results.csv").read_bytes() == (tmp_path / "2" / "results.csv").read_bytes()


def test_no_warning_from_a_call_one_thread_would_not_make(monkeypatch, caplog):
    """Train 0's output get fails at the step from 0.5 s; train 1's (the same group on
    two threads, later in the order) returns Warning from then on. One thread makes no
    get after the failed one, so logs no Warning of train 1 at that step: neither do
    two, and the rest of what is logged is the same."""
    wrap_calls(monkeypatch, {"t0_vehicle": ("get", 0.5, 3), "t1_vehicle": ("get", 0.5, 1)})
    runs, logs = logged_runs(replicated_scenario("realistic1", 4, stop_time_s=1.0), caplog)
    assert all(data.error.startswith("t0_vehicle: fmi2Get (outputs) at t = 0.501 s") for data in runs.values())
    assert not any(name == "orchestrator.fmu.t1_vehicle" for name, _ in logs[1])
    assert logs[1] == logs[2]
