"""Run an exported .ssp in other masters, each in its own process (a crash of a C
library cannot take pytest down). Used by tests/interop/test_ssp.py:

    python tools/agreement/ssp_runners.py libcosim '{"ssp": ..., "step_s": ..., "stop_s": ...,
        "sample_every": N, "observe": ["vehicle.v", ...]}'
    python tools/agreement/ssp_runners.py fmpy '{"ssp": ..., "step_s": ..., "stop_s": ..., "bindings": true}'
    python tools/agreement/ssp_runners.py ecos '{"ssp": ..., "step_s": ..., "stop_s": ..., "parameter_set": NAME,
        "sample_every": N, "observe": [...]}'
    python tools/agreement/ssp_runners.py ecos-fmu '{"fmu": ..., "step_s": ..., "steps": N, "observe": [...]}'

Prints one JSON line on stdout: {"time": [...], "values": {"vehicle.v": [...]}, ...};
libcosim's log goes to stderr.
"""
from __future__ import annotations

import ctypes
import importlib.metadata
import json
import os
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


def tbb_library():
    """oneTBB's libtbb.so.12, which ecos's libraries and program need. The ``tbb`` wheel
    installs it outside site-packages (into the environment's ``lib/``, a data file of
    the wheel) where the dynamic loader does not look; it is found through the wheel's
    own file list."""
    try:
        dist = importlib.metadata.distribution("tbb")
    except importlib.metadata.PackageNotFoundError:
        raise RuntimeError("ecospy needs the 'tbb' wheel (pip install tbb)") from None
    lib = next((f for f in dist.files or [] if f.name == "libtbb.so.12"), None)
    if lib is None:
        raise RuntimeError(f"the tbb {dist.version} wheel has no libtbb.so.12")
    return dist.locate_file(lib).resolve()


def load_ecospy():
    """Import ecospy, its libecosc.so's dependency libtbb.so.12 loaded first with
    RTLD_GLOBAL, so the loader resolves it to that library (LD_LIBRARY_PATH would do
    only for a process started after setting it)."""
    ctypes.CDLL(str(tbb_library()), mode=ctypes.RTLD_GLOBAL)
    import ecospy
    return ecospy


def ecos_program() -> list[str]:
    """The command that starts ecos's own program (``ecos simulate ...``), shipped in
    ecospy's ``binaries/``; run with libtbb.so.12's folder in LD_LIBRARY_PATH. The
    wheel installs it without its execute bit, so then it is started through its ELF
    interpreter (the dynamic loader runs a program given as its argument)."""
    import importlib.util
    import struct

    spec = importlib.util.find_spec("ecospy")  # found, not imported: that needs libtbb
    program = os.path.join(spec.submodule_search_locations[0], "binaries", "ecos")
    if os.access(program, os.X_OK):
        return [program]
    with open(program, "rb") as f:
        elf = f.read(1 << 16)
    # ELF64 little-endian: program headers at e_phoff, PT_INTERP (3) names the loader
    phoff, = struct.unpack_from("<Q", elf, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", elf, 0x36)
    for i in range(phnum):
        p_type, = struct.unpack_from("<I", elf, phoff + i * phentsize)
        if p_type == 3:
            offset, = struct.unpack_from("<Q", elf, phoff + i * phentsize + 8)
            size, = struct.unpack_from("<Q", elf, phoff + i * phentsize + 32)
            return [elf[offset:offset + size].rstrip(b"\0").decode(), program]
    raise RuntimeError(f"{program} is not executable and names no ELF interpreter")


def _ecos_value(sim, identifier: str) -> float:
    comp, var = identifier.split(".", 1)
    key = f"{comp}::{var}"  # ecos's variable identifier
    try:
        return sim.get_real(key)
    except Exception:
        return float(sim.get_integer(key))


def run_ecos(a: dict) -> dict:
    """The package as it is, in ecos's fixed-step master; the one named parameter set
    applied (ecos applies only the set named in init)."""
    ecospy = load_ecospy()
    ecospy.EcosLib.set_log_level("warn")
    wall0 = time.perf_counter()
    n_steps = int(round(a["stop_s"] / a["step_s"]))
    every = a.get("sample_every", 1)
    times, values = [], {o: [] for o in a["observe"]}
    with ecospy.EcosSimulation(ssp_path=a["ssp"], step_size=a["step_s"]) as sim:
        sim.init(parameter_set=a.get("parameter_set"))
        start = {o: _ecos_value(sim, o) for o in a["observe"]}
        done = 0
        while done < n_steps:
            k = min(every, n_steps - done)
            sim.step(k)
            done += k
            times.append(done * a["step_s"])
            for o in a["observe"]:
                values[o].append(_ecos_value(sim, o))
        t_end = sim.get_time()
        sim.terminate()
    return {"ok": True, "steps": done, "time": times, "values": values, "start": start, "ecos_time": t_end,
            "wall_s": time.perf_counter() - wall0}


def run_ecos_fmu(a: dict) -> dict:
    """One FMU alone in ecos, printing a marker line when each phase has ended (the
    model added: ecos has read its model description; the simulation made: its
    instance exists; initialized); C's stdout buffer is flushed before each marker,
    so the FMI loader's messages fall in the phase that printed them."""
    ecospy = load_ecospy()
    libc = ctypes.CDLL(None)

    def mark(text: str) -> None:
        sys.stdout.flush()
        libc.fflush(None)
        os.write(1, f"--- {text}\n".encode())

    values = {}
    with ecospy.EcosSimulationStructure() as ss:
        ss.add_model("fmu", a["fmu"])
        mark("model added")
        with ecospy.EcosSimulation(structure=ss, step_size=a["step_s"]) as sim:
            mark("simulation made")
            sim.init()
            mark("initialized")
            sim.step(a["steps"])
            values = {o: _ecos_value(sim, f"fmu.{o}") for o in a["observe"]}
            t_end = sim.get_time()
            sim.terminate()
    return {"ok": True, "ecos_time": t_end, "values": values}


if __name__ == "__main__":
    tool, args = sys.argv[1], json.loads(sys.argv[2])
    out = {"libcosim": run_libcosim, "fmpy": run_fmpy, "ecos": run_ecos, "ecos-fmu": run_ecos_fmu}[tool](args)
    print(json.dumps(out))
