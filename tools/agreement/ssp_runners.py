"""Run an exported .ssp in other masters, each in its own process (a crash of a C
library cannot take pytest down). Used by tests/interop/test_ssp.py:

    python tools/agreement/ssp_runners.py libcosim '{"ssp": ..., "step_s": ..., "stop_s": ...,
        "sample_every": N, "observe": ["vehicle.v", ...]}'
    python tools/agreement/ssp_runners.py fmpy '{"ssp": ..., "step_s": ..., "stop_s": ..., "bindings": true}'

Prints one JSON line on stdout: {"time": [...], "values": {"vehicle.v": [...]}, ...};
libcosim's log goes to stderr.
"""
from __future__ import annotations

import json
import sys
import time


def run_libcosim(a: dict) -> dict:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ns = 1_000_000_000
    step_ns = int(round(a["step_s"] * ns))
    wall0 = time.perf_counter()
    ex = CosimExecution.from_ssp_file(a["ssp"], step_size=step_ns)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {name: {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(i)}
            for name, i in index.items()}
    # the package as it is: no initial values set through libcosim's API
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    observe = [o.split(".", 1) for o in a["observe"]]
    n_steps = int(round(a["stop_s"] / a["step_s"]))
    every = a.get("sample_every", 1)
    times, values = [], {o: [] for o in a["observe"]}
    done = 0
    ok = True
    while done < n_steps and ok:
        k = min(every, n_steps - done)
        ok = bool(ex.step(k))
        done += k
        times.append(done * a["step_s"])
        for (comp, var), key in zip(observe, a["observe"]):
            ref, typ = refs[comp][var]
            if typ == 0:
                values[key].append(obs.last_real_values(index[comp], [ref])[0])
            else:
                values[key].append(obs.last_integer_values(index[comp], [ref])[0])
    return {"ok": ok, "steps": done, "time": times, "values": values, "wall_s": time.perf_counter() - wall0}


def run_fmpy(a: dict) -> dict:
    from fmpy.ssp.simulation import simulate_ssp

    kw = {}
    if a.get("bindings"):
        sys.path.insert(0, a["repo"])
        from orchestrator.ssp import parameter_set_for_fmpy
        kw["parameter_set"] = parameter_set_for_fmpy(a["ssp"])
    wall0 = time.perf_counter()
    r = simulate_ssp(a["ssp"], start_time=0.0, stop_time=a["stop_s"], step_size=a["step_s"], **kw)
    every = a.get("sample_every", 1)
    rows = r[every - 1::every]
    # fmpy records each row at the start time of the step it has just made
    return {"ok": True, "time": [float(t) + a["step_s"] for t in rows["time"]],
            "values": {o: [float(x) for x in rows[o]] for o in a["observe"]},
            "wall_s": time.perf_counter() - wall0}


if __name__ == "__main__":
    tool, args = sys.argv[1], json.loads(sys.argv[2])
    out = {"libcosim": run_libcosim, "fmpy": run_fmpy}[tool](args)
    print(json.dumps(out))
