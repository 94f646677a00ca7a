"""Issue 4 item 6: the FMUs of paper scenario 2 combined into ONE FMU with
fmu_manipulation_toolbox's ``fmucontainer`` (PyPI), run in fmpy.

The container embeds VehicleDynamics and SlipController with the scenario's
connections (controller.torque_ref -> vehicle.torque_1 and vehicle.torque_2,
vehicle.v -> controller.v, vehicle.omega_w -> controller.omega_w), the start values
v = 10.5 m/s, omega_w = 50 rad/s and control_mode = 1 (the container's ``start``
block), and ``rail_condition`` as ONE container input feeding both FMUs.

Steps: the container's internal step (the step it gives the embedded FMUs) is
CONTAINER_STEP = 1 ms, the scenario's step; fmpy, the master, steps the container by
MASTER_STEP = 10 ms (ten internal steps per call). The embedded FMUs split each 1 ms
into 4 ode5 sub-steps of their own (VehicleDynamics solver_step 2.5e-4 s).

fmucontainer's default ("parallel") schedule is Jacobi: both embedded FMUs step from
the values of the previous internal step; ``sequential`` is Gauss-Seidel in the listed
order (vehicle, then controller). Both are built and compared with the same
schedule written out here over fmpy FMU2Slave, and the sequential one with the
orchestrator's Gauss-Seidel run of paper2.json.

Limitations of fmucontainer 2.0 met here (the tests pin the first three down):
* its modelDescription.xml lists the exact-initial outputs v and omega_w in
  ModelStructure/InitialUnknowns; fmpy's validate_fmu reports "ModelStructure/
  InitialUnknowns does not contain the expected set of variables. Expected {...} but
  was {..., omega_w, ..., v}." (fmpy.simulate_fmu runs it anyway);
* the container's variables carry no units (the embedded FMUs' units are dropped),
  and the exposed v and omega_w show start="0", not the 10.5 and 50 the container
  applies internally from its ``start`` block;
* a state's start value cannot be exposed as a container parameter: exposing
  VehicleDynamics.v as an input fails with "Tried to use 'Port VehicleDynamics.fmu/v'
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
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

import orchestrator
from orchestrator.fmus import fmu_path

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
        "start": [[veh, "v", "10.5"], [veh, "omega_w", "50"], [ctl, "control_mode", "1"]],
    }


def fmucontainer_command() -> list[str]:
    exe = Path(sys.executable).parent / "fmucontainer"
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("fmucontainer")
    assert found, "fmucontainer (PyPI fmu-manipulation-toolbox) is not installed"
    return [found]


def build_container(folder: Path, name: str, sequential: bool) -> tuple[Path, str]:
    desc = folder / f"{Path(name).stem}.json"
    desc.write_text(json.dumps(container_description(name, sequential), indent=2))
    proc = subprocess.run(fmucontainer_command() + ["-container", desc.name, "-fmu-directory", str(folder)],
                          capture_output=True, text=True, cwd=folder)
    log = proc.stdout + proc.stderr
    fmu = folder / name
    # fmucontainer exits with 0 even when it logs CRITICAL and writes nothing
    assert proc.returncode == 0 and fmu.is_file() and "CRITICAL" not in log, log
    return fmu, log


@pytest.fixture(scope="module")
def containers(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("container")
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
def container_runs(containers) -> dict:
    runs = {}
    for k in ("parallel", "sequential"):
        runs[k] = simulate_container(containers[k])
        runs[k + "_log"] = list(FMU_LOG)
    return runs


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
    veh.set(v=10.5, omega_w=50.0)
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
    # the only validation finding is the toolbox's InitialUnknowns listing (module docstring)
    problems = validate_fmu(str(containers["parallel"]))
    assert [p for p in problems if not p.startswith("ModelStructure/InitialUnknowns")] == []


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


def test_sequential_container_agrees_with_the_orchestrator(container_runs):
    """The orchestrator's Gauss-Seidel run of paper2.json at 1 ms, at the common 10 ms points."""
    res = orchestrator.run("paper2", algorithm="gauss-seidel", step_s=CONTAINER_STEP, plots=False)
    assert res.complete, res.error
    r = container_runs["sequential"]
    d = res.data
    k = np.round(d.index.to_numpy() / MASTER_STEP)
    on_grid = np.abs(d.index.to_numpy() / MASTER_STEP - k) < 1e-6
    idx = k[on_grid].astype(int)
    assert len(idx) == len(r)
    for name, col in (("v", "vehicle.v"), ("omega_w", "vehicle.omega_w"), ("slip", "vehicle.slip"),
                      ("torque_ref", "controller.torque_ref")):
        ref = d[col].to_numpy()[on_grid]
        diff = np.max(np.abs(r[name][idx] - ref)) / np.max(np.abs(ref))
        assert diff <= TOL_SAME_SCHEDULE, f"{name}: {diff:.3g}"
