"""Side by side: the same system stepped by different masters (not a timed test).

Paper scenario 1 (supply, two motor groups, vehicle, controller; Jacobi), over a stated
horizon, at base communication steps of 1e-3 s and 1e-4 s, stepped by

* ``native``      our master with the compiled stepping kernel (orchestrator.native),
* ``python``      our master's reference Python loop,
* ``libcosim``    libcosim (libcosimpy) on the SSP of the scenario (orchestrator.export_ssp;
                  its signals become a SignalSource FMU, so libcosim steps six FMUs),
* ``ecos``        ecos (ecospy) on the same SSP, its one parameter set applied in init,
* ``container``   the fmucontainer (fmu-manipulation-toolbox) of the same FMUs, its
                  internal step the exchange step, stepped by fmpy.simulate_fmu at that step,
* ``doStep``      the time inside the FMUs' doStep alone (from a timed native run), so
                  that ``native - doStep`` is our master's own overhead per macro step.

Each measurement runs in a fresh process and times the stepping only (not loading or
initialization: for libcosim, ecos and ours the loop itself; for fmpy's simulate_fmu the
difference between the horizon and a 20-step run), on two clocks: the process's CPU
time (all its threads), which a machine shared with other work disturbs least, and the
wall time. Contenders alternate, each repeated ``--repeat`` times; the tables show the
median.

The whole-process table adds, for each contender with a command that runs the whole
job, the CPU time of that whole process (its own and its threads', from the kernel's
accounting of the waited-for child: start, imports, checks, loading, initialization,
stepping, writing the results) next to its stepping loop's:

* ``native``, ``python``: ``python -m orchestrator run paper1 --algorithm jacobi --step S
  --stop T --no-plots -q --engine E`` (results.csv and summary.json written);
* ``ecos``: ecos's own program, ``ecos simulate --path paper1.ssp --stepSize S --stopTime T
  --parameterSet initialValues --csvConfig C``; C has its CSV writer record what ours
  records (every component's outputs: the SSD's output connectors) at the scenario's
  decimation (by default it records every variable, the SignalSource tables' hundreds
  of parameters too);
* ``libcosim``: a Python process that loads the SSP in libcosimpy and steps to the end,
  writing no results (libcosimpy's file observer records every step, with no
  decimation: it would write 20 times the rows of the others);
* ``omsimulator``: ``OMSimulator --stopTime=T --resultFile=F paper1.ssp`` when an
  ``OMSimulator`` program is on PATH (its fixed-step master at the step the package
  states), else the row says it is not installed.

    python benchmarks/compare_masters.py --out results/bench             # 60 s horizon
    python benchmarks/compare_masters.py --stop 270 --contenders native,doStep
    python benchmarks/compare_masters.py --contenders native,ecos --no-whole
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SCENARIO = "paper1"
ALGORITHM = "jacobi"
CONTENDERS = ("native", "python", "libcosim", "ecos", "container", "doStep")
#: a master, as opposed to the doStep-only figure
MASTERS = ("native", "python", "libcosim", "ecos", "container")
#: contenders with a whole-process command (module docstring), and OMSimulator's program
WHOLE = ("native", "python", "ecos", "libcosim", "omsimulator")
#: steps of the short run whose time is subtracted from simulate_fmu's (its loading and setup)
SETUP_STEPS = 20


# ---------------------------------------------------------------------------------
# workers: each runs in its own process and prints one JSON line


def work_ours(engine: str, step_s: float, stop_s: float, timing: bool) -> dict:
    from orchestrator.api import prepare
    from orchestrator.master import Master

    system = prepare(SCENARIO, algorithm=ALGORITHM, step_s=step_s, stop_time_s=stop_s)
    data = Master(system).run(engine=engine, timing=timing)
    if not data.complete:
        raise RuntimeError(data.error)
    if data.engine != engine:
        raise RuntimeError(f"asked for the {engine} engine, ran on {data.engine}")
    sample = {"steps": data.steps_done, "wall_s": data.loop_time_s, "cpu_s": data.loop_cpu_time_s}
    if timing:
        parts = data.timing_breakdown_s
        sample.update(do_step_s=parts["doStep"], exchange_s=parts["set/get"], clock_s=parts["clock"])
    return sample


def work_libcosim(ssp: str, step_s: float, stop_s: float, decimation: int) -> dict:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    from orchestrator.ssp import load_ssp

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp, step_size=int(round(step_s * 1e9)))
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for name, i in index.items()}
    # libcosim does not apply the SSP's bindings to outputs (the field currents' start
    # values): the same start values through its initial-value API
    for comp, entry in load_ssp(ssp, signal_sources="fmu")["components"].items():
        for name, value in entry.get("start_values", {}).items():
            ref = refs[comp][name]
            if isinstance(value, bool):
                ex.boolean_initial_value(index[comp], ref, value)
            elif isinstance(value, int):
                ex.integer_initial_value(index[comp], ref, value)
            else:
                ex.real_initial_value(index[comp], ref, float(value))
    n_steps = int(round(stop_s / step_s))
    ex.step(1)  # initialization happens on the first step: not timed
    done = 1
    wall0, cpu0 = time.perf_counter(), time.process_time()
    while done < n_steps:
        k = min(decimation, n_steps - done)
        if not ex.step(k):
            raise RuntimeError(f"libcosim step failed at step {done}")
        done += k
    return {"steps": n_steps - 1, "wall_s": time.perf_counter() - wall0, "cpu_s": time.process_time() - cpu0}


def _ecospy():
    sys.path.insert(0, str(REPO))
    from tools.agreement.ssp_runners import load_ecospy  # preloads the tbb wheel's libtbb.so.12

    ecospy = load_ecospy()
    ecospy.EcosLib.set_log_level("err")
    return ecospy


def work_ecos(ssp: str, step_s: float, stop_s: float, decimation: int, parameter_set: str) -> dict:
    ecospy = _ecospy()
    n_steps = int(round(stop_s / step_s))
    with ecospy.EcosSimulation(ssp_path=ssp, step_size=step_s) as sim:
        sim.init(parameter_set=parameter_set)  # not timed, as libcosim's first step
        done = 0
        wall0, cpu0 = time.perf_counter(), time.process_time()
        while done < n_steps:
            k = min(decimation, n_steps - done)
            sim.step(k)
            done += k
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        sim.terminate()
    return {"steps": n_steps, "wall_s": wall, "cpu_s": cpu}


def whole_libcosim(ssp: str, step_s: float, stop_s: float) -> None:
    """libcosim's whole job in this process: load, initialize (first step), step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp, step_size=int(round(step_s * 1e9)))
    if not ex.step(int(round(stop_s / step_s))):
        raise RuntimeError("libcosim step failed")


