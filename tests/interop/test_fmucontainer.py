"""fmucontainer (fmu_manipulation_toolbox, PyPI) runs of our FMUs in one container FMU:
paper scenario 2's vehicle and controller, and all four contract FMUs of paper scenario 1;
how they are built and what fmucontainer 2.0 cannot do is in tools/agreement/containers.py."""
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

from tools.agreement.containers import (
    CONTAINER_STEP,
    MASTER_STEP,
    STOP,
    SIGNALS,
    rail_at,
    FMU_LOG,
    live_callbacks,
    container_description,
    fmucontainer_command,
    build_container,
    paper2_containers,
    simulate_container,
    paper2_container_runs,
    Slave,
    run_separately,
    sequential_container_against_the_orchestrator,
    PAPER1,
    P1_STOP,
    P1_STEP,
    P1_OUTPUTS,
    p1_instance,
    p1_split,
    p1_start_text,
    p1_input_name,
    p1_description,
    p1_signal_value,
    p1_inputs,
    paper1_containers,
    p1_on_orchestrator_grid,
    paper1_container_against_the_orchestrator,
)


#: Table 1: Burckhardt (alpha1, alpha2, alpha3) per rail condition (Eq 12)
TABLE1 = {0: (0.4048, 2.0148, 0.0751), 1: (0.1417, 2.0148, 0.0263), 2: (0.0405, 2.0147, 0.0075)}


WINDOWS = {0: (0.0, 10.0), 1: (10.0, 20.0), 2: (20.0, 30.0)}


#: slip within this fraction of lambda* over the last 2 s of each 10 s window
TOL_SLIP = 0.01


#: mu within this fraction of mu* over the same 2 s (the curve is flat at its top)
TOL_MU = 1e-3


#: container vs the same schedule over the separate FMUs, relative to max |signal|
TOL_SAME_SCHEDULE = 1e-9


def lambda_star(a1, a2, a3):
    """Eq 20: ln(a1*a2/a3)/a2."""
    return math.log(a1 * a2 / a3) / a2


def mu_eq12(lam, a1, a2, a3):
    """Eq 12 for lambda >= 0."""
    return a1 * (1.0 - math.exp(-a2 * lam)) - a3 * lam


#: container at 1 ms vs the orchestrator at 1 ms, same schedule: relative to max |signal|
#: (measured: below 1e-14, round-off)
TOL_P1_SAME_SCHEDULE = 1e-9


#: container driven at 10 ms (v_ref held for 10 internal steps) vs the orchestrator at 1 ms,
#: relative to max |signal| (measured: v 4.2e-4, v_dc 1.3e-4, i_a 9.5e-3, i_f 0 while the
#: excitation source is saturated, i.e. before field weakening begins)
TOL_P1_HELD_INPUT = {"vehicle.v": 1e-3, "supply.v_dc": 1e-3, "motor_1.i_a": 2e-2, "motor_1.i_f": 1e-9}


#: uf/Rf (Table 1): full field, the excitation source saturated at uf
IF_FULL = 267.0 / 11.72


@pytest.fixture(scope="module")
def containers() -> dict:
    return paper2_containers()


@pytest.fixture(scope="module")
def container_runs() -> dict:
    return paper2_container_runs()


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


def test_sequential_container_agrees_with_the_orchestrator(container_runs):
    """The orchestrator's Gauss-Seidel run of paper2.json at 1 ms, at the common 10 ms points."""
    for name, diff in sequential_container_against_the_orchestrator().items():
        assert diff <= TOL_SAME_SCHEDULE, f"{name}: {diff:.3g}"


@pytest.fixture(scope="module")
def paper1() -> dict:
    return paper1_containers()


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
    # fmucontainer logs each input left unconnected as an ERROR; PowerSupply's network
    # inputs are optional by the interface contract (paper1 leaves them at their start values)
    optional = ("Input 'Port supply.fmu/r_source' is not connected", "Input 'Port supply.fmu/i_line_min' is not connected")
    errors = [line for line in log.splitlines() if "ERROR" in line and not line.rstrip().endswith(optional)]
    assert "unique" not in log and not errors, errors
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
