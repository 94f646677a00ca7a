"""Whole-system snapshots: the complete state of a run at one communication point, in
one file, to continue the run from there or to fork other runs from it.

A snapshot holds every FMU's serialized state (``fmi2SerializeFMUstate`` /
``fmi3SerializeFMUState``) with what its adapter keeps beside it (the Model Exchange
integrator's next time event), and the master's side: the exchange buffers (every
exchanged output, input source and signal value), the step counter, and the rows
recorded so far with the recording cursor. Signals are functions of time or of a
position output, so the buffers are all of their state. A run restored from a
snapshot therefore continues bit for bit like the uninterrupted run, and its result
holds the rows before the snapshot too.

What a fork may change (FMI: a fixed parameter or a start value cannot change after
initialization, and the saved FMU state holds them): the stop time, the signals, and
tunable parameters (set right after the FMU states are restored). A changed fixed
parameter, start value, component, connection, step or recording is refused before
the run starts, naming the variable.

The file is a NumPy ``.npz`` archive (no pickles): one JSON member ``meta`` and the
arrays.
"""
from __future__ import annotations

import json
import logging
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ScenarioError
from .exchange import ExchangeLayout
from .modeldesc import Variable
from .signals import write_signals
from .system import System

log = logging.getLogger(__name__)

#: format version of the snapshot file
SNAPSHOT_FORMAT = 1
#: largest distance of a snapshot time from the communication grid, in steps
GRID_TOLERANCE_STEPS = 1e-6


@dataclass
class Snapshot:
    """A snapshot as read from its file (see the module docstring)."""

    path: Path
    meta: dict
    buffers: dict[str, np.ndarray]
    times: np.ndarray
    recorded_rows: dict[str, np.ndarray]      # kind -> rows recorded so far
    fmu_states: dict[str, bytes]               # component -> serialized FMU state
    master_arrays: dict[str, np.ndarray]       # what the master's algorithms keep (input slopes)

    @property
    def time_s(self) -> float:
        return float(self.meta["time_s"])

    @property
    def k_done(self) -> int:
        return int(self.meta["k_done"])


def snapshot_step(system: System, time_s: float, what: str) -> int:
    """The base step count at ``time_s``: a communication point of the run after its
    start and not after its stop, on its recording grid; ScenarioError otherwise."""
    sc = system.scenario
    k = (time_s - sc.start_time_s) / sc.step_s
    k_int = int(round(k))
    if not math.isfinite(k) or abs(k - k_int) > GRID_TOLERANCE_STEPS or not 0 < k_int <= sc.n_steps:
        raise ScenarioError(sc.path, what, f"snapshot time {time_s:g} s is not a communication point of this run "
                                           f"(a multiple of the step {sc.step_s:g} s after the start "
                                           f"{sc.start_time_s:g} s, up to the stop {sc.stop_time_s:g} s)")
    if k_int % sc.decimation:
        raise ScenarioError(sc.path, what, f"snapshot time {time_s:g} s is between two recorded rows "
                                           f"(recording every {sc.decimation} steps of {sc.step_s:g} s)")
    return k_int


def component_settings(system: System) -> dict[str, dict]:
    """component -> {variable: value} of its parameters and start values."""
    return {name: {var.name: value for var, value in comp.settings} for name, comp in system.components.items()}


def snapshot_meta(system: System, layout: ExchangeLayout, time_s: float, k_done: int, row: int,
                  adapter_states: dict[str, dict]) -> dict:
    """The JSON part of a snapshot: what it was taken of, and where the run stood."""
    sc = system.scenario
    settings = component_settings(system)
    return {
        "format": SNAPSHOT_FORMAT, "scenario": sc.name, "time_s": time_s, "k_done": k_done, "row": row,
        "start_time_s": sc.start_time_s, "step_s": sc.step_s, "decimation": sc.decimation, "method": sc.method,
        "extrapolation": sc.extrapolation,
        "slot_names": layout.slot_names,
        "recorded": [c.variable.ref for c in layout.recorded],
        "components": {name: {"guid": getattr(comp.md, "guid", None), "fmi_major": comp.fmi_major,
                              "step_multiple": comp.spec.step_multiple, "settings": settings[name],
                              "adapter_state": adapter_states.get(name, {})}
                       for name, comp in system.components.items()},
    }


