"""Issue 4 item 6: the FMUs of paper scenario 2 combined into ONE FMU with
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
import pytest
from fmpy.model_description import ValidationError
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

import orchestrator
from orchestrator.api import prepare
from orchestrator.fmus import fmu_path
from orchestrator.scenario import builtin_scenarios

from interop_agreement import work_folder

CONTAINER_STEP = 1e-3
MASTER_STEP = 1e-2
STOP = 30.0
#: Table 1: Burckhardt (alpha1, alpha2, alpha3) per rail condition (Eq 12)
TABLE1 = {0: (0.4048, 2.0148, 0.0751), 1: (0.1417, 2.0148, 0.0263), 2: (0.0405, 2.0147, 0.0075)}
WINDOWS = {0: (0.0, 10.0), 1: (10.0, 20.0), 2: (20.0, 30.0)}
#: slip within this fraction of lambda* over the last 2 s of each 10 s window
TOL_SLIP = 0.01
#: mu within this fraction of mu* over the same 2 s (the curve is flat at its top)
TOL_MU = 1e-3
#: container vs the same schedule over the separate FMUs, relative to max |signal|
TOL_SAME_SCHEDULE = 1e-9
SIGNALS = ["v", "omega_w", "slip", "torque_ref"]


def lambda_star(a1, a2, a3):
    """Eq 20: ln(a1*a2/a3)/a2."""
    return math.log(a1 * a2 / a3) / a2


def mu_eq12(lam, a1, a2, a3):
    """Eq 12 for lambda >= 0."""
    return a1 * (1.0 - math.exp(-a2 * lam)) - a3 * lam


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
_KEEP_ALIVE: list = []


def _log_message(component, instance_name, status, category, message):
    FMU_LOG.append((status, (message or b"").decode("utf-8", "replace")))


def live_callbacks() -> fmi2CallbackFunctions:
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(_log_message)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    addLoggerProxy(ctypes.byref(cb))
    _KEEP_ALIVE.append(cb)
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
    return fmpy.simulate_fmu(str(fmu), logger=_log_message, start_time=0.0, stop_time=STOP, step_size=MASTER_STEP,
                             output_interval=MASTER_STEP, input=rail,
                             output=["v", "omega_w", "slip", "mu", "torque_ref", "lambda_opt", "rail_condition"])


@pytest.fixture(scope="module")
def containers() -> dict:
    return paper2_containers()


@functools.cache
def paper2_container_runs() -> dict:
    """Both paper-2 containers run in fmpy over the 30 s, with their FMU logs."""
    containers = paper2_containers()
    runs = {}
    for k in ("parallel", "sequential"):
        runs[k] = simulate_container(containers[k])
        runs[k + "_log"] = list(FMU_LOG)
    return runs


@pytest.fixture(scope="module")
def container_runs() -> dict:
    return paper2_container_runs()


# ---- the separate FMUs under the same schedule ------------------------------------------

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


# ---- tests ----------------------------------------------------------------------------------

def test_container_interface(containers):
    md = fmpy.read_model_description(str(containers["parallel"]))
    assert md.coSimulation is not None and md.modelExchange is None
    inputs = {v.name: v for v in md.modelVariables if v.causality == "input"}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert list(inputs) == ["rail_condition"] and inputs["rail_condition"].type == "Integer"
    assert outputs == {"v", "omega_w", "slip", "mu", "torque_ref", "lambda_opt"}
    assert "step_size=0.001" in containers["log"]
    assert validate_fmu(str(containers["parallel"])) == []


@pytest.mark.parametrize("mode", ["parallel", "sequential"])
def test_paper2_in_the_container_converges_to_the_optimal_slip(container_runs, mode):
    """Fig 17: in each 10 s window the slip of Eq 5 is within TOL_SLIP of lambda*
    (Eq 20, Table 1) over the last 2 s, and mu is the curve's peak mu* (so the rail
    condition reached the vehicle: mu* is 0.279, 0.0975, 0.0279)."""
    r = container_runs[mode]
    assert r["time"][-1] == pytest.approx(STOP)
    # the container's only error-status message is a spurious one (module docstring)
    errors = [m for status, m in container_runs[mode + "_log"] if status >= 3]
    assert errors in ([], ["Solver configure...."]), errors
    assert r["v"][0] == 10.5 and r["omega_w"][0] == 50.0  # the container's start values
    for cond, (t0, t1) in WINDOWS.items():
        lam = lambda_star(*TABLE1[cond])
        mu_star = mu_eq12(lam, *TABLE1[cond])
        last = (r["time"] >= t1 - 2.0 - 1e-9) & (r["time"] < t1 - 1e-9)
        assert last.sum() == 200
        assert np.all(r["rail_condition"][last] == cond)
        slip_err = np.max(np.abs(r["slip"][last] - lam)) / lam
        assert slip_err <= TOL_SLIP, f"rail {cond}: slip off lambda*={lam:.5f} by {slip_err:.3%}"
        mu_err = np.max(np.abs(r["mu"][last] - mu_star)) / mu_star
        assert mu_err <= TOL_MU, f"rail {cond}: mu off mu*={mu_star:.5f} by {mu_err:.3g}"
        # the controller's lambda_opt output is Eq 20 of this window's condition
        assert np.allclose(r["lambda_opt"][last], lam, rtol=1e-12, atol=0)


@pytest.mark.parametrize("mode,method", [("parallel", "jacobi"), ("sequential", "gauss-seidel")])
def test_container_agrees_with_the_separate_fmus(container_runs, tmp_path, mode, method):
    """The container (internal step 1 ms, driven at 10 ms) equals the two FMUs run
    separately at 1 ms with the same schedule, at every 10 ms point."""
    r = container_runs[mode]
    ref = run_separately(tmp_path, method)[:: int(round(MASTER_STEP / CONTAINER_STEP))]
    assert len(ref) == len(r)
    for j, name in enumerate(SIGNALS):
        diff = np.max(np.abs(r[name] - ref[:, j])) / np.max(np.abs(ref[:, j]))
        assert diff <= TOL_SAME_SCHEDULE, f"{mode} {name}: {diff:.3g}"


def test_parallel_and_sequential_schedules_differ(container_runs):
    """The two schedules differ by one step of coupling delay: visibly (this keeps the
    schedule comparison above meaningful)."""
    a, b = container_runs["parallel"], container_runs["sequential"]
    assert np.max(np.abs(a["torque_ref"] - b["torque_ref"])) > 1.0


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


def test_sequential_container_agrees_with_the_orchestrator(container_runs):
    """The orchestrator's Gauss-Seidel run of paper2.json at 1 ms, at the common 10 ms points."""
    for name, diff in sequential_container_against_the_orchestrator().items():
        assert diff <= TOL_SAME_SCHEDULE, f"{name}: {diff:.3g}"