def work_container(container: str, step_s: float, stop_s: float, decimation: int) -> dict:
    import fmpy

    sys.path.insert(0, str(REPO))
    from tools.agreement.containers import P1_OUTPUTS, log_message as _log_message, p1_inputs

    def clocks(stop: float) -> tuple[float, float]:
        inputs = p1_inputs(Path(container), stop)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        fmpy.simulate_fmu(container, start_time=0.0, stop_time=stop, step_size=step_s,
                          output_interval=decimation * step_s, input=inputs, output=P1_OUTPUTS,
                          logger=_log_message)
        return time.perf_counter() - wall0, time.process_time() - cpu0

    short = SETUP_STEPS * step_s
    clocks(short)  # warm-up: the first load pays for imports and unzipping
    setup_wall, setup_cpu = clocks(short)
    wall, cpu = clocks(stop_s)
    return {"steps": int(round(stop_s / step_s)) - SETUP_STEPS, "wall_s": wall - setup_wall, "cpu_s": cpu - setup_cpu}


def worker(kind: str, args: dict) -> dict:
    if kind in ("native", "python"):
        return work_ours(kind, args["step_s"], args["stop_s"], timing=False)
    if kind == "doStep":
        return work_ours("native", args["step_s"], args["stop_s"], timing=True)
    if kind == "libcosim":
        return work_libcosim(args["ssp"], args["step_s"], args["stop_s"], args["decimation"])
    if kind == "ecos":
        return work_ecos(args["ssp"], args["step_s"], args["stop_s"], args["decimation"], args["parameter_set"])
    if kind == "container":
        return work_container(args["container"], args["step_s"], args["stop_s"], args["decimation"])
    raise ValueError(kind)


