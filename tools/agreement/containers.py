"""Building and measuring fmucontainer FMUs (used by tests/interop/test_fmucontainer.py,
tools/docs_numbers.py and benchmarks/compare_masters.py): the FMUs of paper scenario 2 combined into ONE FMU with
fmu_manipulation_toolbox's ``fmucontainer`` (PyPI), run in fmpy; and, in the second
half of this file (``test_paper1_container_*``), ALL FOUR contract FMUs (PowerSupply,
MotorGroup twice, VehicleDynamics, SlipController: paper scenario 1) in one container,
run in fmpy over the first 20 s and compared with the orchestrator's run of paper1.json
(see the comment block there for its own limitations).

The container embeds VehicleDynamics and SlipController with the scenario's
connections (controller.torque_ref -> vehicle.torque_1 and vehicle.torque_2,
vehicle.v -> controller.v, vehicle.omega_w -> controller.omega_w), the initial
conditions v_start = 10.5 m/s, omega_w_start = 50 rad/s and control_mode = 1 (the
container's ``start`` block), and ``rail_condition`` as ONE container input feeding both FMUs.

Steps: the container's internal step (the step it gives the embedded FMUs) is
CONTAINER_STEP = 1 ms, the scenario's step; fmpy, the master, steps the container by
MASTER_STEP = 10 ms (ten internal steps per call). The embedded FMUs split each 1 ms
into 4 ode5 sub-steps of their own (VehicleDynamics solver_step 2.5e-4 s).

fmucontainer's default ("parallel") schedule is Jacobi: both embedded FMUs step from
the values of the previous internal step; ``sequential`` is Gauss-Seidel in the listed
order (vehicle, then controller). Both are built and compared with the same
schedule written out here over fmpy FMU2Slave, and the sequential one with the
orchestrator's Gauss-Seidel run of paper2.json.

Limitations of fmucontainer 2.0 met here (the tests pin the first two down):
* the container's variables carry no units (the embedded FMUs' units are dropped);
  (its modelDescription.xml lists every exposed output in ModelStructure/
  InitialUnknowns, which fmpy's validate_fmu accepts now that v and omega_w are
  initial="calculated" from the parameters v_start and omega_w_start);
* a state itself cannot be exposed as a container parameter (its initial-condition
  parameter, e.g. v_start, can): exposing VehicleDynamics.v as an input fails with "Tried to use 'Port VehicleDynamics.fmu/v'
  as INPUT of the container but FMU causality is 'output'." (logged CRITICAL while
  the fmucontainer command still exits with status 0; parameters such as
  control_mode can be exposed);
* the container is Co-Simulation only, and its DefaultExperiment takes
  stopTime = 10 s from VehicleDynamics: the stop time must be given (30 s);
* the container logs "Solver configure...." with status fmi2Error at instantiation
  even though nothing is wrong (it has no Model Exchange FMU to integrate).
"""
from __future__ import annotations

import ctypes
import functools
import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy.model_description import ValidationError
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

import orchestrator
from orchestrator.api import prepare
from orchestrator.fmus import fmu_path
from orchestrator.scenario import builtin_scenarios

from tools.agreement import work_folder


CONTAINER_STEP = 1e-3


MASTER_STEP = 1e-2


STOP = 30.0


SIGNALS = ["v", "omega_w", "slip", "torque_ref"]


def rail_at(t: float) -> int:
    """The scenario's rail condition: dry, wet from 10 s, low from 20 s."""
    return 0 if t < 10.0 - 1e-9 else (1 if t < 20.0 - 1e-9 else 2)


# fmpy formats the FMUs' variadic log messages in C and forwards them to ONE
# process-wide Python logger, the one registered last. orchestrator.run registers its
# own and frees it when the run ends, after which any FMU that logs through fmpy's
# default callbacks calls freed memory (segmentation fault; the container logs at
# instantiation). So every FMU here is given a logger of its own, registered just
# before use, and the callback objects are kept for the life of the process.
FMU_LOG: list[tuple[int, str]] = []


KEEP_ALIVE: list = []


def log_message(component, instance_name, status, category, message):
    FMU_LOG.append((status, (message or b"").decode("utf-8", "replace")))


def live_callbacks() -> fmi2CallbackFunctions:
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log_message)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    addLoggerProxy(ctypes.byref(cb))
    KEEP_ALIVE.append(cb)
    return cb


