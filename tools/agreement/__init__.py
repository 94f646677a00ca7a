"""How closely other tools reproduce our runs: the agreement figures of "Which tool ran
what" (docs/interop.md), measured in one place. The interop tests assert bounds on
them (tests/interop/, tests/fmus/test_fmu_conformance.py); tools/docs_numbers.py writes
them into docs/interop.md and tests/tooling/test_docs_numbers.py checks the page against
them. The fmucontainer figures are measured in tools/agreement/containers.py. Each
measurement is made once per process
(functools.cache), so a test session that runs the interop tests first pays nothing
more for the docs check.
"""
from __future__ import annotations

import atexit
import functools
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
RUNNER = str(Path(__file__).resolve().parent / "ssp_runners.py")
TWIN_SOURCE = Path(__file__).resolve().parent / "twins" / "vehicle_dynamics_twin.py"
#: the communication step of every comparison (the shipped scenarios' own)
STEP = 1e-3
#: what is compared with libcosim, per shipped scenario
LIBCOSIM_VARIABLES = {
    "paper2": ["vehicle.v", "vehicle.omega_w", "vehicle.slip"],
    "paper1": ["vehicle.v", "supply.v_dc", "motor_1.i_a", "motor_1.i_f"],
    "realistic1": ["vehicle.v", "supply.v_dc", "motor_1.i_a", "motor_1.i_f"],
    "realistic2": ["vehicle.v", "supply.v_dc", "motor_1.i_a", "motor_1.i_f"],
}
PAPER2_VARS = ["vehicle.v", "vehicle.omega_w", "vehicle.slip"]
#: the twin comparison's signals (relative to each signal's largest magnitude)
TWIN_VARS = ["vehicle.v", "vehicle.omega_w", "vehicle.slip"]


@functools.cache
def work_folder() -> Path:
    """A folder for this process's exports and builds, removed at exit."""
    folder = Path(tempfile.mkdtemp(prefix="interop-agreement-"))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def run_tool(tool: str, args: dict, timeout: float = 300) -> tuple[dict | None, str]:
    """Run a master of tools/agreement/ssp_runners.py in its own process: (its JSON result or None, its log)."""
    r = subprocess.run([sys.executable, RUNNER, tool, json.dumps(args)], capture_output=True, text=True,
                       timeout=timeout, cwd=str(REPO))
    logtext = r.stdout + r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        return None, logtext
    return json.loads(lines[-1]), logtext


def largest_difference(tool_result: dict, ref, names, t_from: float = 0.0) -> dict[str, float]:
    """Largest |tool - reference| per variable at the tool's sample times >= t_from."""
    t = np.array(tool_result["time"])
    keep = t >= t_from - 1e-9
    out = {}
    for n in names:
        r = np.interp(t[keep], ref.index.values, ref[n].values)
        out[n] = float(np.max(np.abs(np.array(tool_result["values"][n])[keep] - r)))
    return out


# ---- libcosim on each shipped scenario's exported SSP ------------------------------------

@dataclass(frozen=True)
class LibcosimComparison:
    ssp: Path
    result: dict | None  # ssp_runners' libcosim result, None if the run failed
    log: str
    #: the orchestrator's Jacobi run libcosim is compared with
    reference: object
    #: largest |libcosim - reference| per variable
    agreement: dict[str, float]
    #: realistic1 only: against the JSON scenario's run (track tables at the present
    #: position) rather than the package's SignalSource components
    against_json: dict[str, float] | None = None


