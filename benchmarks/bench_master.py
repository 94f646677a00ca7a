"""Benchmark of the master algorithm on paper scenario 1 (not a timed test).

For Jacobi and Gauss-Seidel at base communication steps of 1e-3 s and 1e-4 s, prints
the wall time, the real-time factor (simulated seconds per wall second), macro steps
per second, and the master's share of the time (everything but the FMUs' doStep:
exchange, signal sources, NaN checks, recording, the loop itself).

    python benchmarks/bench_master.py                 # the full 270 s run, 4 cases
    python benchmarks/bench_master.py --stop 30       # shorter runs
    python benchmarks/bench_master.py --scenario paper2 --steps 1e-3
    python benchmarks/bench_master.py --engine python   # the reference Python loop
"""
from __future__ import annotations

import argparse
import logging
import sys

from orchestrator import run


def bench_one(scenario: str, method: str, step_s: float, stop_s: float | None, engine: str) -> dict:
    result = run(scenario, algorithm=method, step_s=step_s, stop_time_s=stop_s, plots=False, timing=True,
                 engine=engine)
    s = result.summary
    sim_s = s["end_time_s"] - s["start_time_s"]
    wall = s["wall_time_s"]
    fmu = s.get("fmu_step_time_s") or 0.0
    return {
        "method": method, "step_s": step_s, "simulated_s": sim_s, "wall_s": wall,
        "rtf": sim_s / wall, "steps_per_s": s["macro_steps"] / wall,
        "master_share": max(0.0, (wall - fmu) / wall), "complete": result.complete,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="paper1")
    p.add_argument("--stop", type=float, default=None, help="stop time [s] (default: the scenario's)")
    p.add_argument("--steps", default="1e-3,1e-4", help="comma-separated base steps [s]")
    p.add_argument("--methods", default="jacobi,gauss-seidel")
    p.add_argument("--engine", choices=["native", "python"], default="native", help="stepping engine")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    rows = []
    print(f"scenario {args.scenario}, {args.engine} engine" + (f", stop {args.stop} s" if args.stop else ""))
    header = f"{'algorithm':<13} {'step [s]':>9} {'sim [s]':>8} {'wall [s]':>9} {'RTF':>8} {'steps/s':>9} {'master':>7}"
    print(header)
    print("-" * len(header))
    for step in (float(s) for s in args.steps.split(",")):
        for method in args.methods.split(","):
            r = bench_one(args.scenario, method, step, args.stop, args.engine)
            rows.append(r)
            flag = "" if r["complete"] else "  INCOMPLETE"
            print(f"{r['method']:<13} {r['step_s']:>9.0e} {r['simulated_s']:>8.1f} {r['wall_s']:>9.2f} "
                  f"{r['rtf']:>8.1f} {r['steps_per_s']:>9.0f} {100 * r['master_share']:>6.1f}%{flag}", flush=True)
    return 0 if all(r["complete"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