# ==== all four contract FMUs: paper scenario 1 in ONE container ================================
#
# The container is generated from orchestrator/scenarios/paper1.json: one embedded FMU per
# component (MotorGroup twice), a link per connection, a container input per signal (named
# after the target variable: v_ref, u_line, rail_condition, gradient, curve_radius; the
# rail signal feeds both vehicle and controller), and the components' parameters and start
# values (motor i_f_start = 22.78157 A; controller kp_a, ki_a, tau_meas) in the
# ``start`` block. The exposed outputs are named as the orchestrator's columns.
#
# Two instances of one FMU: fmucontainer's supported way is the JSON ``path`` block, which
# maps an instance name to its FMU file ({"MotorGroup_motor_1.fmu": "MotorGroup.fmu", ...});
# each instance is extracted into its own resources/NN/ folder. Instance names must be
# chosen with care (test_paper1_container_instance_names): the tool's default name for a
# second instance, "MotorGroup-1.fmu", gives local variables such as "motorgroup-1.i_dc",
# which fmpy's validate_fmu rejects for the "structured" naming convention the container
# declares; and an instance named after its component ("supply.fmu") gives a local
# "supply.v_dc" (the linked value) next to the exposed output "supply.v_dc" without any
# message from fmucontainer, which fmpy then refuses to load ('The variable name
# "supply.v_dc" (line 2) is not unique.'). So the instances are named <FMU>_<component>.fmu.
#
# fmucontainer warns "Loop of links through the embedded FMU '...': it is initialized
# without the values its inputs get from the loop." for PowerSupply, both MotorGroups and
# SlipController (the orchestrator instead sweeps the connections in initialization mode
# until they settle); for paper 1 this changes nothing measurable (the start values are
# consistent: charged capacitor, zero current and torque). Its DefaultExperiment stopTime
# is 3 s ("stop_time=3.0 (deduced from 'PowerSupply_supply.fmu')"): the stop time must be given.
# As for paper 2, the exposed outputs carry no units, and ModelStructure/InitialUnknowns
# lists the exact-initial outputs (the energy integrals; validate_fmu's only finding).
#
# Window: the first P1_STOP = 20 s, phase 1 of the speed profile (0 -> 3.5 m/s in 10 s,
# +0.35 m/s2) and the start of phase 2 (3.5 -> 8.3 m/s from 10 s to 50 s, +0.12 m/s2).
# paper1's gradient and curve tables are over TIME (time_s), 0 until 145 s; they are fed
# as container inputs all the same, from the tables, over the window.
#
# Master step: fmpy steps the container by its internal step, 1 ms, so that every input
# is set at every internal step, as the orchestrator does; driven at 10 ms the container
# holds v_ref for ten internal steps (it cannot interpolate inputs), which is a different
# (sample-and-hold) input, compared separately with a looser tolerance.