def container_description(name: str, sequential: bool) -> dict:
    veh, ctl = "VehicleDynamics.fmu", "SlipController.fmu"
    return {
        "name": name,
        "step_size": CONTAINER_STEP,
        "sequential": sequential,
        "auto_link": False, "auto_input": False, "auto_output": False,
        "fmu": [veh, ctl],
        "input": [["rail_condition", veh, "rail_condition"], ["rail_condition", ctl, "rail_condition"]],
        "output": [[veh, "v", "v"], [veh, "omega_w", "omega_w"], [veh, "slip", "slip"], [veh, "mu", "mu"],
                   [ctl, "torque_ref", "torque_ref"], [ctl, "lambda_opt", "lambda_opt"]],
        "link": [[ctl, "torque_ref", veh, "torque_1"], [ctl, "torque_ref", veh, "torque_2"],
                 [veh, "v", ctl, "v"], [veh, "omega_w", ctl, "omega_w"]],
        "start": [[veh, "v_start", "10.5"], [veh, "omega_w_start", "50"], [ctl, "control_mode", "1"]],
    }


def fmucontainer_command() -> list[str]:
    exe = Path(sys.executable).parent / "fmucontainer"
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("fmucontainer")
    assert found, "fmucontainer (PyPI fmu-manipulation-toolbox) is not installed"
    return [found]


def build_container(folder: Path, name: str, sequential: bool, description: dict | None = None) -> tuple[Path, str]:
    """Build ``name`` with the fmucontainer CLI from ``description`` (by default the
    paper-2 one of container_description) in ``folder``, which holds the FMUs."""
    desc = folder / f"{Path(name).stem}.json"
    if description is None:
        description = container_description(name, sequential)
    desc.write_text(json.dumps(description, indent=2))
    proc = subprocess.run(fmucontainer_command() + ["-container", desc.name, "-fmu-directory", str(folder)],
                          capture_output=True, text=True, cwd=folder)
    log = proc.stdout + proc.stderr
    fmu = folder / name
    # fmucontainer exits with 0 even when it logs CRITICAL and writes nothing
    assert proc.returncode == 0 and fmu.is_file() and "CRITICAL" not in log, log
    return fmu, log


@functools.cache
def paper2_containers() -> dict:
    """The paper-2 containers (parallel and sequential schedule), built once per process
    (tools/docs_numbers.py measures with them too)."""
    folder = work_folder() / "container"
    folder.mkdir()
    for m in ("VehicleDynamics", "SlipController"):
        shutil.copy(fmu_path(m), folder / f"{m}.fmu")
    par, par_log = build_container(folder, "Paper2Container.fmu", sequential=False)
    seq, seq_log = build_container(folder, "Paper2ContainerSeq.fmu", sequential=True)
    return {"folder": folder, "parallel": par, "sequential": seq, "log": par_log, "seq_log": seq_log}


def simulate_container(fmu: Path):
    rail = np.array([(0.0, 0), (10.0, 1), (20.0, 2)], dtype=[("time", np.float64), ("rail_condition", np.int32)])
    FMU_LOG.clear()
    return fmpy.simulate_fmu(str(fmu), logger=log_message, start_time=0.0, stop_time=STOP, step_size=MASTER_STEP,
                             output_interval=MASTER_STEP, input=rail,
                             output=["v", "omega_w", "slip", "mu", "torque_ref", "lambda_opt", "rail_condition"])


@functools.cache
def paper2_container_runs() -> dict:
    """Both paper-2 containers run in fmpy over the 30 s, with their FMU logs."""
    containers = paper2_containers()
    runs = {}
    for k in ("parallel", "sequential"):
        runs[k] = simulate_container(containers[k])
        runs[k + "_log"] = list(FMU_LOG)
    return runs


class Slave:
    def __init__(self, path: Path, folder: Path):
        md = fmpy.read_model_description(str(path))
        unzip = fmpy.extract(str(path), unzipdir=str(folder / md.modelName))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=md.modelName)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu.instantiate(callbacks=live_callbacks())
        self.fmu.setupExperiment(startTime=0.0)

    def set(self, **values):
        for k, x in values.items():
            if isinstance(x, int):
                self.fmu.setInteger([self.vr[k]], [x])
            else:
                self.fmu.setReal([self.vr[k]], [x])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])


