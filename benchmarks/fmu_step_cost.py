"""Cost of one Co-Simulation doStep of each FMU, in microseconds, at the
communication steps 1e-3 s and 1e-4 s, with each FMU's default solver_step.

Each FMU runs alone at an operating point of paper scenario 1 (motoring at about
3.5 m/s, contactor closed, field established). Its inputs change a little before
every step, as they do when coupled, so no FMU can skip work that depends on its
inputs. Only the fmi2DoStep call is timed (the library's function through ctypes,
without fmpy's wrapper); the cost of one empty ctypes call into the same library
(fmi2GetReal of no variables) is printed beside it: the FMU's own work is the
difference.

    python benchmarks/fmu_step_cost.py [--fmu-dir DIR] [--seconds S]

--fmu-dir: a folder with the .fmu files (e.g. a cmake build's fmus/ folder) to
compare builds; default the installed package's FMUs. Not a test: it prints a table.
"""
from __future__ import annotations

import argparse
import ctypes
import math
import shutil
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference

IF_FULL = 267.0 / 11.72  # uf/Rf (Table 1): the field established
R0 = 0.34                # wheel radius (Table 1)

#: Per FMU: parameters, and the inputs as functions of the time t (the operating point
#: plus a small ripple, so that each step sees new input values).
CASES = {
    "PowerSupply": ({}, {"u_line": lambda t: 750.0,
                         "i_load_1": lambda t: 300.0 + 5.0 * math.sin(40.0 * t),
                         "i_load_2": lambda t: 300.0 + 5.0 * math.cos(40.0 * t)}),
    "MotorGroup": ({"i_f_start": IF_FULL}, {"v_dc": lambda t: 740.0 + 2.0 * math.sin(200.0 * t),
                                            "omega_m": lambda t: 65.0 + 0.35 * 6.9 / R0 * t,
                                            "torque_ref": lambda t: 1500.0 + 10.0 * math.sin(3.0 * t)}),
    "VehicleDynamics": ({"v_start": 3.5, "omega_w_start": 3.5 / R0},
                        {"torque_1": lambda t: 1300.0 + 10.0 * math.sin(3.0 * t),
                         "torque_2": lambda t: 1300.0 + 10.0 * math.sin(3.0 * t)}),
    "SlipController": ({}, {"v_ref": lambda t: 3.5 + 0.12 * t, "v": lambda t: 3.5 + 0.12 * t,
                            "omega_w": lambda t: (3.5 + 0.12 * t) / R0 * 1.002,
                            "torque_max": lambda t: 3000.0}),
    # paper1's speed profile as a linear time table, and a line-voltage constant
    "SignalSource": ({"ch1_n": 5, "ch1_x1": 0.0, "ch1_x2": 10.0, "ch1_x3": 50.0, "ch1_x4": 145.0, "ch1_x5": 270.0,
                      "ch1_y1": 0.0, "ch1_y2": 3.5, "ch1_y3": 8.3, "ch1_y4": 8.3, "ch1_y5": 0.0,
                      "ch2_n": 1, "ch2_x1": 0.0, "ch2_y1": 750.0}, {}),
}


def installed_fmu(model: str) -> Path:
    from orchestrator.fmus import fmu_path
    return Path(fmu_path(model))