def whole_command(kind: str, args: dict, out: Path) -> list[str] | None:
    """The command that runs a contender's whole job (module docstring), or None when
    it is not available here."""
    if kind in ("native", "python"):
        return [sys.executable, "-m", "orchestrator", "run", SCENARIO, "--algorithm", ALGORITHM,
                "--step", repr(args["step_s"]), "--stop", repr(args["stop_s"]), "--no-plots", "-q",
                "--engine", kind, "--out", str(out)]
    if kind == "ecos":
        sys.path.insert(0, str(REPO))
        from tools.agreement.ssp_runners import ecos_program

        config = out / "csv_config.xml"
        config.write_text(ecos_csv_config(args["ssp"], args["decimation"]))
        return [*ecos_program(), "simulate", "--path", args["ssp"], "--stepSize", repr(args["step_s"]),
                "--stopTime", repr(args["stop_s"]), "--parameterSet", args["parameter_set"],
                "--csvConfig", str(config), "-l", "err"]
    if kind == "libcosim":
        return [sys.executable, __file__, "--whole-worker", kind, json.dumps(args)]
    if kind == "omsimulator":
        program = shutil.which("OMSimulator")
        if program is None:
            return None
        return [program, f"--stopTime={args['stop_s']!r}", f"--resultFile={out / 'results.csv'}", args["ssp"]]
    raise ValueError(kind)


def ecos_csv_config(ssp: str, decimation: int) -> str:
    """ecos's CSV writer configuration (its csv_writer.cpp reads ecos:CsvConfig/@decimationFactor
    and ecos:components/ecos:component[@name]/ecos:variable[@name]) recording each
    component's output connectors, as our run records the outputs."""
    import zipfile
    from xml.sax.saxutils import quoteattr

    from lxml import etree

    from orchestrator.ssp import NS

    with zipfile.ZipFile(ssp) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    lines = ['<ecos:CsvConfig xmlns:ecos="http://github.com/Ecos-platform/libecos/resources/schema/CsvConfig" '
             f'decimationFactor="{decimation}">', "  <ecos:components>"]
    for comp in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        lines.append(f"    <ecos:component name={quoteattr(comp.get('name'))}>")
        lines += [f"      <ecos:variable name={quoteattr(c.get('name'))}/>"
                  for c in comp.iterfind("ssd:Connectors/ssd:Connector[@kind='output']", NS)]
        lines.append("    </ecos:component>")
    return "\n".join(lines + ["  </ecos:components>", "</ecos:CsvConfig>", ""])


def whole_worker(kind: str, args: dict) -> None:
    if kind != "libcosim":
        raise ValueError(kind)
    whole_libcosim(args["ssp"], args["step_s"], args["stop_s"])


# ---------------------------------------------------------------------------------
# preparing the other masters' inputs


def build_inputs(folder: Path, steps: list[float], stop_s: float) -> dict:
    """The SSP (one per step: libcosim takes the step from the caller) and the
    fmucontainer (its internal step is the exchange step) of paper scenario 1."""
    import shutil

    from orchestrator import export_ssp
    from orchestrator.api import prepare
    from orchestrator.fmus import fmu_path

    sys.path.insert(0, str(REPO))
    from tools.agreement.containers import PAPER1, build_container, p1_description

    folder.mkdir(parents=True, exist_ok=True)
    for m in sorted({c["fmu"] for c in PAPER1["components"].values()}):
        shutil.copy(fmu_path(m), folder / f"{m}.fmu")
    order = prepare(SCENARIO, algorithm="gauss-seidel").order
    out = {}
    for step in steps:
        tag = f"{step:.0e}".replace("-", "m")
        ssp = export_ssp(SCENARIO, folder / f"paper1_{tag}.ssp", algorithm=ALGORITHM, step_s=step, stop_time_s=stop_s)
        name = f"Paper1Container_{tag}.fmu"
        description = p1_description(name, sequential=False, order=order)  # parallel: Jacobi
        description["step_size"] = step
        container, _log = build_container(folder, name, sequential=False, description=description)
        out[step] = {"ssp": str(ssp), "container": str(container)}
    return out