def write_snapshot(path: str | Path, meta: dict, buffers: dict[str, np.ndarray], times: np.ndarray,
                   recorded_rows: dict[str, np.ndarray], fmu_states: dict[str, bytes],
                   master_arrays: dict[str, np.ndarray]) -> Path:
    """Write a snapshot file; returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f"buffer_{kind}": buffer for kind, buffer in buffers.items()}
    arrays["times"] = times
    arrays.update({f"recorded_{kind}": rows for kind, rows in recorded_rows.items()})
    arrays.update({f"fmu_{name}": np.frombuffer(state, dtype=np.uint8) for name, state in fmu_states.items()})
    arrays.update({f"master_{name}": array for name, array in master_arrays.items()})
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(path, "wb") as file:  # a file object: numpy adds no .npz suffix
        np.savez(file, **arrays)
    return path


def save_snapshot(path: str | Path, system: System, stepping, instances: dict, slopes=None) -> Path:
    """Write the whole system as it stands after ``stepping.k_done`` base steps: the
    instances' FMU and adapter states, the master's Stepping (buffers, step counter,
    rows so far) and, with input extrapolation, the slopes' history (``slopes``, an
    :class:`~orchestrator.extrapolation.SlopeTracker`). Returns the file's path."""
    t = stepping.start_s + stepping.k_done * stepping.step_s
    states = {name: inst.serialize_state(t) for name, inst in instances.items()}
    adapter_states = {name: inst.adapter_state() for name, inst in instances.items()}
    meta = snapshot_meta(system, stepping.layout, t, stepping.k_done, stepping.row, adapter_states)
    rows = {kind: recorded[: stepping.row] for kind, _, _, recorded in stepping.recorded}
    master_arrays = {}
    if slopes is not None:  # input extrapolation: the finite differences' history
        master_arrays = {"slopes": slopes.slopes, "slopes_previous": slopes.previous}
    written = write_snapshot(path, meta, stepping.buffers, stepping.times[: stepping.row], rows, states,
                             master_arrays)
    log.info("snapshot at t = %g s written to %s", t, written)
    return written


def restore_snapshot(snapshot: Snapshot, changed: list, stepping, instances: dict, slopes=None) -> None:
    """Set every instance, the Stepping's buffers and recording (and the slopes'
    history) to the snapshot, after initialize and before the first step; then the
    tunable parameters the fork changes (``changed``, from :func:`check_snapshot_fits`).
    Everything is set in place, so an engine built over the Stepping (the native
    kernel's plan points into its arrays) continues from there."""
    t, row = snapshot.time_s, snapshot.meta["row"]
    for name, inst in instances.items():
        inst.restore_serialized_state(snapshot.fmu_states[name], t)
        inst.set_adapter_state(snapshot.meta["components"][name]["adapter_state"], t)
    for kind, buffer in stepping.buffers.items():
        buffer[:] = snapshot.buffers[kind]  # in place: the adapters' ctypes views share this memory
    stepping.times[:row] = snapshot.times
    for kind, _, _, recorded in stepping.recorded:
        recorded[:row] = snapshot.recorded_rows[kind]
    stepping.row, stepping.k_done = row, snapshot.k_done
    if slopes is not None:
        slopes.slopes[:] = snapshot.master_arrays["slopes"]
        slopes.previous[:] = snapshot.master_arrays["slopes_previous"]
    for component, var, value in changed:
        instances[component].set_value(var, value, t)
        log.info("fork: %s.%s = %r from t = %g s", component, var.name, value, t)
    for component in dict.fromkeys(c for c, _, _ in changed):  # outputs that feed through the new values
        instances[component].make_get_outputs()(t)
    write_signals(stepping.signals, stepping.buffers["real"], t)  # a fork's signals from the snapshot time on