class Timed:
    """One Co-Simulation instance with the raw ctypes calls."""

    def __init__(self, path: Path, parameters: dict, inputs: dict, folder: Path):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        unzip = extract(str(path), unzipdir=str(folder))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=path.stem)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in parameters.items():
            if types[name] == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])
        self.inputs = inputs
        # the library's own functions, without fmpy's status check and logging wrapper
        dll = self.fmu.dll
        self.raw_set_real, self.raw_do_step, self.raw_get_real = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal
        self.raw_set_real.argtypes = self.raw_get_real.argtypes = [
            ctypes.c_void_p, ctypes.POINTER(fmi2ValueReference), ctypes.c_size_t, ctypes.POINTER(fmi2Real)]
        self.raw_do_step.argtypes = [ctypes.c_void_p, fmi2Real, fmi2Real, ctypes.c_int]
        for f in (self.raw_set_real, self.raw_do_step, self.raw_get_real):
            f.restype = ctypes.c_int
        self.input_vr = (fmi2ValueReference * len(inputs))(*[self.vr[n] for n in inputs])
        self.input_values = (fmi2Real * len(inputs))()
        self.set_inputs(0.0)
        self.fmu.exitInitializationMode()
        self.solver_step = self.fmu.getReal([self.vr["solver_step"]])[0]
        self.time = 0.0

    def set_inputs(self, t: float) -> None:
        for k, f in enumerate(self.inputs.values()):
            self.input_values[k] = f(t)
        if self.inputs:
            self.raw_set_real(self.fmu.component, self.input_vr, len(self.inputs), self.input_values)

    def run(self, h: float, n: int) -> float:
        """n steps of h from the instance's time; the time inside fmi2DoStep, per step [s]."""
        do_step, component = self.raw_do_step, self.fmu.component
        clock = time.perf_counter
        spent = 0.0
        t = self.time
        for _ in range(n):
            self.set_inputs(t)
            start = clock()
            status = do_step(component, t, h, fmi2True)
            spent += clock() - start
            if status != 0:
                raise RuntimeError(f"fmi2DoStep returned {status} at t={t}")
            t += h
        self.time = t
        return spent / n

    def empty_call(self, n: int) -> float:
        """The cost of one ctypes call that does nothing (fmi2GetReal of no values) [s]."""
        get, component = self.raw_get_real, self.fmu.component
        vr, values = (fmi2ValueReference * 1)(), (fmi2Real * 1)()
        clock = time.perf_counter
        spent = 0.0
        for _ in range(n):
            start = clock()
            get(component, vr, 0, values)
            spent += clock() - start
        return spent / n

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def measure(path: Path, model: str, h: float, seconds: float, repeats: int) -> tuple[float, float]:
    """(us per doStep call, the fastest of the repeats (the machine is shared: the
    others include other processes' time); us per empty call; the FMU's solver_step)."""
    parameters, inputs = CASES[model]
    folder = Path(tempfile.mkdtemp(prefix=f"cost-{model}-"))
    try:
        inst = Timed(path, parameters, inputs, folder)
        inst.run(h, 200)  # warm up (caches, first-call work)
        per_step = inst.run(h, 50)
        n = max(100, int(seconds / repeats / max(per_step, 1e-7)))
        samples = [inst.run(h, n) for _ in range(repeats)]
        empty = min(inst.empty_call(20000) for _ in range(repeats))
        solver_step = inst.solver_step
        inst.close()
        return min(samples) * 1e6, empty * 1e6, solver_step
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmu-dir", type=Path, help="folder with the .fmu files (default: the installed ones)")
    parser.add_argument("--seconds", type=float, default=1.0, help="timed seconds per FMU and step")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("us per fmi2DoStep call (an empty ctypes call into the same library costs the last column;")
    print("the FMU's own work is the difference)")
    print(f"{'FMU':16s} {'solver_step':>11s} {'h = 1e-3 s':>11s} {'h = 1e-4 s':>11s} {'empty call':>11s}")
    for model in CASES:
        path = args.fmu_dir / f"{model}.fmu" if args.fmu_dir else installed_fmu(model)
        coarse, empty_1, solver_step = measure(path, model, 1e-3, args.seconds, args.repeats)
        fine, empty_2, _ = measure(path, model, 1e-4, args.seconds, args.repeats)
        print(f"{model:16s} {solver_step:11.3g} {coarse:11.2f} {fine:11.2f} {min(empty_1, empty_2):11.2f}")


if __name__ == "__main__":
    main()