# ---------------------------------------------------------------------------------
# the comparison


def _worker_env() -> dict:
    # one thread for numpy's BLAS: its idle threads would otherwise count as CPU time
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
                OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")


def measure_whole(kind: str, args: dict, out: Path) -> dict | None:
    """CPU and wall time of a contender's whole process (None: no command here). The
    CPU time is the child's as the kernel accounts it when it is waited for (user +
    system, all its threads and the children it waited for)."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    cmd = whole_command(kind, args, out)
    if cmd is None:
        return None
    env = _worker_env()
    if kind == "ecos":
        sys.path.insert(0, str(REPO))
        from tools.agreement.ssp_runners import tbb_library

        env["LD_LIBRARY_PATH"] = os.pathsep.join(x for x in (str(tbb_library().parent), env.get("LD_LIBRARY_PATH"))
                                                 if x)
    wall0 = time.perf_counter()
    # in out: where ecos writes its CSV (ours get --out)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=out)
    stderr = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - wall0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"whole {kind} at {args['step_s']} s failed ({proc.returncode}):\n"
                           f"{stderr.decode(errors='replace')[-3000:]}")
    written = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    return {"cpu_s": usage.ru_utime + usage.ru_stime, "wall_s": wall, "written_bytes": written}


def measure(kind: str, args: dict) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--worker", kind, json.dumps(args)],
                          capture_output=True, text=True, env=_worker_env(), cwd=REPO)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{kind} at {args['step_s']} s failed:\n{proc.stderr[-3000:]}")
    return json.loads(lines[-1])


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, load average {load:.2f} at start")


CLOCKS = ("cpu", "wall")


def us_per_step(sample: dict, kind: str, clock: str) -> float:
    """Microseconds per macro step on one clock. doStep: the share of the timed run's
    wall time spent inside doStep, applied to that run's time on the clock (CPU time
    cannot be read around each call without disturbing it)."""
    seconds = sample[f"{clock}_s"]
    if kind == "doStep":
        seconds *= sample["do_step_s"] / sample["wall_s"]
    return 1e6 * seconds / sample["steps"]


def overhead_us_per_step(sample: dict, clock: str) -> dict[str, float]:
    """The master's overhead in one timed native run: the loop's time outside doStep,
    split into the FMUs' set/get functions and the kernel itself (what is left after
    doStep, set/get and the timing's own clock reads). From one run, so that no
    run-to-run noise enters the difference; shares of wall time applied to the clock."""
    scale = 1e6 * sample[f"{clock}_s"] / sample["wall_s"] / sample["steps"]
    kernel = sample["wall_s"] - sample["do_step_s"] - sample["exchange_s"] - sample["clock_s"]
    return {"set/get": sample["exchange_s"] * scale, "kernel": kernel * scale,
            "overhead": (sample["exchange_s"] + kernel) * scale}


def run_comparison(steps: list[float], stop_s: float, repeat: int, contenders: list[str], folder: Path,
                   whole: list[str]) -> dict:
    from orchestrator.api import prepare
    from orchestrator.ssp import PARAMETER_SET

    decimation = prepare(SCENARIO).scenario.decimation
    folder = folder.resolve()  # the whole-process commands run in folders of their own
    need_others = any(c in ("libcosim", "ecos", "container", "omsimulator") for c in contenders + whole)
    inputs = build_inputs(folder, steps, stop_s) if need_others else {s: {} for s in steps}
    samples = {(kind, step): [] for kind in contenders for step in steps}
    wholes = {(kind, step): [] for kind in whole for step in steps}
    for r in range(repeat):
        for step in steps:
            args = {"step_s": step, "stop_s": stop_s, "decimation": decimation, "parameter_set": PARAMETER_SET,
                    **inputs[step]}
            for kind in contenders:  # alternating: one of each, then again
                sample = measure(kind, args)
                samples[kind, step].append(sample)
                print(f"  run {r + 1}/{repeat}  {step:.0e} s  {kind:<10} "
                      f"{us_per_step(sample, kind, 'cpu'):8.2f} us/step CPU, "
                      f"{us_per_step(sample, kind, 'wall'):8.2f} us/step wall", flush=True)
            for kind in whole:
                sample = measure_whole(kind, args, folder / "whole" / kind)
                if sample is None:
                    continue
                wholes[kind, step].append(sample)
                print(f"  run {r + 1}/{repeat}  {step:.0e} s  {kind:<10} whole process {sample['cpu_s']:7.2f} s CPU, "
                      f"{sample['wall_s']:7.2f} s wall, {sample['written_bytes'] / 1e6:.1f} MB written", flush=True)
    medians = {(clock, kind, step): statistics.median(us_per_step(x, kind, clock) for x in v)
               for (kind, step), v in samples.items() for clock in CLOCKS}
    overhead = {(clock, step, part): statistics.median(overhead_us_per_step(x, clock)[part]
                                                       for x in samples["doStep", step])
                for step in steps for clock in CLOCKS for part in ("set/get", "kernel", "overhead")
                if ("doStep", step) in samples}
    whole_medians = {(clock, kind, step): statistics.median(x[f"{clock}_s"] for x in v)
                     for (kind, step), v in wholes.items() if v for clock in CLOCKS}
    return {"medians": medians, "samples": samples, "overhead": overhead, "whole": whole_medians,
            "whole_samples": wholes}


def format_whole_table(result: dict, steps: list[float], whole: list[str], clock: str) -> str:
    """The whole process next to its stepping loop (the loop's median per-step time
    times the steps of the horizon), and their ratio."""
    med, loop = result["whole"], result["medians"]
    lines = ["| contender | " + " | ".join(f"{s:.0e} s: whole process [s] | stepping loop [s] | whole / loop"
                                          for s in steps) + " |",
             "|---|" + "---|---|---|" * len(steps)]
    stop_s = result["stop_s"]
    for kind in whole:
        cells = []
        for s in steps:
            if (clock, kind, s) not in med:
                cells.append("not installed | - | -")
                continue
            total = med[clock, kind, s]
            if (clock, kind, s) in loop:
                looped = loop[clock, kind, s] * 1e-6 * round(stop_s / s)
                cells.append(f"{total:.2f} | {looped:.2f} | {total / looped:.2f}")
            else:
                cells.append(f"{total:.2f} | - | -")
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_table(result: dict, steps: list[float], contenders: list[str], clock: str) -> str:
    med = result["medians"]
    lines = ["| contender | " + " | ".join(f"{s:.0e} s: us/step | real-time factor | ratio to fastest"
                                          for s in steps) + " |",
             "|---|" + "---|---|---|" * len(steps)]
    masters = [k for k in contenders if k in MASTERS]
    fastest = {s: min(med[clock, k, s] for k in masters) if masters else None for s in steps}
    for kind in contenders:
        cells = []
        for s in steps:
            us = med[clock, kind, s]
            ratio = f"{us / fastest[s]:.2f}" if fastest[s] else "-"
            cells.append(f"{us:.2f} | {1e6 * s / us:.1f} | {ratio}")
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    if "doStep" in contenders:
        for s in steps:
            o = {part: result["overhead"][clock, s, part] for part in ("set/get", "kernel", "overhead")}
            lines.append(f"\nat {s:.0e} s: master overhead (timed native run: loop - doStep) {o['overhead']:.2f} us "
                         f"per macro step = {o['set/get']:.2f} us inside the FMUs' set/get functions "
                         f"+ {o['kernel']:.2f} us in the kernel itself")
    return "\n".join(lines)


def plot(result: dict, steps: list[float], contenders: list[str], out: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    med = {(k, s): v for (clock, k, s), v in result["medians"].items() if clock == "cpu"}
    fig, axes = plt.subplots(1, len(steps), figsize=(5.5 * len(steps), 3.6), squeeze=False)
    for ax, s in zip(axes[0], steps):
        values = [med[k, s] for k in contenders]
        bars = ax.barh(contenders, values, color=["tab:green" if k == "native" else
                                                  "tab:gray" if k == "doStep" else "tab:blue" for k in contenders])
        ax.invert_yaxis()
        ax.set_xlabel("us per macro step (CPU time, median)")
        ax.set_title(f"step {s:.0e} s")
        for bar, v in zip(bars, values):
            ax.text(bar.get_width(), bar.get_y() + bar.get_height() / 2, f" {v:.1f}", va="center", fontsize=8)
        ax.set_xlim(0, max(values) * 1.18)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = out / "compare_masters.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stop", type=float, default=60.0, help="horizon [s] (default 60)")
    p.add_argument("--steps", default="1e-3,1e-4", help="comma-separated base steps [s]")
    p.add_argument("--repeat", type=int, default=3, help="runs of each contender (median taken)")
    p.add_argument("--contenders", default=",".join(CONTENDERS), help=f"subset of {','.join(CONTENDERS)}")
    p.add_argument("--out", default="results/compare_masters", help="folder for the chart, table and inputs")
    p.add_argument("--no-whole", action="store_true", help="leave out the whole-process measurements")
    p.add_argument("--worker", nargs=2, metavar=("KIND", "JSON"), help=argparse.SUPPRESS)
    p.add_argument("--whole-worker", nargs=2, metavar=("KIND", "JSON"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    sys.path.insert(0, str(REPO))  # this checkout's orchestrator, as in the worker processes
    if args.worker:
        print(json.dumps(worker(args.worker[0], json.loads(args.worker[1]))))
        return 0
    if args.whole_worker:
        whole_worker(args.whole_worker[0], json.loads(args.whole_worker[1]))
        return 0
    steps = [float(s) for s in args.steps.split(",")]
    contenders = [c for c in args.contenders.split(",") if c]
    unknown = sorted(set(contenders) - set(CONTENDERS))
    if unknown:
        p.error(f"unknown contender(s) {', '.join(unknown)}; choose from {', '.join(CONTENDERS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    where = machine()
    title = f"{SCENARIO}, {ALGORITHM}, {args.stop:g} s horizon, median of {args.repeat}; {where}"
    print(title)
    whole = [] if args.no_whole else [k for k in WHOLE if k in contenders or k == "omsimulator"]
    result = run_comparison(steps, args.stop, args.repeat, contenders, out / "inputs", whole)
    result["stop_s"] = args.stop
    text = title + "\n\n"
    for clock, what in (("cpu", "CPU time of the stepping (the process's, all threads)"),
                        ("wall", "wall time of the stepping")):
        text += f"{what}:\n\n{format_table(result, steps, contenders, clock)}\n\n"
    if whole:
        text += ("CPU time of the whole process (start, checks, loading, stepping, writing) and of its "
                 f"stepping loop:\n\n{format_whole_table(result, steps, whole, 'cpu')}\n\n")
    print()
    print(text)
    (out / "compare_masters.md").write_text(text)
    (out / "compare_masters.json").write_text(json.dumps(
        {"title": title, "samples": {f"{k} {s:g}": v for (k, s), v in result["samples"].items()},
         "whole_samples": {f"{k} {s:g}": v for (k, s), v in result["whole_samples"].items()}}, indent=1))
    print(f"chart: {plot(result, steps, contenders, out, title)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