def read_snapshot(path: str | Path) -> Snapshot:
    """Read a snapshot file; ScenarioError naming the file if it is none."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            members = {name: archive[name] for name in archive.files}
        meta = json.loads(members.pop("meta").tobytes().decode())
    except FileNotFoundError:
        raise ScenarioError(path, "--from", "no such snapshot file") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        raise ScenarioError(path, "--from", f"not a snapshot file ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != SNAPSHOT_FORMAT:
        raise ScenarioError(path, "--from", f"snapshot format {meta.get('format') if isinstance(meta, dict) else '?'}"
                                            f" is not the format {SNAPSHOT_FORMAT} this version reads")
    buffers = {n[len("buffer_"):]: a for n, a in members.items() if n.startswith("buffer_")}
    rows = {n[len("recorded_"):]: a for n, a in members.items() if n.startswith("recorded_")}
    states = {n[len("fmu_"):]: a.tobytes() for n, a in members.items() if n.startswith("fmu_")}
    master = {n[len("master_"):]: a for n, a in members.items() if n.startswith("master_")}
    return Snapshot(path, meta, buffers, members["times"], rows, states, master)


def check_snapshot_fits(snapshot: Snapshot, system: System,
                        layout: ExchangeLayout) -> list[tuple[str, Variable, object]]:
    """Check that a run of ``system`` can continue from ``snapshot``. Returns the
    tunable parameters the fork changes, (component, variable, value); raises
    ScenarioError naming the snapshot and the first thing that does not fit."""
    sc, meta, path = system.scenario, snapshot.meta, snapshot.path

    def refuse(what: str, problem: str):
        raise ScenarioError(path, what, problem + f" (a fork may change the stop time, signals and tunable "
                                                  f"parameters of scenario {sc.name!r} only)")

    for key, now in (("start_time_s", sc.start_time_s), ("step_s", sc.step_s), ("decimation", sc.decimation),
                     ("extrapolation", sc.extrapolation)):
        if meta[key] != now:
            refuse(key, f"the snapshot was taken with {key} = {meta[key]!r}, this run has {now!r}")
    if snapshot.time_s > sc.stop_time_s:
        refuse("time_s", f"the snapshot is at {snapshot.time_s:g} s, after this run's stop time {sc.stop_time_s:g} s")
    if set(meta["components"]) != set(system.components):
        refuse("components", f"the snapshot has components {sorted(meta['components'])}, "
                             f"this run {sorted(system.components)}")
    if meta["slot_names"] != layout.slot_names:
        refuse("connections", "the exchanged variables differ (components, connections or signals added or removed)")
    if meta["recorded"] != [c.variable.ref for c in layout.recorded]:
        refuse("recording", "the recorded variables differ")
    changed = []
    for name, comp in system.components.items():
        saved = meta["components"][name]
        if saved["guid"] != getattr(comp.md, "guid", None):
            refuse(f"components.{name}", "the FMU is another build than the one the snapshot was taken with")
        if saved["step_multiple"] != comp.spec.step_multiple:
            refuse(f"components.{name}.step_multiple", f"was {saved['step_multiple']}, now {comp.spec.step_multiple}")
        now = {var.name: (var, value) for var, value in comp.settings}
        for variable in sorted(set(saved["settings"]) | set(now)):
            old_value = saved["settings"].get(variable, "(the FMU's start value)")
            var, new_value = now.get(variable, (comp.variables.get(variable), "(the FMU's start value)"))
            if old_value == new_value:
                continue
            if var is None or var.causality != "parameter" or var.variability != "tunable":
                kind = "a start value" if var is None or var.causality != "parameter" else f"a {var.variability} parameter"
                refuse(f"components.{name}.{variable}",
                       f"{variable} = {new_value!r} differs from the snapshot's {old_value!r}, and it is {kind}, "
                       f"which cannot change after initialization")
            if not isinstance(new_value, (int, float)):
                refuse(f"components.{name}.{variable}", "a tunable parameter back to its FMU start value cannot be "
                                                         "told apart; set it explicitly")
            changed.append((name, var, new_value))
    return changed
