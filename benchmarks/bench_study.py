"""Benchmark of the study machinery (not a timed test).

A 16-run study (realistic1, 4 line voltages x 4 armature resistances, a few seconds
per run) is run: once as 16 plain ``orchestrator.run`` calls in this process (the
runs' own time), then as a study with ``--workers 0`` and on an embedded
LocalCluster of 1 and of 2 workers. Prints runs per minute, the scaling efficiency
(time with 1 worker / (2 x time with 2 workers)) and the per-run overhead of the
study machinery (scheduling, writing the run folders, KPI extraction): the study's
time per run with one worker minus a plain run's time. The cluster's start-up is
timed separately (it is paid once per study, not per run).

    python benchmarks/bench_study.py                  # 30 s runs (about 3 s each)
    python benchmarks/bench_study.py --stop 10        # shorter runs
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

from orchestrator import run, study
from orchestrator.studies.runs import resolve_run
from orchestrator.studies.samples import design_points
from orchestrator.studies.spec import load_study


def bench_study(stop_s: float) -> dict:
    return {
        "name": "bench",
        "scenario": "realistic1",
        "stop_time_s": stop_s,
        "vary": {"grid": {"value(line_voltage)": [600, 675, 750, 825]},
                 "paired": {"motor_1.Rq": [0.1128, 0.2, 0.3, 0.4], "motor_2.Rq": [0.1128, 0.2, 0.3, 0.4]}},
        "kpis": ["energy_from_line_J", "energy_returned_to_line_J", "distance_m", "max(supply.v_dc)"],
    }


def time_plain_runs(doc: dict) -> float:
    """The 16 runs as plain orchestrator.run calls, one after the other."""
    spec = load_study(doc)
    started = time.perf_counter()
    for point in design_points(spec):
        resolved = resolve_run(spec, point)
        run(resolved["scenario"], overrides=resolved["overrides"], plots=False)
    return time.perf_counter() - started


def time_study(doc: dict, out: Path, workers: int) -> tuple[float, float]:
    """(study time, cluster start-up time) for a fresh output folder."""
    if workers == 0:
        started = time.perf_counter()
        study(doc, out_dir=out, workers=0, progress=False, plots=False)
        return time.perf_counter() - started, 0.0
    from distributed import Client, LocalCluster

    started = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.wait_for_workers(workers)
        startup = time.perf_counter() - started
        started = time.perf_counter()
        table = study(doc, out_dir=out, client=client, progress=False, plots=False)
        elapsed = time.perf_counter() - started
    if not (table["status"] == "ok").all():
        raise SystemExit(f"runs failed: {table['error'].dropna().tolist()}")
    return elapsed, startup


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stop", type=float, default=30.0, help="stop time of each run [s] (default 30)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.CRITICAL)  # the runs' own messages are not the benchmark's
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    doc = bench_study(args.stop)
    n = 16
    print(f"16 runs of realistic1 to {args.stop:g} s; {os.cpu_count()} cores, load average "
          + " ".join(f"{x:.1f}" for x in os.getloadavg()))
    plain = time_plain_runs(doc)
    print(f"{'plain orchestrator.run x16':<28} {plain:8.1f} s  {60 * n / plain:6.1f} runs/min  "
          f"({plain / n:.2f} s per run)")
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (0, 1, 2):
            elapsed, startup = time_study(doc, Path(tmp) / f"w{workers}", workers)
            times[workers] = elapsed
            label = "study --workers 0" if workers == 0 else f"study, LocalCluster of {workers}"
            extra = f"  (cluster start-up {startup:.1f} s)" if workers else ""
            print(f"{label:<28} {elapsed:8.1f} s  {60 * n / elapsed:6.1f} runs/min{extra}", flush=True)
    per_run = plain / n
    for workers in (0, 1):
        overhead = times[workers] / n - per_run
        print(f"per-run overhead, {'sequential' if workers == 0 else '1 Dask worker':<14} "
              f"{1000 * overhead:7.1f} ms = {100 * overhead / per_run:5.1f} % of a run")
    print(f"scaling efficiency 1 -> 2 workers: {100 * times[1] / (2 * times[2]):.0f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
