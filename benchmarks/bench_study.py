"""Benchmark of the study machinery (not a timed test).

A 16-run study (realistic1, 4 line voltages x 4 armature resistances, a few seconds
per run) runs with ``--workers 0`` and on an embedded LocalCluster of 1 and of 2
workers. Prints runs per minute, the scaling efficiency (time with 1 worker /
(2 x time with 2 workers)) and the per-run overhead of the study machinery: the
study's time that is not inside the runs' ``orchestrator.run`` calls (scheduling,
sending tasks and rows, writing the run folders, KPI extraction), per run, as a share
of a run's own time. Both come from the same study, so a machine whose load changes
between passes does not bias them. The cluster's start-up is timed apart (paid once
per study, not per run).

    python benchmarks/bench_study.py                  # 20 s runs (about 2 s each)
    python benchmarks/bench_study.py --stop 40        # longer runs
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import distributed  # noqa: F401  (imported before its logger is quieted: importing sets it up)

from orchestrator import study

N_RUNS = 16


def bench_study(stop_s: float) -> dict:
    return {
        "name": "bench",
        "scenario": "realistic1",
        "stop_time_s": stop_s,
        "vary": {"paired": [{"value(line_voltage)": [600, 675, 750, 825], "supply.v_dc": [600, 675, 750, 825]},
                            {"motor_1.Rq": [0.1128, 0.2, 0.3, 0.4], "motor_2.Rq": [0.1128, 0.2, 0.3, 0.4]}]},
        "kpis": ["energy_from_line_J", "energy_returned_to_line_J", "distance_m", "max(supply.v_dc)"],
    }


def run_study(doc: dict, out: Path, workers: int) -> dict:
    """Elapsed time, the runs' own time, the cluster's start-up, for a fresh folder."""
    if workers == 0:
        started = time.perf_counter()
        table = study(doc, out_dir=out, workers=0, progress=False, plots=False)
        elapsed, startup = time.perf_counter() - started, 0.0
    else:
        from distributed import Client, LocalCluster

        started = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
            client.wait_for_workers(workers)
            startup = time.perf_counter() - started
            started = time.perf_counter()
            table = study(doc, out_dir=out, client=client, progress=False, plots=False)
            elapsed = time.perf_counter() - started
    if not (table["status"] == "ok").all():
        raise SystemExit(f"runs failed: {table['error'].dropna().tolist()}")
    return {"elapsed": elapsed, "runs": float(table["run_time_s"].sum()), "startup": startup}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stop", type=float, default=20.0, help="stop time of each run [s] (default 20)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.CRITICAL)  # the runs' own messages are not the benchmark's
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    doc = bench_study(args.stop)
    print(f"{N_RUNS} runs of realistic1 to {args.stop:g} s; {os.cpu_count()} cores, load average "
          + " ".join(f"{x:.1f}" for x in os.getloadavg()))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (0, 1, 2):
            r = results[workers] = run_study(doc, Path(tmp) / f"w{workers}", workers)
            label = "--workers 0 (no Dask)" if workers == 0 else f"LocalCluster of {workers}"
            # the machinery's share: the workers' time not spent inside the runs
            overhead = (workers or 1) * r["elapsed"] - r["runs"]
            print(f"{label:<22} {r['elapsed']:7.1f} s  {60 * N_RUNS / r['elapsed']:6.1f} runs/min  "
                  f"run {r['runs'] / N_RUNS:5.2f} s, overhead {1000 * overhead / N_RUNS:6.1f} ms/run = "
                  f"{100 * overhead / r['runs']:4.1f} %"
                  + (f"  (cluster start-up {r['startup']:.1f} s)" if workers else ""), flush=True)
    print(f"scaling efficiency 1 -> 2 workers: {100 * results[1]['elapsed'] / (2 * results[2]['elapsed']):.0f} %"
          f"; load average now " + " ".join(f"{x:.1f}" for x in os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
