"""Cost of the TractionNetwork FMU's network solve, against a plain dense numpy Newton.

1. One evaluation: a 20 km double-track line, 11 substations (every 2 km, 790 V, 0.033
   Ohm), 64 trains, current mode and power mode. Each evaluation sets every train's
   position and load (one fmi2SetReal) and reads one output (fmi2GetReal, which solves).
   The same two calls with unchanged values hit the FMU's input cache and solve nothing:
   that is the call overhead, printed beside; the evaluation is the difference.
2. A quasi-static day in power mode: 86 400 Co-Simulation steps of 1 s, 30 trains whose
   positions and powers change every step, a quarter of them regenerating at any time;
   the process CPU time of the whole loop (ctypes calls included) and whether every step
   converged (the FMU's `converged` output, read each step).
3. The baseline: one hour (3 600 steps) of the same day with a dense numpy nodal Newton
   (diode states by the same rule), the method of a first implementation.

    python benchmarks/network_eval.py [--fmu-dir DIR] [--hours-baseline H]

Not a test: it prints the numbers.
"""
from __future__ import annotations

import argparse
import ctypes
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Boolean, fmi2Real, fmi2ValueReference

LINE = 20000.0
SUBSTATIONS = [2000.0 * k for k in range(11)]
E, R_S, R_C, R_R = 790.0, 0.033, 0.131, 0.018


class Net:
    """The FMU through its raw FMI functions (no per-call conversions)."""

    def __init__(self, fmu_dir: Path | None, params: dict):
        path = (fmu_dir or _default_dir()) / "TractionNetwork.fmu"
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="net-bench-"))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier="TractionNetwork", instanceName="bench")
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        for name, value in params.items():
            v = self.vars[name]
            if v.type == "Real":
                self.s.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.s.setInteger([v.valueReference], [int(value)])
            else:
                self.s.setBoolean([v.valueReference], [bool(value)])
        self.s.exitInitializationMode()
        self.dll = self.s.dll
        self.c = self.s.component

    def vrs(self, names):
        return (fmi2ValueReference * len(names))(*[self.vars[n].valueReference for n in names])

    def close(self):
        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def _default_dir() -> Path:
    from orchestrator.fmus import fmu_dir
    return fmu_dir()


def line_params(n_trains: int, mode: int, n_tracks: int = 2) -> dict:
    p = {"line_length": LINE, "n_tracks": n_tracks, "r_contact": R_C, "r_rail": R_R,
         "n_substations": len(SUBSTATIONS), "n_trains": n_trains, "train_mode": mode}
    for k, x in enumerate(SUBSTATIONS, start=1):
        p[f"substation_{k}_position"] = x
        p[f"substation_{k}_voltage"] = E
        p[f"substation_{k}_resistance"] = R_S
    for i in range(1, n_trains + 1):
        p[f"track_{i}"] = 1 + (i % n_tracks)
    return p


def time_one_evaluation(fmu_dir, mode: int, n_tracks: int, n: int = 20000) -> tuple[float, float]:
    """(CPU us per evaluation with new inputs, CPU us of the same calls hitting the cache)."""
    nt = 64
    net = Net(fmu_dir, line_params(nt, mode, n_tracks))
    load = "i" if mode == 0 else "p"
    names = [f"x_{i}" for i in range(1, nt + 1)] + [f"{load}_{i}" for i in range(1, nt + 1)]
    vr_in, vr_out = net.vrs(names), net.vrs(["u_1"])
    rng = np.random.default_rng(1)
    x = np.sort(rng.uniform(0, LINE, nt))
    amp = 400.0 if mode == 0 else 0.4e6
    base = rng.uniform(-0.3, 1.0, nt) * amp
    rows = []
    for k in range(n):  # trains move a little and change load every evaluation
        rows.append(np.concatenate([np.clip(x + 0.5 * k * 1e-2, 0, LINE), base * (1 + 0.01 * np.sin(k + np.arange(nt)))]))
    values = [(fmi2Real * (2 * nt))(*r) for r in rows]
    out = (fmi2Real * 1)()
    set_real, get_real = net.dll.fmi2SetReal, net.dll.fmi2GetReal
    c = net.c
    t0 = time.process_time()
    for v in values:
        set_real(c, vr_in, 2 * nt, v)
        get_real(c, vr_out, 1, out)
    changed = (time.process_time() - t0) / n
    same = values[-1]
    t0 = time.process_time()
    for _ in range(n):
        set_real(c, vr_in, 2 * nt, same)
        get_real(c, vr_out, 1, out)
    cached = (time.process_time() - t0) / n
    net.close()
    return changed * 1e6, cached * 1e6


