"""Studies (orchestrator.studies): the design, KPIs, execution sequentially, on an
embedded LocalCluster and on a separately started Dask scheduler and worker, a
worker killed mid-study, resume, failing runs, bad study files."""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator import ScenarioError, run, study
from orchestrator.cli import main
from orchestrator.studies import builtin_studies, load_study
from orchestrator.studies.kpis import KpiError, kpi_values
from orchestrator.studies.runs import resolve_run, run_key
from orchestrator.studies.samples import design_points, grid_points, paired_points, random_points

REPO = Path(__file__).resolve().parents[2]

#: paper2 for 2 s: a slip-control run of a fraction of a second.
SMALL = {
    "name": "small",
    "scenario": "paper2",
    "stop_time_s": 2.0,
    "vary": {
        "grid": {"rail_conditions": ["dry", "low"]},
        "random": {"samples": 2, "seed": 7, "quantities": {
            "controller.gamma1": {"distribution": "log_uniform", "low": 200, "high": 800},
            "controller.gamma2": {"distribution": "uniform", "low": 40, "high": 160}}},
    },
    "kpis": ["distance_m", "final(vehicle.v)", "rms(controller.slip_error)", "max_abs(controller.torque_ref)"],
}
KPIS = SMALL["kpis"]


def _kpis(table: pd.DataFrame) -> pd.DataFrame:
    return table[["rail_conditions", "controller.gamma1", "controller.gamma2", "status", *KPIS]]


# ---------------------------------------------------------------------------------
# the design and the KPIs, without running anything


def test_grid_is_the_cartesian_product_and_paired_lists_go_together():
    assert grid_points({"a": [1, 2, 3], "b": [10, 20]}) == [
        {"a": a, "b": b} for a in (1, 2, 3) for b in (10, 20)]
    assert paired_points({"a": [1, 2], "b": [10, 20]}) == [{"a": 1, "b": 10}, {"a": 2, "b": 20}]


def test_random_samples_are_numpy_pcg64_draws_in_the_written_order():
    spec = {"samples": 5, "seed": 3, "quantities": {
        "x.u": {"distribution": "uniform", "low": 1.0, "high": 2.0},
        "x.l": {"distribution": "log_uniform", "low": 10.0, "high": 1000.0},
        "x.n": {"distribution": "normal", "mean": 5.0, "std": 0.5}}}
    rng = np.random.default_rng(3)
    u = rng.uniform(1.0, 2.0, 5)
    lg = np.exp(rng.uniform(math.log(10.0), math.log(1000.0), 5))
    n = rng.normal(5.0, 0.5, 5)
    points = random_points(spec)
    assert [p["x.u"] for p in points] == list(u)
    assert [p["x.l"] for p in points] == list(lg)
    assert [p["x.n"] for p in points] == list(n)
    assert all(10.0 <= p["x.l"] <= 1000.0 for p in points)
    assert random_points(spec) == points  # the seed fixes the design


def test_the_runs_are_the_product_of_the_blocks():
    spec = load_study({**SMALL, "vary": {"grid": {"rail_conditions": ["dry", "wet", "low"]},
                                         "paired": {"vehicle.v_start": [10.5, 11.0], "vehicle.omega_w_start": [50.0, 52.0]},
                                         "random": SMALL["vary"]["random"]}})
    points = design_points(spec)
    assert len(points) == 3 * 2 * 2
    assert points[0]["rail_conditions"] == "dry" and points[-1]["rail_conditions"] == "low"
    # random is the fastest-varying block, and its draws repeat under every grid/paired point
    assert points[0]["controller.gamma2"] == points[4]["controller.gamma2"]
    # several paired groups: each is one axis, crossed with the others
    two = load_study({**SMALL, "vary": {"paired": [
        {"vehicle.v_start": [10.5, 11.0, 11.5], "vehicle.omega_w_start": [50.0, 52.0, 54.0]},
        {"controller.gamma1": [300, 400], "controller.gamma2": [60, 80]}]}})
    assert [(p["vehicle.v_start"], p["vehicle.omega_w_start"], p["controller.gamma1"], p["controller.gamma2"])
            for p in design_points(two)] == [(v, w, g1, g2) for v, w in ((10.5, 50.0), (11.0, 52.0), (11.5, 54.0))
                                             for g1, g2 in ((300, 60), (400, 80))]