PAPER1 = json.loads(builtin_scenarios()["paper1"].read_text())
P1_STOP = 20.0
P1_STEP = CONTAINER_STEP
#: container outputs (orchestrator column names); the last two are Integer and Boolean
P1_OUTPUTS = ["vehicle.v", "vehicle.x", "supply.v_dc", "motor_1.i_a", "motor_1.i_f", "motor_2.i_a", "motor_2.i_f",
              "controller.torque_ref", "motor_1.reversal_phase", "supply.contactor_closed"]
#: container at 1 ms vs the orchestrator at 1 ms, same schedule: relative to max |signal|
#: (measured: below 1e-14, round-off)
TOL_P1_SAME_SCHEDULE = 1e-9
#: container driven at 10 ms (v_ref held for 10 internal steps) vs the orchestrator at 1 ms,
#: relative to max |signal| (measured: v 4.2e-4, v_dc 1.3e-4, i_a 9.5e-3, i_f 0 while the
#: excitation source is saturated, i.e. before field weakening begins)
TOL_P1_HELD_INPUT = {"vehicle.v": 1e-3, "supply.v_dc": 1e-3, "motor_1.i_a": 2e-2, "motor_1.i_f": 1e-9}
#: uf/Rf (Table 1): full field, the excitation source saturated at uf
IF_FULL = 267.0 / 11.72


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
        out[key] = fmpy.simulate_fmu(str(out[mode]), logger=_log_message, start_time=0.0, stop_time=P1_STOP,
                                     step_size=step, output_interval=step, input=out["input"], output=P1_OUTPUTS)
        out[key + "_log"] = list(FMU_LOG)
    for method in ("jacobi", "gauss-seidel"):
        res = orchestrator.run("paper1", algorithm=method, step_s=P1_STEP, stop_time_s=P1_STOP, plots=False)
        assert res.complete, res.error
        out[method] = res.data
    return out


@pytest.fixture(scope="module")
def paper1() -> dict:
    return paper1_containers()