def day_profile(n_steps: int, nt: int = 30, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] and powers [W] of nt trains over n_steps seconds: each shuttles along
    the line at 12 m/s; a quarter of them (changing every 60 s) regenerate 0.3-0.8 MW, the
    others draw 0.2-1.2 MW."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps, dtype=float)[:, None]
    phase = rng.uniform(0, 2 * LINE, nt)[None, :]
    s = (12.0 * t + phase) % (2 * LINE)
    x = np.where(s < LINE, s, 2 * LINE - s)
    minute = (np.arange(n_steps) // 60)[:, None]
    regen = ((np.arange(nt)[None, :] + minute) % 4) == 0
    mag = rng.uniform(0.2e6, 1.2e6, (1, nt)) * (1 + 0.2 * np.sin(t / 37.0 + phase / 1e3))
    p = np.where(regen, -np.clip(mag, 0.3e6, 0.8e6), mag)
    return x, p


def run_day(fmu_dir, n_steps: int = 86400) -> tuple[float, int, int]:
    """(CPU seconds, steps converged, largest solver_iterations)."""
    nt = 30
    x, p = day_profile(n_steps, nt)
    net = Net(fmu_dir, line_params(nt, 1))
    vr_in = net.vrs([f"x_{i}" for i in range(1, nt + 1)] + [f"p_{i}" for i in range(1, nt + 1)])
    vr_conv, vr_iter = net.vrs(["converged"]), net.vrs(["solver_iterations"])
    rows = np.ascontiguousarray(np.hstack([x, p]))
    buf = (fmi2Real * (2 * nt))()
    conv, iters = (fmi2Boolean * 1)(), (ctypes.c_int * 1)()
    set_real, do_step, get_bool, get_int = net.dll.fmi2SetReal, net.dll.fmi2DoStep, net.dll.fmi2GetBoolean, net.dll.fmi2GetInteger
    c = net.c
    ok, worst = 0, 0
    t0 = time.process_time()
    for k in range(n_steps):
        ctypes.memmove(buf, rows[k].ctypes.data, 16 * nt)
        set_real(c, vr_in, 2 * nt, buf)
        if do_step(c, fmi2Real(float(k)), fmi2Real(1.0), 1) != 0:
            break
        get_bool(c, vr_conv, 1, conv)
        get_int(c, vr_iter, 1, iters)
        ok += conv[0] == 1
        worst = max(worst, iters[0])
    cpu = time.process_time() - t0
    net.close()
    return cpu, ok, worst


# ---- the baseline: dense nodal Newton in numpy -------------------------------------

def dense_newton(xs_tr, ps, tracks, u_limit=650.0, u_min1=500.0, u_max1=900.0, band=0.01):
    """Power-mode load flow by dense Newton: every position a rail node and a contact node
    per track (busbar at substations), diode substations by the flip rule, the same train
    laws; returns (pantograph voltages, Newton iterations)."""
    pos = sorted(set(SUBSTATIONS) | set(xs_tr.tolist()))
    idx, n = {}, 0
    for x in pos:
        idx["r", x] = n
        n += 1
        if x in SUBSTATIONS:
            idx["c", 1, x] = idx["c", 2, x] = n
            n += 1
        else:
            idx["c", 1, x], idx["c", 2, x] = n, n + 1
            n += 2
    G = np.zeros((n, n))

    def br(a, b, g, M):
        M[a, a] += g
        M[b, b] += g
        M[a, b] -= g
        M[b, a] -= g

    for x0, x1 in zip(pos, pos[1:]):
        d = (x1 - x0) / 1000
        br(idx["r", x0], idx["r", x1], 1 / (R_R * d), G)
        for t in (1, 2):
            br(idx["c", t, x0], idx["c", t, x1], 1 / (R_C * d), G)
    G[0, 0] += 1.0
    sub_ports = [(idx["c", 1, x], idx["r", x]) for x in SUBSTATIONS]
    tr_ports = [(idx["c", int(t), x], idx["r", x]) for x, t in zip(xs_tr.tolist(), tracks)]
    u_tr = np.full(len(ps), E)
    u_sub = np.zeros(len(SUBSTATIONS))
    v_prev = None
    for it in range(1, 200):
        J, s = G.copy(), np.zeros(n)
        for (c, r), u in zip(sub_ports, u_sub):
            if u < E:
                br(c, r, 1 / R_S, J)
                s[c] += E / R_S
                s[r] -= E / R_S
        for (c, r), u, P in zip(tr_ports, u_tr, ps):
            if P >= 0:
                if u >= u_limit:
                    i, g = P / u, -P / u ** 2
                elif u > u_min1:
                    k = P / (u_limit - u_min1)
                    i, g = k * (1 - u_min1 / u), k * u_min1 / u ** 2
                else:
                    i, g = 0.0, 1e-6
            elif u < u_max1:
                i, g = P / u, -P / u ** 2
            else:
                sc = (u - u_max1) / band
                i, g = P * (1 - sc) / u, P * (-1 / (band * u) - (1 - sc) / u ** 2)
            br(c, r, g, J)
            s[c] -= i - g * u
            s[r] += i - g * u
        v = np.linalg.solve(J, s)
        new_tr = np.array([v[c] - v[r] for c, r in tr_ports])
        # a step across a kink of a train's law stops just past it (without this, plain
        # Newton cycles around u_limit and u_max1 in most steps of this day)
        t_step = 1.0
        for u0, u1, P in zip(u_tr, new_tr, ps):
            for kink in (u_min1, u_limit if P >= 0 else u_max1):
                target = kink * (1 + (1e-9 if u1 > u0 else -1e-9))
                if (u0 - kink) * (u1 - kink) < 0 and abs(target - u0) < abs(u1 - u0):
                    t_step = min(t_step, (target - u0) / (u1 - u0))
        if it > 1 and t_step < 1.0:
            v = v_prev + t_step * (v - v_prev)
            new_tr = np.array([v[c] - v[r] for c, r in tr_ports])
        v_prev = v
        new_sub = np.array([v[c] - v[r] for c, r in sub_ports])
        flips = np.any((u_sub < E) != (new_sub < E))
        done = not flips and t_step == 1.0 and np.max(np.abs(new_tr - u_tr)) < 1e-6
        u_tr, u_sub = new_tr, new_sub
        if done:
            return u_tr, it
    return u_tr, -1


def run_baseline(n_steps: int) -> tuple[float, int]:
    nt = 30
    x, p = day_profile(n_steps, nt)
    tracks = [1 + (i % 2) for i in range(1, nt + 1)]
    ok = 0
    t0 = time.process_time()
    for k in range(n_steps):
        _, it = dense_newton(x[k], p[k], tracks)
        ok += it > 0
    return time.process_time() - t0, ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu-dir", type=Path, default=None)
    ap.add_argument("--hours-baseline", type=float, default=1.0)
    ap.add_argument("--day-steps", type=int, default=86400)
    args = ap.parse_args()
    for n_tracks, mode in ((1, 0), (1, 1), (2, 0), (2, 1)):
        label = ("current", "power")[mode]
        changed, cached = time_one_evaluation(args.fmu_dir, mode, n_tracks)
        print(f"one evaluation, 20 km, {n_tracks} track(s), 11 substations, 64 trains, {label} mode: "
              f"{changed - cached:.2f} us (calls with a solve {changed:.2f} us, the same calls cached {cached:.2f} us)")
    cpu, ok, worst = run_day(args.fmu_dir, args.day_steps)
    print(f"quasi-static day, power mode, 2 tracks, {args.day_steps} steps of 1 s, 30 trains: {cpu:.2f} s CPU, "
          f"{ok}/{args.day_steps} steps converged, at most {worst} solves in one evaluation")
    steps = int(args.hours_baseline * 3600)
    cpu_b, ok_b = run_baseline(steps)
    print(f"dense numpy Newton baseline, {steps} steps: {cpu_b:.2f} s CPU ({ok_b}/{steps} converged); "
          f"the FMU's CPU for the same steps: {cpu * steps / args.day_steps:.2f} s")


if __name__ == "__main__":
    main()