def test_a_run_is_resolved_into_its_scenario_and_overrides():
    spec = load_study({"scenario": "realistic1", "stop_time_s": 5,
                       "vary": {"grid": {"scale(speed_profile)": [0.5], "value(line_voltage)": [600.0],
                                         "rail_conditions": ["wet"], "motor_1.Rq": [0.2]}},
                       "kpis": ["distance_m"]})
    base = spec.base
    resolved = resolve_run(spec, design_points(spec)[0])
    doc = resolved["scenario"]
    assert resolved["overrides"] == {"motor_1.Rq": 0.2}
    assert doc["stop_time_s"] == 5
    assert doc["signals"]["speed_profile"]["values"] == [0.5 * v for v in base["signals"]["speed_profile"]["values"]]
    assert doc["signals"]["line_voltage"]["value"] == 600.0
    assert doc["signals"]["rail"]["type"] == "constant" and doc["signals"]["rail"]["value"] == 1  # wet
    assert base["signals"]["line_voltage"]["value"] == 750.0  # the base is not touched
    # paper2's rail table: one condition per breakpoint
    spec2 = load_study({"scenario": "paper2", "vary": {"grid": {"rail_conditions": [["low", "dry", "wet"]]}},
                        "kpis": ["distance_m"]})
    assert resolve_run(spec2, design_points(spec2)[0])["scenario"]["signals"]["rail"]["values"] == [2, 0, 1]


def test_the_run_key_changes_with_any_resolved_value_and_only_then():
    spec = load_study({**SMALL, "vary": {"grid": {"controller.gamma1": [400.0, 400.0, 401.0]}}})
    keys = [run_key(resolve_run(spec, p)) for p in design_points(spec)]
    assert keys[0] == keys[1] != keys[2]


def test_kpi_statistics_are_time_averages_of_the_recorded_series():
    # unevenly spaced rows (as where events add rows): the mean and rms are trapezoidal
    # time averages over 0..2 s, not averages of the rows
    t = np.array([0.0, 0.5, 0.6, 2.0])
    y = np.array([0.0, 0.5, 0.6, -1.0])
    data = pd.DataFrame({"vehicle.v": y}, index=pd.Index(t, name="time_s"))
    kpis = load_study({**SMALL, "kpis": ["mean(vehicle.v)", "rms(vehicle.v)", "final(vehicle.v)", "min(vehicle.v)",
                                         "max(vehicle.v)", "max_abs(vehicle.v)", "distance_m",
                                         "slip_by_rail_condition.dry.slip_mean"]}).kpis
    summary = {"distance_m": 12.5, "slip_by_rail_condition": {"dry": {"slip_mean": 0.25}}}
    values = kpi_values(kpis, summary, data)
    # by hand: the areas of the three trapezoids, over 2 s
    mean = (0.5 * (0.0 + 0.5) / 2 + 0.1 * (0.5 + 0.6) / 2 + 1.4 * (0.6 - 1.0) / 2) / 2.0
    mean_square = (0.5 * (0.0 + 0.25) / 2 + 0.1 * (0.25 + 0.36) / 2 + 1.4 * (0.36 + 1.0) / 2) / 2.0
    assert values["mean(vehicle.v)"] == pytest.approx(mean, rel=1e-14)
    assert values["rms(vehicle.v)"] == pytest.approx(math.sqrt(mean_square), rel=1e-14)
    assert values["final(vehicle.v)"] == -1.0 and values["min(vehicle.v)"] == -1.0
    assert values["max(vehicle.v)"] == 0.6 and values["max_abs(vehicle.v)"] == 1.0
    assert values["distance_m"] == 12.5 and values["slip_by_rail_condition.dry.slip_mean"] == 0.25
    with pytest.raises(KpiError, match="slip_by_rail_condition has no key 'dry'"):
        kpi_values(kpis, {"distance_m": 1.0, "slip_by_rail_condition": {"low": {}}}, data)
    with pytest.raises(KpiError, match="vehicle.v is not recorded"):
        kpi_values(kpis, summary, data.rename(columns={"vehicle.v": "vehicle.x"}))