def run_separately(folder: Path, method: str) -> np.ndarray:
    """Paper scenario 2 over the two FMUs at CONTAINER_STEP: "jacobi" (both step from the
    previous step's values) or "gauss-seidel" (vehicle first, the controller sees its new
    outputs). Columns: SIGNALS."""
    veh = Slave(fmu_path("VehicleDynamics"), folder / method)
    ctl = Slave(fmu_path("SlipController"), folder / method)
    veh.set(v_start=10.5, omega_w_start=50.0)
    ctl.set(control_mode=1)
    veh.fmu.enterInitializationMode()
    ctl.fmu.enterInitializationMode()
    veh.set(rail_condition=0)
    ctl.set(rail_condition=0)
    v, w = veh.get("v", "omega_w")
    ctl.set(v=v, omega_w=w)
    (tq,) = ctl.get("torque_ref")
    veh.set(torque_1=tq, torque_2=tq)
    veh.fmu.exitInitializationMode()
    ctl.fmu.exitInitializationMode()
    n = int(round(STOP / CONTAINER_STEP))
    out = np.empty((n + 1, len(SIGNALS)))
    v, w, s = veh.get("v", "omega_w", "slip")
    (tq,) = ctl.get("torque_ref")
    out[0] = (v, w, s, tq)
    for k in range(n):
        t = k * CONTAINER_STEP
        rc = rail_at(t)
        veh.set(rail_condition=rc, torque_1=tq, torque_2=tq)
        ctl.set(rail_condition=rc, v=v, omega_w=w)
        veh.fmu.doStep(t, CONTAINER_STEP)
        if method == "gauss-seidel":
            v, w = veh.get("v", "omega_w")
            ctl.set(v=v, omega_w=w)
        ctl.fmu.doStep(t, CONTAINER_STEP)
        v, w, s = veh.get("v", "omega_w", "slip")
        (tq,) = ctl.get("torque_ref")
        out[k + 1] = (v, w, s, tq)
    for f in (veh.fmu, ctl.fmu):
        f.terminate()
        f.freeInstance()
    return out


@functools.cache
def sequential_container_against_the_orchestrator() -> dict[str, float]:
    """max |container - orchestrator| / max |orchestrator| per signal: the sequential
    container against the orchestrator's Gauss-Seidel run of paper2.json at 1 ms, at the
    common 10 ms points (the figure of docs/interop.md, tools/docs_numbers.py)."""
    res = orchestrator.run("paper2", algorithm="gauss-seidel", step_s=CONTAINER_STEP, plots=False)
    assert res.complete, res.error
    r = paper2_container_runs()["sequential"]
    d = res.data
    k = np.round(d.index.to_numpy() / MASTER_STEP)
    on_grid = np.abs(d.index.to_numpy() / MASTER_STEP - k) < 1e-6
    idx = k[on_grid].astype(int)
    assert len(idx) == len(r)
    out = {}
    for name, col in (("v", "vehicle.v"), ("omega_w", "vehicle.omega_w"), ("slip", "vehicle.slip"),
                      ("torque_ref", "controller.torque_ref")):
        ref = d[col].to_numpy()[on_grid]
        out[name] = float(np.max(np.abs(r[name][idx] - ref)) / np.max(np.abs(ref)))
    return out


PAPER1 = json.loads(builtin_scenarios()["paper1"].read_text())


P1_STOP = 20.0


P1_STEP = CONTAINER_STEP


#: container outputs (orchestrator column names); the last two are Integer and Boolean
P1_OUTPUTS = ["vehicle.v", "vehicle.x", "supply.v_dc", "motor_1.i_a", "motor_1.i_f", "motor_2.i_a", "motor_2.i_f",
              "controller.torque_ref", "motor_1.reversal_phase", "supply.contactor_closed"]


def p1_instance(component: str) -> str:
    return f"{PAPER1['components'][component]['fmu']}_{component}.fmu"


def p1_split(ref: str) -> tuple[str, str]:
    comp, var = ref.strip().split(".", 1)
    return comp, var


def p1_start_text(value) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else repr(value)


def p1_input_name(sig: dict) -> str:
    return p1_split(sig["to"][0])[1]


def p1_description(name: str, sequential: bool, order: list[str]) -> dict:
    """The fmucontainer JSON of paper1.json; embedded FMUs in ``order`` (the sequential
    schedule steps them in this order)."""
    comps = PAPER1["components"]
    assert sorted(order) == sorted(comps)
    links = []
    for conn in PAPER1["connections"]:
        src, dst = (p1_split(x) for x in conn.split("->"))
        links.append([p1_instance(src[0]), src[1], p1_instance(dst[0]), dst[1]])
    inputs = []
    for sig in PAPER1["signals"].values():
        for target in sig["to"]:
            comp, var = p1_split(target)
            inputs.append([p1_input_name(sig), p1_instance(comp), var])
    start = []
    for comp, c in comps.items():
        for block in ("parameters", "start_values"):
            for var, value in c.get(block, {}).items():
                start.append([p1_instance(comp), var, p1_start_text(value)])
    return {
        "name": name,
        "step_size": P1_STEP,
        "sequential": sequential,
        "auto_link": False, "auto_input": False, "auto_output": False,
        "fmu": [p1_instance(c) for c in order],
        "path": {p1_instance(c): f"{comps[c]['fmu']}.fmu" for c in order},
        "input": inputs,
        "output": [[p1_instance(p1_split(ref)[0]), p1_split(ref)[1], ref] for ref in P1_OUTPUTS],
        "link": links,
        "start": start,
    }


