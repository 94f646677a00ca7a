"""Side by side: one many-train system stepped by the native kernel on 1 and 2 threads
(not a timed test).

The system is ``--trains`` independent copies of realistic1's train (supply, two motor
groups, vehicle, controller: five FMUs each, 100 for 20 trains; its signals repeated
per train, tests/support/replicated.py), under Jacobi at a 1 ms exchange step, for
``--stop`` seconds. Each measurement runs in a fresh process and times the stepping
loop only (the master's ``loop_time_s``, and the process's CPU time over it, all its
threads); thread counts alternate, each repeated ``--repeat`` times, and the table
shows the medians, the speed-up of each count against one thread, and whether its
recorded columns are the one-thread run's bytes.

    python benchmarks/threads.py [--trains 20] [--stop 20] [--threads 1 2] [--repeat 3]

On a machine shared with other work the wall-time speed-up is what the cores left
free allow; the CPU column shows what the threads cost in all.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def measure(trains: int, stop_s: float, threads: int) -> dict:
    """One run in this process: the loop's wall and CPU time and a digest of every
    recorded column's bytes."""
    sys.path.insert(0, str(ROOT))
    from orchestrator.api import prepare
    from orchestrator.master import Master
    from tests.support.replicated import replicated_scenario

    system = prepare(replicated_scenario("realistic1", trains, algorithm="jacobi", stop_time_s=stop_s))
    data = Master(system).run(threads=threads)
    if not data.complete:
        raise SystemExit(f"the run stopped early: {data.error}")
    digest = hashlib.sha256(data.time_s.tobytes())
    for name in sorted(data.columns):
        digest.update(name.encode())
        digest.update(data.columns[name].tobytes())
    return {"threads": threads, "loop_s": data.loop_time_s, "cpu_s": data.loop_cpu_time_s,
            "steps": data.steps_done, "components": len(system.components), "digest": digest.hexdigest()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trains", type=int, default=20)
    p.add_argument("--stop", type=float, default=20.0, help="stop time [s]")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--one", type=int, help=argparse.SUPPRESS)   # a single measurement, in the child
    args = p.parse_args()
    if args.one is not None:
        print(json.dumps(measure(args.trains, args.stop, args.one)))
        return
    runs: dict[int, list[dict]] = {n: [] for n in args.threads}
    for _ in range(args.repeat):
        for n in args.threads:
            out = subprocess.run([sys.executable, __file__, "--trains", str(args.trains), "--stop", str(args.stop),
                                  "--one", str(n)], check=True, capture_output=True, text=True, cwd=ROOT)
            runs[n].append(json.loads(out.stdout.strip().splitlines()[-1]))
    first = runs[args.threads[0]][0]
    print(f"{args.trains} trains ({first['components']} FMUs), {first['steps']} steps of 1 ms, "
          f"median of {args.repeat}")
    print(f"{'threads':>7} {'loop wall [s]':>14} {'loop CPU [s]':>13} {'us/step':>8} {'speed-up':>9}  same bytes")
    base = statistics.median(r["loop_s"] for r in runs[args.threads[0]])
    for n in args.threads:
        wall = statistics.median(r["loop_s"] for r in runs[n])
        cpu = statistics.median(r["cpu_s"] for r in runs[n])
        same = all(r["digest"] == first["digest"] for r in runs[n])
        print(f"{n:>7} {wall:>14.3f} {cpu:>13.3f} {1e6 * wall / first['steps']:>8.1f} {base / wall:>9.2f}  {same}")


if __name__ == "__main__":
    main()