@functools.cache
def libcosim_comparison(name: str) -> LibcosimComparison:
    """The exported package of a shipped scenario run in libcosim as it is (no initial
    values set through its API) against our Jacobi run at the same step. realistic1's
    track tables are a SignalSource component in the package, whose position input is
    one step old in a Jacobi master, so its reference is our Jacobi run of the same
    package (load_ssp(signal_sources="fmu"))."""
    from orchestrator import run
    from orchestrator.api import export_ssp
    from orchestrator.ssp import load_ssp

    ssp = export_ssp(name, work_folder() / f"{name}-libcosim.ssp")
    reference = run(name, algorithm="jacobi", step_s=STEP, plots=False).data
    names = LIBCOSIM_VARIABLES[name]
    stop = float(reference.index.values[-1])
    res, log = run_tool("libcosim", {"ssp": str(ssp), "step_s": STEP, "stop_s": stop, "observe": names,
                                     "sample_every": 5 if name == "paper2" else 20})
    if res is None:
        return LibcosimComparison(ssp, None, log, reference, {})
    against_json = None
    if name == "realistic1":
        against_json = largest_difference(res, reference, names)
        reference = run(load_ssp(ssp, signal_sources="fmu"), algorithm="jacobi", step_s=STEP, plots=False).data
    return LibcosimComparison(ssp, res, log, reference, largest_difference(res, reference, names), against_json)


# ---- ecos on each shipped scenario's exported SSP ------------------------------------------

@dataclass(frozen=True)
class EcosComparison:
    ssp: Path
    result: dict | None  # ssp_runners' ecos result, None if the run failed
    log: str
    reference: object    # the orchestrator's Jacobi run ecos is compared with
    agreement: dict[str, float]  # largest |ecos - reference| per variable


@functools.cache
def ecos_comparison(name: str) -> EcosComparison:
    """The exported package of a shipped scenario run in ecos (ecospy) as it is, with
    the package's one parameter set named in init, against our Jacobi run at the same
    step (ecos's fixed-step algorithm steps every instance from the previous
    communication point's values: a Jacobi scheme). realistic1's reference is our
    Jacobi run of the same package, as for libcosim (libcosim_comparison)."""
    from orchestrator import run
    from orchestrator.api import export_ssp
    from orchestrator.ssp import PARAMETER_SET, load_ssp

    ssp = export_ssp(name, work_folder() / f"{name}-ecos.ssp")
    names = LIBCOSIM_VARIABLES[name]
    if name == "realistic1":
        reference = run(load_ssp(ssp, signal_sources="fmu"), algorithm="jacobi", step_s=STEP, plots=False).data
    else:
        reference = run(name, algorithm="jacobi", step_s=STEP, plots=False).data
    stop = float(reference.index.values[-1])
    res, log = run_tool("ecos", {"ssp": str(ssp), "step_s": STEP, "stop_s": stop, "observe": names,
                                 "parameter_set": PARAMETER_SET, "sample_every": 5 if name == "paper2" else 20})
    if res is None:
        return EcosComparison(ssp, None, log, reference, {})
    return EcosComparison(ssp, res, log, reference, largest_difference(res, reference, names))


# ---- fmpy's simulate_ssp on paper2 -----------------------------------------------------

@dataclass(frozen=True)
class FmpySspComparison:
    result: dict | None
    log: str
    whole: dict[str, float]  # largest |fmpy - our Jacobi run| over the 30 s
    late: dict[str, float]   # the same from 1 s on (after the start transient)


@functools.cache
def fmpy_ssp_comparison() -> FmpySspComparison:
    """paper2's package in fmpy.ssp.simulate_ssp, given the SSD's bindings as its
    parameter_set, against our Jacobi run at the same step."""
    from orchestrator import run
    from orchestrator.api import export_ssp

    ssp = export_ssp("paper2", work_folder() / "paper2-fmpy.ssp")
    reference = run("paper2", algorithm="jacobi", step_s=STEP, plots=False).data
    res, log = run_tool("fmpy", {"ssp": str(ssp), "step_s": STEP, "stop_s": 30.0, "observe": PAPER2_VARS,
                                 "sample_every": 5, "bindings": True, "repo": str(REPO)})
    if res is None:
        return FmpySspComparison(None, log, {}, {})
    return FmpySspComparison(res, log, largest_difference(res, reference, PAPER2_VARS),
                             largest_difference(res, reference, PAPER2_VARS, t_from=1.0))


# ---- the pythonfmu twin of VehicleDynamics in paper2 ---------------------------------------