def p1_signal_value(sig: dict, t: float, before: bool = False):
    """The value the orchestrator gives signal ``sig`` at time t (``before``: just before t)."""
    if sig["type"] == "constant":
        return sig["value"]
    assert sig["type"] == "time_table", (
        f"{sig['type']}: a track table (over vehicle.x) would need the value for the positions the window reaches")
    ts, vs = np.asarray(sig["time_s"], float), np.asarray(sig["values"], float)
    if sig.get("interpolation", "linear") == "linear":
        return float(np.interp(t, ts, vs))
    i = np.searchsorted(ts, t, side="left" if before else "right") - 1
    return float(vs[max(i, 0)])


def p1_inputs(container: Path, stop: float) -> np.ndarray:
    """paper1's signals over [0, stop] as fmpy input rows: a row at 0, at stop and at each
    breakpoint in between (two rows, before and after, where a step table changes; the
    linear speed profile is exact between rows)."""
    md = fmpy.read_model_description(str(container))
    types = {v.name: v.type for v in md.modelVariables if v.causality == "input"}
    sigs = {p1_input_name(s): s for s in PAPER1["signals"].values()}
    assert sorted(types) == sorted(sigs)
    dtype = [("time", np.float64)] + [(n, {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_}[types[n]])
                                      for n in sigs]
    times = {0.0, stop}
    for s in sigs.values():
        times.update(t for t in s.get("time_s", []) if 0.0 < t < stop)
    rows = []
    for t in sorted(times):
        before = tuple(p1_signal_value(s, t, before=True) for s in sigs.values())
        after = tuple(p1_signal_value(s, t) for s in sigs.values())
        if 0.0 < t and before != after:
            rows.append((t,) + before)
        rows.append((t,) + after)
    return np.array(rows, dtype=dtype)


@functools.cache
def paper1_containers() -> dict:
    """The paper-1 containers (Jacobi and Gauss-Seidel), their fmpy runs and the
    orchestrator's runs of paper1.json over the window; made once per process
    (tools/docs_numbers.py measures with them too)."""
    folder = work_folder() / "container_paper1"
    folder.mkdir()
    for m in sorted({c["fmu"] for c in PAPER1["components"].values()}):
        shutil.copy(fmu_path(m), folder / f"{m}.fmu")
    order = prepare("paper1", algorithm="gauss-seidel", step_s=P1_STEP, stop_time_s=P1_STOP).order
    out = {"folder": folder, "order": order}
    for mode, sequential in (("parallel", False), ("sequential", True)):
        name = f"Paper1Container{'Seq' if sequential else ''}.fmu"
        out[mode], out[mode + "_build_log"] = build_container(folder, name, sequential,
                                                              p1_description(name, sequential, order))
    out["input"] = p1_inputs(out["sequential"], P1_STOP)
    for key, mode, step in (("parallel_run", "parallel", P1_STEP), ("sequential_run", "sequential", P1_STEP),
                            ("sequential_run_10ms", "sequential", MASTER_STEP)):
        FMU_LOG.clear()
        out[key] = fmpy.simulate_fmu(str(out[mode]), logger=log_message, start_time=0.0, stop_time=P1_STOP,
                                     step_size=step, output_interval=step, input=out["input"], output=P1_OUTPUTS)
        out[key + "_log"] = list(FMU_LOG)
    for method in ("jacobi", "gauss-seidel"):
        res = orchestrator.run("paper1", algorithm=method, step_s=P1_STEP, stop_time_s=P1_STOP, plots=False)
        assert res.complete, res.error
        out[method] = res.data
    return out


def p1_on_orchestrator_grid(run, data, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices into the container run (every ``step``) of the orchestrator's recorded
    times (every 20 ms), and those times."""
    t = data.index.to_numpy()
    k = np.round(t / step)
    assert np.allclose(k * step, t, atol=1e-9, rtol=0)
    idx = k.astype(int)
    assert np.allclose(run["time"][idx], t, atol=1e-9, rtol=0)
    return idx, t


@functools.cache
def paper1_container_against_the_orchestrator(mode: str, method: str) -> dict[str, float]:
    """max |container - orchestrator| / max |orchestrator| per real signal at the
    orchestrator's recorded points (the figure of docs/interop.md, tools/docs_numbers.py)."""
    runs = paper1_containers()
    run, data = runs[mode + "_run"], runs[method]
    idx, _ = p1_on_orchestrator_grid(run, data, P1_STEP)
    out = {}
    for name in ("vehicle.v", "supply.v_dc", "motor_1.i_a", "motor_1.i_f", "motor_2.i_a", "motor_2.i_f",
                 "vehicle.x", "controller.torque_ref"):
        ref = data[name].to_numpy()
        out[name] = float(np.max(np.abs(run[name][idx] - ref)) / np.max(np.abs(ref)))
    return out