def test_shipped_studies_are_valid():
    assert {"line_energy", "slip_gains_monte_carlo"} <= set(builtin_studies())
    assert len(design_points(load_study("line_energy"))) == 15
    mc = load_study("slip_gains_monte_carlo")
    assert len(design_points(mc)) == 3 * mc.random["samples"]


# ---------------------------------------------------------------------------------
# the same KPIs, bit for bit, wherever the runs execute


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_command(role: str) -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script), role] if script.is_file() else [sys.executable, "-m", f"distributed.cli.dask_{role}"]


@pytest.fixture
def external_scheduler(tmp_path):
    """A `dask scheduler` and a `dask worker` started as separate processes on
    127.0.0.1, stopped at the end."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    logs = [open(tmp_path / f"{role}.log", "w") for role in ("scheduler", "worker")]
    processes = [subprocess.Popen(_dask_command("scheduler") + ["--host", "127.0.0.1", "--port", str(port),
                                                                "--no-dashboard"],
                                  env=env, stdout=logs[0], stderr=subprocess.STDOUT, cwd=tmp_path)]
    processes.append(subprocess.Popen(_dask_command("worker") + [address, "--nworkers", "1", "--nthreads", "1",
                                                                 "--no-dashboard"],
                                      env=env, stdout=logs[1], stderr=subprocess.STDOUT, cwd=tmp_path))
    try:
        from distributed import Client
        with Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            process.send_signal(signal.SIGINT)
        for process in reversed(processes):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for log in logs:
            log.close()


@pytest.mark.slow
def test_same_kpis_bit_for_bit_sequential_local_cluster_and_external_scheduler(tmp_path, external_scheduler):
    sequential = study(SMALL, out_dir=tmp_path / "seq", workers=0, progress=False, plots=False)
    local = study(SMALL, out_dir=tmp_path / "local", workers=2, progress=False, plots=False)
    remote = study(SMALL, out_dir=tmp_path / "remote", scheduler=external_scheduler, progress=False, plots=False)
    assert len(sequential) == 4 and (sequential["status"] == "ok").all()
    pd.testing.assert_frame_equal(_kpis(sequential), _kpis(local), check_exact=True)
    pd.testing.assert_frame_equal(_kpis(sequential), _kpis(remote), check_exact=True)
    # each run's folder was written by the process that ran it
    for table, out in ((local, "local"), (remote, "remote")):
        for run_id in table["run_id"]:
            assert (tmp_path / out / "runs" / run_id[:16] / "row.json").is_file()
    written = pd.read_parquet(tmp_path / "remote" / "study.parquet")
    pd.testing.assert_frame_equal(_kpis(written), _kpis(remote), check_exact=True)


# ---------------------------------------------------------------------------------
# nothing lost, nothing repeated


@pytest.mark.slow
def test_a_worker_killed_mid_study_loses_no_run(tmp_path):
    import dask
    from distributed import Client, LocalCluster

    spec = {**SMALL, "stop_time_s": 10.0,
            "vary": {"grid": {"controller.gamma1": [250, 300, 350, 400, 450, 500, 550, 600]}}}
    out = tmp_path / "killed"
    killed: list[int] = []

    with dask.config.set({"distributed.scheduler.allowed-failures": 2}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)

        def kill_a_busy_worker():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not killed:
                if list((out / "runs").glob("*/row.json")):  # the study is under way
                    for address, keys in client.processing().items():
                        if keys and address in pids:
                            os.kill(pids[address], signal.SIGKILL)
                            killed.append(pids[address])
                            return
                time.sleep(0.02)

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        table = study(spec, out_dir=out, client=client, progress=False, plots=False)
        killer.join()
        assert killed, "no worker was busy to kill"
        assert killed[0] not in client.run(os.getpid).values()  # that process is gone (the nanny restarted one)
    assert list(table.index) == list(range(8))
    assert (table["status"] == "ok").all(), table["error"].tolist()
    assert len(list((out / "runs").glob("*/row.json"))) == 8


def _crash_on_run_plugin(run_index: int):
    from distributed.diagnostics.plugin import WorkerPlugin

    class CrashOnRun(WorkerPlugin):
        """Worker plugin: the worker process dies (as by an FMU crashing it) whenever it
        starts the Dask task of the given run, on every attempt."""

        name = "crash-on-run"

        def __init__(self, run_index: int):
            self.prefix = f"run-{run_index:05d}-"

        def transition(self, key, start, finish, **kwargs):
            if finish == "executing" and str(key).startswith(self.prefix):
                os._exit(3)

    return CrashOnRun(run_index)


@pytest.mark.slow
def test_a_run_that_kills_every_worker_it_meets_is_retried_then_recorded_as_failed(tmp_path):
    import dask
    from distributed import Client, LocalCluster

    spec = {**SMALL, "vary": {"grid": {"controller.gamma1": [300, 400, 500]}}}
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.register_plugin(_crash_on_run_plugin(1))
        table = study(spec, out_dir=tmp_path / "out", client=client, progress=False, plots=False)
    assert list(table["status"]) == ["ok", "failed", "ok"]
    assert table.loc[1, "error"].startswith("worker died: KilledWorker")
    assert table.loc[1, KPIS].isna().all()
    # the dead run left no row.json, so a resumed study tries it again
    assert not (tmp_path / "out" / "runs" / table.loc[1, "run_id"][:16] / "row.json").exists()


@pytest.mark.slow
def test_an_interrupted_study_resumes_running_only_the_missing_runs(tmp_path, capsys):
    spec_path = tmp_path / "resume.json"
    spec_path.write_text(json.dumps({**SMALL, "vary": {"grid": {"controller.gamma1": [200 + 25 * i for i in range(12)]}}}))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen([sys.executable, "-m", "orchestrator", "study", str(spec_path), "--out", str(out),
                                "--workers", "0", "-q"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while len(list(out.glob("runs/*/row.json"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    process.kill()  # interrupted mid-study, as by a crash or a cluster's time limit
    process.wait()
    before = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/row.json")}
    assert 3 <= len(before) < 12

    table = study(spec_path, out_dir=out, workers=0, progress=False, plots=False)
    assert f"12 runs, {len(before)} already complete, {12 - len(before)} to run" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in before} == before  # the completed runs were not redone
    assert len(list(out.glob("runs/*/row.json"))) == 12 and (table["status"] == "ok").all()

    again = study(spec_path, out_dir=out, workers=0, progress=False, plots=False)
    assert "12 runs, 12 already complete, 0 to run" in capsys.readouterr().err
    pd.testing.assert_frame_equal(again.drop(columns=["wall_time_s"]), table.drop(columns=["wall_time_s"]),
                                  check_exact=True)


@pytest.mark.slow
def test_a_failing_combination_is_a_row_with_its_error_and_the_others_complete(tmp_path, capsys):
    spec_path = tmp_path / "failing.json"
    spec_path.write_text(json.dumps({**SMALL, "vary": {"grid": {"controller.gamma1": [400, -5, 300],
                                                                "rail_conditions": ["dry", "wet"]}},
                                     "time_series": {"decimation": 10}}))
    out = tmp_path / "out"
    rc = main(["study", str(spec_path), "--out", str(out), "--workers", "0", "-q"])
    assert rc == 1  # some runs failed
    err = capsys.readouterr().err
    table = pd.read_parquet(out / "study.parquet")
    assert len(table) == 6
    failed = table[table["status"] == "failed"]
    assert list(failed["controller.gamma1"]) == [-5, -5]
    assert failed["error"].str.contains("gamma1").all() and failed["error"].str.contains("below the minimum 0").all()
    assert failed[KPIS].isna().all().all()
    ok = table[table["status"] == "ok"]
    assert len(ok) == 4 and ok[KPIS].notna().all().all() and ok["error"].isna().all()
    assert "run 2 failed" in err and "run 3 failed" in err
    assert (out / "plots" / "lines_distance_m.png").is_file() and (out / "plots" / "heatmap_distance_m.png").is_file()
    # the kept time series is the run's recorded series, every 10th row
    first = ok.iloc[0]
    run_dir = out / "runs" / first["run_id"][:16]
    resolved = json.loads((run_dir / "scenario.json").read_text())
    direct = run(resolved["scenario"], overrides=resolved["overrides"], plots=False)
    kept = pd.read_parquet(run_dir / "timeseries.parquet")
    pd.testing.assert_frame_equal(kept, direct.data.iloc[::10], check_exact=True, check_freq=False)
    assert direct.summary["distance_m"] == first["distance_m"]


def test_workers_and_scheduler_together_is_a_command_line_error(capsys):
    assert main(["study", "line_energy", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert "--workers and --scheduler exclude each other" in capsys.readouterr().err


# ---------------------------------------------------------------------------------
# bad study files: rc 2, the JSON path, nothing written


BAD_STUDIES = [
    ({**SMALL, "vary": {"gird": {"controller.gamma1": [1]}}}, "$.vary.gird", "unknown key 'gird'"),
    ({**SMALL, "vary": {"grid": {"controler.gamma1": [1]}}}, "$.vary.grid.controler.gamma1", "no component 'controler'"),
    ({**SMALL, "vary": {"grid": {"controller.gama1": [300]}}}, "$.vary.grid.controller.gama1", "no variable 'gama1'"),
    ({**SMALL, "vary": {"paired": {"controller.gamma1": [1, 2], "controller.gamma2": [3]}}},
     "$.vary.paired.controller.gamma2", "paired lists must be as long"),
    ({**SMALL, "vary": {"paired": [{"vehicle.v": [10.0]}, {"vehicle.v": [11.0]}]}},
     "$.vary.paired[1].vehicle.v", "vehicle.v is varied twice (also at $.vary.paired[0].vehicle.v)"),
    ({**SMALL, "vary": {"grid": {"rail_conditions": ["dry", "icy"]}}}, "$.vary.grid.rail_conditions[1]",
     "'icy' is not a rail condition"),
    ({**SMALL, "vary": {"grid": {"rail_conditions": [["dry", "wet"]]}}}, "$.vary.grid.rail_conditions[0]",
     "2 conditions for the 3 breakpoint(s)"),
    ({**SMALL, "vary": {"grid": {"scale(rails)": [1.0]}}}, "$.vary.grid.scale(rails)", "no signal 'rails'"),
    ({**SMALL, "vary": {"random": {"samples": 3, "seed": 1, "quantities": {
        "controller.gamma1": {"distribution": "log_uniform", "low": 0, "high": 9}}}}},
     "$.vary.random.quantities.controller.gamma1.low", "log_uniform needs low > 0"),
    ({**SMALL, "kpis": ["max(vehicle.speed)"]}, "$.kpis[0]", "has no variable 'speed'"),
    ({**SMALL, "kpis": ["max vehicle.v"]}, "$.kpis[0]", "'max vehicle.v' is not valid here"),
    ({**SMALL, "step_s": 0.3}, "$.step_s", "not a whole number of steps"),
    ({**SMALL, "scenario": "paper9"}, "$.scenario", "no such scenario 'paper9'"),
]


@pytest.mark.parametrize("doc, json_path, problem", BAD_STUDIES, ids=[b[1] for b in BAD_STUDIES])
def test_a_bad_study_file_is_rc_2_with_its_json_path_and_writes_nothing(tmp_path, capsys, doc, json_path, problem):
    spec_path = tmp_path / "bad.json"
    spec_path.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert main(["study", str(spec_path), "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert f"{spec_path}: {json_path}: " in err and problem in err
    assert "Traceback" not in err
    assert not out.exists()


def test_a_study_that_is_not_json_is_rc_2(tmp_path, capsys):
    spec_path = tmp_path / "bad.json"
    spec_path.write_text('{"scenario": "paper2",')
    assert main(["study", str(spec_path), "--out", str(tmp_path / "out")]) == 2
    assert f"{spec_path}: $: not valid JSON" in capsys.readouterr().err
    with pytest.raises(ScenarioError):
        load_study(spec_path)
    assert not (tmp_path / "out").exists()


def test_the_documented_study_example_is_a_valid_study(tmp_path):
    page = (REPO / "docs" / "studies.md").read_text(encoding="utf-8")
    block = page.split("## The study format", 1)[1].split("```jsonc", 1)[1].split("```", 1)[0]
    doc = json.loads("\n".join(line.split("//", 1)[0] for line in block.splitlines()))
    spec = load_study(doc)
    assert len(design_points(spec)) == 3 * 2 * 2 * doc["vary"]["random"]["samples"]
    assert spec.keep_time_series and spec.decimation == 10