@functools.cache
def build_twin() -> tuple[Path | None, str]:
    """The twin built with ``pythonfmu build``: (the .fmu or None, the build's output)."""
    dest = work_folder() / "twin"
    dest.mkdir()
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(TWIN_SOURCE), "-d", str(dest)],
                          capture_output=True, text=True, cwd=dest)
    fmu = dest / "VehicleDynamics.fmu"
    ok = proc.returncode == 0 and fmu.is_file()
    return (fmu if ok else None), proc.stdout + proc.stderr


ORIGINAL_LINE = '"fmu": "VehicleDynamics",'
SWAPPED_LINE = '"fmu": "vendor/VehicleDynamics.fmu",'


@dataclass(frozen=True)
class TwinComparison:
    scenario: Path   # paper2.json with the vehicle's one line changed
    original: str    # paper2.json's text
    ref: object      # orchestrator Result of paper2 as shipped
    twin: object     # ... and with the twin
    #: max |twin - C| / max |C| per signal over the 30 s
    agreement: dict[str, float]


@functools.cache
def twin_comparison(twin_fmu: Path) -> TwinComparison:
    """Paper scenario 2 as shipped, and the same file with the vehicle's ``fmu`` line
    pointing at the twin."""
    import orchestrator
    from orchestrator.scenario import SCENARIO_DIR

    work = Path(tempfile.mkdtemp(prefix="paper2_swap-", dir=work_folder()))
    (work / "vendor").mkdir()
    (work / "vendor" / "VehicleDynamics.fmu").write_bytes(twin_fmu.read_bytes())
    original = (SCENARIO_DIR / "paper2.json").read_text()
    path = work / "paper2_vendor.json"
    path.write_text(original.replace(ORIGINAL_LINE, SWAPPED_LINE))
    ref = orchestrator.run("paper2", plots=False)
    twin = orchestrator.run(path, plots=False)
    agreement = {}
    if ref.complete and twin.complete and len(ref.data) == len(twin.data):
        for col in TWIN_VARS:
            r, t = ref.data[col].to_numpy(), twin.data[col].to_numpy()
            agreement[col] = float(np.max(np.abs(t - r)) / np.max(np.abs(r)))
    return TwinComparison(path, original, ref, twin, agreement)


# ---- each FMU alone in fmpy: Co-Simulation (ode5) against Model Exchange (CVode) -------------

@functools.cache
def cs_me_runs(model_identifier: str):
    """The FMU's exercise (tools/agreement/exercises.py) in fmpy: (Co-Simulation run, Model
    Exchange run with CVode at relative tolerance 1e-7)."""
    from fmpy import read_model_description, simulate_fmu
    from tools.agreement.exercises import EXERCISES, input_signal
    from orchestrator.fmus import fmu_path

    path = str(fmu_path(model_identifier))
    ex = EXERCISES[model_identifier]
    md = read_model_description(path)
    kw = dict(stop_time=ex.stop_time, output_interval=ex.step, start_values=ex.start_values,
              input=input_signal(ex, md), output=list(ex.outputs))
    cs = simulate_fmu(path, fmi_type="CoSimulation", step_size=ex.step, **kw)
    me = simulate_fmu(path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-7, **kw)
    return cs, me


#: an output counts as moving when its range is at least this share of its largest
#: magnitude; outputs that move less (round-off) are compared against their equations
#: in tests/fmus/test_fmu_conformance.py instead
MIN_EXCURSION = 1e-3


@functools.cache
def cs_me_agreement(model_identifier: str) -> dict[str, float]:
    """max |CS - ME| over the output's range (max - min of the CS run) per output of
    the FMU's exercise that moves (MIN_EXCURSION); the others are left out."""
    from tools.agreement.exercises import EXERCISES

    cs, me = cs_me_runs(model_identifier)
    out = {}
    for name in EXERCISES[model_identifier].outputs:
        a = cs[name]
        b = np.interp(cs["time"], me["time"], me[name])
        if np.ptp(a) >= MIN_EXCURSION * np.max(np.abs(a)):
            out[name] = float(np.max(np.abs(a - b)) / np.ptp(a))
    return out
