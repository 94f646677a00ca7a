"""What a whole run costs next to its stepping loop, what it writes, and how fast the
command line answers.

    python benchmarks/run_cost.py [--repeat N] [--skip-long]

Each figure is measured in a fresh process of the command line, as a user runs it:

* paper1 for 60 s at 1e-3 s and 1e-4 s, ``run --no-plots -q``: the CPU time of the
  whole process (start, imports, checks, stepping, writing) against the stepping
  loop's CPU time in that same process (``loop_cpu_time_s`` of its summary.json);
  target: whole <= 1.3 x loop + 0.4 s;
* paper1's 270 s at 1e-4 s with its default recording: the bytes written into the
  output folder (results.parquet, summary.json, run.json, report.html); target under
  10 MB (``--skip-long`` leaves this run out, it takes about a minute);
* ``list`` and ``validate paper1``: wall and CPU time of the process; target for
  ``list`` under 0.5 s.

The smallest of N repetitions is printed (the machine is shared; a repetition is
only ever slowed down by the others), with the load average. Not a test.

The package is measured as an installed one runs: its modules' bytecode is compiled
first (``compileall``, into their ``__pycache__`` folders, as ``pip install`` does).
With ``PYTHONDONTWRITEBYTECODE`` set and no bytecode, every process would compile
the package's modules again (about 0.1 s); ``--as-source`` measures that case.
"""
from __future__ import annotations

import argparse
import compileall
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "paper1"
SHORT_STOP_S = 60.0
STEPS_S = (1e-3, 1e-4)
LONG_STOP_S, LONG_STEP_S = 270.0, 1e-4
#: targets of the whole run: at most FACTOR x the loop's CPU time + OFFSET_S
FACTOR, OFFSET_S = 1.3, 0.4
WRITTEN_LIMIT_BYTES = 10e6
LIST_LIMIT_S = 0.5


def timed(argv: list[str]) -> tuple[float, float]:
    """(wall, CPU of the child: user + system) of one command-line process [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "orchestrator", *argv], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def run_cost(step_s: float, stop_s: float, out: Path) -> dict:
    wall, cpu = timed(["run", SCENARIO, "--stop", str(stop_s), "--step", str(step_s), "--no-plots", "-q",
                       "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    if not summary["complete"]:
        raise RuntimeError(f"{SCENARIO} at {step_s:g} s did not complete: {summary['error']}")
    written = sum(p.stat().st_size for p in out.iterdir() if p.is_file())
    return {"wall_s": wall, "cpu_s": cpu, "loop_cpu_s": summary["loop_cpu_time_s"], "written_bytes": written}


def best(samples: list[dict], key: str) -> dict:
    return min(samples, key=lambda s: s[key])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-long", action="store_true", help=f"leave out the {LONG_STOP_S:g} s run")
    ap.add_argument("--as-source", action="store_true",
                    help="do not compile the package's bytecode first (with PYTHONDONTWRITEBYTECODE set, "
                         "every process compiles it)")
    args = ap.parse_args()
    if not args.as_source and not compileall.compile_dir(ROOT / "orchestrator", quiet=1):
        print("warning: some modules did not compile", file=sys.stderr)
    bytecode = "from its source" if args.as_source else "compiled first"
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
          f"package bytecode {bytecode} (PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', '')})")
    rows = []
    ok = True
    with tempfile.TemporaryDirectory(prefix="run-cost-") as tmp:
        folder = Path(tmp)
        for step in STEPS_S:
            samples = [run_cost(step, SHORT_STOP_S, folder / f"short-{step:g}-{r}") for r in range(args.repeat)]
            s = best(samples, "cpu_s")
            limit = FACTOR * s["loop_cpu_s"] + OFFSET_S
            ok &= s["cpu_s"] <= limit
            rows.append((f"run {SCENARIO} --stop {SHORT_STOP_S:g} --step {step:g} --no-plots -q",
                         f"{s['cpu_s']:.2f} s CPU (loop {s['loop_cpu_s']:.2f} s, wall {s['wall_s']:.2f} s)",
                         f"<= {limit:.2f} s (1.3 x loop + 0.4 s)", s["cpu_s"] <= limit))
            rows.append((f"  written into --out", f"{s['written_bytes'] / 1e6:.2f} MB", "", None))
        if not args.skip_long:
            s = run_cost(LONG_STEP_S, LONG_STOP_S, folder / "long")
            ok &= s["written_bytes"] < WRITTEN_LIMIT_BYTES
            rows.append((f"run {SCENARIO} --step {LONG_STEP_S:g} --no-plots -q ({LONG_STOP_S:g} s)",
                         f"{s['written_bytes'] / 1e6:.2f} MB written ({s['cpu_s']:.1f} s CPU, loop "
                         f"{s['loop_cpu_s']:.1f} s)", f"< {WRITTEN_LIMIT_BYTES / 1e6:g} MB",
                         s["written_bytes"] < WRITTEN_LIMIT_BYTES))
    for argv, limit in ((["list"], LIST_LIMIT_S), (["list", "--brief"], None), (["validate", SCENARIO], None)):
        samples = [timed(argv) for _ in range(max(args.repeat, 5))]
        wall = min(w for w, _ in samples)
        cpu = min(c for _, c in samples)
        met = None if limit is None else wall < limit
        ok &= met is not False
        rows.append((" ".join(argv), f"{wall:.2f} s wall, {cpu:.2f} s CPU", "" if limit is None else f"< {limit:g} s",
                     met))
    width = max(len(r[0]) for r in rows)
    print(f"| {'command (python -m orchestrator ...)':<{width}} | measured | target | met |")
    print(f"|{'-' * (width + 2)}|---|---|---|")
    for what, measured, target, met in rows:
        print(f"| {what:<{width}} | {measured} | {target} | {'' if met is None else ('yes' if met else 'NO')} |")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