def p1_on_orchestrator_grid(run, data, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices into the container run (every ``step``) of the orchestrator's recorded
    times (every 20 ms), and those times."""
    t = data.index.to_numpy()
    k = np.round(t / step)
    assert np.allclose(k * step, t, atol=1e-9, rtol=0)
    idx = k.astype(int)
    assert np.allclose(run["time"][idx], t, atol=1e-9, rtol=0)
    return idx, t


def test_paper1_container_interface(paper1):
    """One Co-Simulation FMU with the five signal inputs and the chosen outputs; the two
    MotorGroup instances are separate embedded FMUs of the same model."""
    fmu = paper1["parallel"]
    md = fmpy.read_model_description(str(fmu))
    assert md.coSimulation is not None and md.modelExchange is None
    inputs = {v.name: v.type for v in md.modelVariables if v.causality == "input"}
    outputs = {v.name: v for v in md.modelVariables if v.causality == "output"}
    assert inputs == {"v_ref": "Real", "u_line": "Real", "rail_condition": "Integer", "gradient": "Real",
                      "curve_radius": "Real"}
    assert list(outputs) == P1_OUTPUTS
    assert outputs["motor_1.reversal_phase"].type == "Integer" and outputs["supply.contactor_closed"].type == "Boolean"
    # the exposed i_f is initial="calculated" (from i_f_start), so it shows no start value
    assert outputs["motor_1.i_f"].start is None
    with zipfile.ZipFile(fmu) as z:
        txt = z.read("resources/container.txt").decode()
        assert sum(1 for n in z.namelist() if n.endswith("/binaries/linux64/MotorGroup.so")) == 2
    for comp in paper1["order"]:
        assert f"{p1_instance(comp)} 2 0\n{PAPER1['components'][comp]['fmu']}\n" in txt
    log = paper1["parallel_build_log"]
    assert "step_size=0.001" in log
    for comp in ("supply", "motor_1", "motor_2", "controller"):
        assert (f"Loop of links through the embedded FMU '{p1_instance(comp)}': it is initialized without the "
                "values its inputs get from the loop.") in log
    assert f"stop_time=3.0 (deduced from '{p1_instance(paper1['order'][0])}')" in log
    problems = validate_fmu(str(fmu))
    assert [p for p in problems if not p.startswith("ModelStructure/InitialUnknowns")] == []


def test_paper1_container_instance_names(paper1, tmp_path):
    """The two instance-name traps of the comment above, with the tools' own messages."""
    folder = paper1["folder"]
    order = paper1["order"]
    # 1. the tool's default name of a second instance, "MotorGroup-1.fmu"
    desc = p1_description("DashName.fmu", False, order)
    rename = {p1_instance("motor_1"): "MotorGroup.fmu", p1_instance("motor_2"): "MotorGroup-1.fmu"}
    text = json.dumps(desc)
    for a, b in rename.items():
        text = text.replace(json.dumps(a), json.dumps(b))
    desc = json.loads(text)
    desc["path"] = {k: v for k, v in desc["path"].items() if k not in rename} | {"MotorGroup-1.fmu": "MotorGroup.fmu"}
    fmu, _ = build_container(folder, "DashName.fmu", False, desc)
    problems = validate_fmu(str(fmu))
    assert any(p.startswith('"motorgroup-1.i_dc" (line 2) is not a legal variable name for naming convention '
                            '"structured"') for p in problems), problems
    # 2. instances named after their components: a local "supply.v_dc" beside the output
    desc = p1_description("SameName.fmu", False, order)
    text = json.dumps(desc)
    for comp in order:
        text = text.replace(json.dumps(p1_instance(comp)), json.dumps(f"{comp}.fmu"))
    desc = json.loads(text)
    fmu, log = build_container(folder, "SameName.fmu", False, desc)  # no message about the clash
    assert "unique" not in log and "ERROR" not in log
    with pytest.raises(ValidationError) as err:
        fmpy.read_model_description(str(fmu))
    assert 'The variable name "supply.v_dc" (line 2) is not unique.' in str(err.value)
    assert 'The variable name "vehicle.v" (line 2) is not unique.' in str(err.value)


def test_paper1_container_inputs_follow_the_scenario(paper1):
    """The fed inputs are paper1's signals over the window: v_ref is the speed profile
    (linear), the rest constant there (gradient and curve change only from 145 s)."""
    u = paper1["input"]
    assert u["time"][0] == 0.0 and u["time"][-1] == P1_STOP
    assert np.allclose(np.interp([0.0, 5.0, 10.0, 15.0, 20.0], u["time"], u["v_ref"]), [0.0, 1.75, 3.5, 4.1, 4.7],
                       rtol=0, atol=1e-12)
    assert np.all(u["u_line"] == 750.0) and np.all(u["rail_condition"] == 0)
    assert np.all(u["gradient"] == 0.0) and np.all(u["curve_radius"] == 0.0)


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


@pytest.mark.parametrize("mode,method", [("parallel", "jacobi"), ("sequential", "gauss-seidel")])
def test_paper1_container_agrees_with_the_orchestrator(paper1, mode, method):
    """The container (internal step 1 ms, driven at 1 ms) against orchestrator.run("paper1",
    algorithm=method, step_s=1 ms, stop_time_s=20 s) at its recorded points (every 20 ms):
    the four signals of the brief and four more, within TOL_P1_SAME_SCHEDULE of max
    |signal|; the Integer and Boolean outputs equal."""
    run = paper1[mode + "_run"]
    assert run["time"][-1] == pytest.approx(P1_STOP)
    errors = [m for status, m in paper1[mode + "_run_log"] if status >= 3]
    assert errors in ([], ["Solver configure...."]), errors
    data = paper1[method]
    idx, _ = p1_on_orchestrator_grid(run, data, P1_STEP)
    assert len(idx) == int(round(P1_STOP / 0.02)) + 1
    for name, diff in paper1_container_against_the_orchestrator(mode, method).items():
        assert diff <= TOL_P1_SAME_SCHEDULE, f"{mode} {name}: {diff:.3g}"
    for name in ("motor_1.reversal_phase", "supply.contactor_closed"):
        assert np.array_equal(run[name][idx].astype(int), data[name].to_numpy().astype(int)), name


def test_paper1_container_schedules(paper1):
    """Jacobi: both motor groups see the same inputs at every step, so their currents are
    equal; Gauss-Seidel in the orchestrator's order (motor_1 before the controller,
    motor_2 after it) makes them differ: the two instances are separate and the
    container's sequential schedule is the listed order."""
    assert paper1["order"].index("motor_1") < paper1["order"].index("controller") < paper1["order"].index("motor_2")
    par, seq = paper1["parallel_run"], paper1["sequential_run"]
    assert np.array_equal(par["motor_1.i_a"], par["motor_2.i_a"])
    assert np.max(np.abs(seq["motor_1.i_a"] - seq["motor_2.i_a"])) > 0.1


def test_paper1_container_driven_at_10ms(paper1):
    """Driven by fmpy at 10 ms the container holds its inputs (v_ref) over its ten 1 ms
    internal steps: within TOL_P1_HELD_INPUT of the orchestrator's 1 ms run."""
    run = paper1["sequential_run_10ms"]
    data = paper1["gauss-seidel"]
    idx, _ = p1_on_orchestrator_grid(run, data, MASTER_STEP)
    # the field current is independent of the inputs only while its source is saturated
    # (i_f_ref at or above uf/Rf); field weakening starts at 19.9 s of this window
    saturated = data["motor_1.i_f_ref"].to_numpy() >= IF_FULL
    assert saturated[: int(0.9 * len(saturated))].all()
    for name, tol in TOL_P1_HELD_INPUT.items():
        keep = saturated if name == "motor_1.i_f" else slice(None)
        ref = data[name].to_numpy()
        diff = np.max(np.abs(run[name][idx][keep] - ref[keep])) / np.max(np.abs(ref))
        assert diff <= tol, f"{name}: {diff:.3g}"


@pytest.mark.parametrize("mode", ["parallel", "sequential"])
def test_paper1_container_physics(paper1, mode):
    """Paper 1 over the window, from the container run alone (Fig 4-6):
    * phase 1: speed follows v_ref = 0.35 t: least-squares slope over 1-10 s within
      0.005 m/s2 of 0.35, each 1 s mean acceleration from 2 s to 10 s within 0.01 m/s2
      of it, |v - v_ref| <= 0.08 m/s from 1 s (the loop starts 0.06 m/s behind);
    * phase 2 (0.12 m/s2 from 10 s): slope over 15-20 s within 0.005 m/s2, |v - v_ref|
      <= 0.02 m/s from 14 s;
    * v_dc within the 500-900 V the supply admits and not above the 750 V line (motoring);
    * full field until field weakening begins at the window's end (19.9 s, 4.7 m/s):
      i_f = uf/Rf within 1e-6 A over the first 19.5 s (the parameter i_f_start reached
      the MotorGroups), no field reversal, the main contactor closed;
    * motoring current: 0 <= i_a <= iref = 460 A."""
    r = paper1[mode + "_run"]
    t, v = r["time"], r["vehicle.v"]
    v_ref = np.interp(t, [0.0, 10.0, 50.0], [0.0, 3.5, 8.3])
    m1 = (t >= 1.0 - 1e-9) & (t <= 10.0 + 1e-9)
    assert np.polyfit(t[m1], v[m1], 1)[0] == pytest.approx(0.35, abs=0.005)
    i_of = {round(x): int(round(x / P1_STEP)) for x in range(0, 21)}
    for s in range(2, 10):
        assert v[i_of[s + 1]] - v[i_of[s]] == pytest.approx(0.35, abs=0.01), f"{s}-{s + 1} s"
    assert np.max(np.abs(v[m1] - v_ref[m1])) <= 0.08
    m2 = (t >= 15.0 - 1e-9)
    assert np.polyfit(t[m2], v[m2], 1)[0] == pytest.approx(0.12, abs=0.005)
    assert np.max(np.abs(v[t >= 14.0 - 1e-9] - v_ref[t >= 14.0 - 1e-9])) <= 0.02
    v_dc = r["supply.v_dc"]
    assert 500.0 <= v_dc.min() and v_dc.max() <= 750.0 + 1e-9
    for g in ("motor_1", "motor_2"):
        assert np.max(np.abs(r[f"{g}.i_f"][t <= 19.5] - IF_FULL)) <= 1e-6
        assert r[f"{g}.i_a"].min() >= 0.0 and r[f"{g}.i_a"].max() <= 460.0
    assert np.all(r["motor_1.reversal_phase"] == 0) and np.all(r["supply.contactor_closed"])
