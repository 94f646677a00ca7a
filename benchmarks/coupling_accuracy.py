"""Accuracy against cost of the coupling methods (not a timed test).

Each scenario runs once as the reference, Gauss-Seidel at 1e-5 s with inputs held,
then with every method over a range of communication steps (or tolerances, for step
control). For each run: the largest deviation of v_dc, i_a and the vehicle speed from
the reference over the recorded rows, the wall time and the FMU steps per component.
Prints a Markdown table and draws the Pareto plot (deviation of i_a against wall time).

    PYTHONPATH=. python benchmarks/coupling_accuracy.py                    # paper1, realistic1, first 2 s
    PYTHONPATH=. python benchmarks/coupling_accuracy.py --stop 10 --png docs/images/coupling_accuracy.png
"""
from __future__ import annotations

import argparse
import logging

import numpy as np

from orchestrator import run
from orchestrator.scenario import read_json, resolve_scenario_path

COLUMNS = {"supply.v_dc": "v_dc [V]", "motor_1.i_a": "i_a [A]", "vehicle.v": "v [m/s]"}
BONDS = [["supply.v_dc", "motor_1.i_dc"], ["supply.v_dc", "motor_2.i_dc"],
         ["motor_1.torque", "vehicle.omega_m"], ["motor_2.torque", "vehicle.omega_m"]]
FIXED_STEPS = (5e-3, 2e-3, 1e-3, 5e-4)
#: label -> algorithm options of a fixed-step method
FIXED_METHODS = {
    "Jacobi": {"method": "jacobi"},
    "Gauss-Seidel": {"method": "gauss-seidel"},
    "Jacobi + extrapolation": {"method": "jacobi", "extrapolation": "linear"},
    "Gauss-Seidel + extrapolation": {"method": "gauss-seidel", "extrapolation": "linear"},
    "Gauss-Seidel iterative": {"method": "gauss-seidel-iterative"},
}
#: label -> (step control options without tolerance, tolerances)
CONTROLLED = {
    "step control, error": ({"method": "error"}, (3e-2, 1e-2, 3e-3)),
    "step control, energy": ({"method": "energy", "bonds": BONDS}, (0.1, 0.03, 0.01)),
}


def document(scenario: str, stop_s: float, step_s: float, options: dict) -> dict:
    doc = read_json(resolve_scenario_path(scenario))
    doc["stop_time_s"] = stop_s
    doc["algorithm"] = {**doc.get("algorithm", {}), "step_s": step_s, **options}
    doc["recording"] = {**doc.get("recording", {}), "interval_s": max(1, round(0.02 / step_s)) * step_s}
    return doc


def on_grid(data):
    return data.set_axis(np.round(data.index.values, 9), axis=0)


def measure(scenario: str, stop_s: float, step_s: float, options: dict, reference) -> dict:
    # every method on the Python engine, so that the wall times compare the methods, not the
    # engines (the plain methods would otherwise run on the native engine, the others cannot)
    result = run(document(scenario, stop_s, step_s, options), plots=False, engine="python")
    data = on_grid(result.data)
    rows = data.index.intersection(reference.index)
    s = result.summary
    control = (s.get("coupling") or {}).get("step_control")
    return {"complete": result.complete, "wall_s": s["wall_time_s"],
            "fmu_steps": control["fmu_steps_per_component"] if control else s["macro_steps"],
            **{c: float(np.max(np.abs(data.loc[rows, c] - reference.loc[rows, c]))) for c in COLUMNS}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=["paper1", "realistic1"])
    parser.add_argument("--stop", type=float, default=2.0, help="simulated seconds from the start")
    parser.add_argument("--png", help="write the Pareto plot here")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    rows = []
    for scenario in args.scenarios:
        reference_run = run(document(scenario, args.stop, 1e-5, {"method": "gauss-seidel"}), plots=False)
        reference = on_grid(reference_run.data)
        print(f"{scenario}: reference Gauss-Seidel 1e-5 s, {reference_run.summary['wall_time_s']:.1f} s wall")
        for label, options in FIXED_METHODS.items():
            for step in FIXED_STEPS:
                rows.append({"scenario": scenario, "method": label, "setting": f"{step:g} s",
                             **measure(scenario, args.stop, step, options, reference)})
        for label, (options, tolerances) in CONTROLLED.items():
            for tolerance in tolerances:
                control = {**options, "tolerance": tolerance, "max_step_s": 0.02}
                rows.append({"scenario": scenario, "method": label, "setting": f"tol {tolerance:g}",
                             **measure(scenario, args.stop, 1e-3, {"method": "gauss-seidel", "step_control": control},
                                       reference)})
    print("| scenario | method | step / tolerance | wall [s] | FMU steps | " + " | ".join(COLUMNS.values()) + " |")
    print("|---|---|---|---|---|" + "---|" * len(COLUMNS))
    for r in rows:
        print(f"| {r['scenario']} | {r['method']} | {r['setting']} | {r['wall_s']:.2f} | {r['fmu_steps']} | "
              + " | ".join(f"{r[c]:.3g}" for c in COLUMNS) + (" |" if r["complete"] else " (incomplete) |"))
    if args.png:
        from matplotlib.figure import Figure
        figure = Figure(figsize=(10, 4.5))
        for i, scenario in enumerate(args.scenarios):
            axes = figure.add_subplot(1, len(args.scenarios), i + 1)
            for label in [*FIXED_METHODS, *CONTROLLED]:
                mine = [r for r in rows if r["scenario"] == scenario and r["method"] == label and r["complete"]]
                axes.loglog([r["wall_s"] for r in mine], [max(r["motor_1.i_a"], 1e-6) for r in mine], "o-", label=label)
            axes.set_xlabel("wall time [s]")
            axes.set_ylabel("largest deviation of i_a from 1e-5 s [A]")
            axes.set_title(f"{scenario}, first {args.stop:g} s")
            axes.grid(True, which="both", alpha=0.3)
        figure.axes[0].legend(fontsize=7)
        figure.tight_layout()
        figure.savefig(args.png, dpi=110)
        print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
