"""The exchange-buffer layout: where every exchanged or recorded value lives.

All values the master moves between components live in three flat buffers, one per
value kind (``real``: float64, ``integer`` and ``boolean``: int32). The layout says,
for every component and kind, which value references it reads and writes and where:

* its **exchanged outputs** (those another component or a track table reads) occupy
  one contiguous block of slots (``output_start`` onwards, in ``output_vrs`` order),
  so one FMI get call after each of its steps fills them in place;
* each **input** is read from the slot of its source (``input_slots``, one per entry of
  ``input_vrs``): a connected output's slot or a signal's slot;
* recorded variables that nothing reads (outputs nobody is connected to, locals,
  parameters: ``extra_vrs``) get their own contiguous block, read on recorded steps
  only. So a master reads at every step only what the coupling needs (in paper
  scenario 1, 11 of the 114 output values), the rest once per recorded row; the values
  recorded are the same, since nothing changes an FMU between its last step and the row.

Signals get one slot each; ``recorded`` says which (kind, slot) each result column is.
The fields are plain lists of ints and strings so that another stepping engine (a
compiled kernel) can read the same layout.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import SimulationError
from .modeldesc import EXCHANGEABLE_KINDS, Variable
from .system import System

#: numpy dtype of each buffer (FMI 2.0 Integer and Boolean are C ints).
BUFFER_DTYPES = {"real": np.float64, "integer": np.int32, "boolean": np.int32}


@dataclass
class KindLayout:
    """One value kind of one component."""

    input_vrs: list[int] = field(default_factory=list)
    input_slots: list[int] = field(default_factory=list)   # source slot of each input
    input_names: list[str] = field(default_factory=list)
    output_vrs: list[int] = field(default_factory=list)
    output_start: int = 0                                  # first slot of the output block
    output_names: list[str] = field(default_factory=list)
    extra_vrs: list[int] = field(default_factory=list)     # recorded, neither output nor fed input
    extra_start: int = 0
    extra_names: list[str] = field(default_factory=list)


@dataclass
class ComponentLayout:
    """Everything the stepping loop needs to know about one component."""

    name: str
    step_multiple: int
    gauss_seidel_position: int       # place in the Gauss-Seidel (and init sweep) order
    kinds: dict[str, KindLayout]

    @property
    def has_extra(self) -> bool:
        return any(k.extra_vrs for k in self.kinds.values())


@dataclass
class SignalSlot:
    """One signal source: its slot, and the real slot of the position it is a table
    over (None for tables over time and constants)."""

    name: str
    kind: str
    slot: int
    position_slot: int | None


@dataclass
class RecordedColumn:
    variable: Variable
    kind: str
    slot: int


@dataclass
class ExchangeLayout:
    slot_names: dict[str, list[str]]           # kind -> 'component.variable' or 'signal:<name>' per slot
    components: dict[str, ComponentLayout]     # in declaration order (the Jacobi order)
    gauss_seidel_order: list[str]
    signals: list[SignalSlot]
    recorded: list[RecordedColumn]

    def new_buffers(self) -> dict[str, np.ndarray]:
        """Zeroed exchange buffers (at least one slot each, so every view is valid)."""
        return {kind: np.zeros(max(1, len(self.slot_names[kind])), dtype=BUFFER_DTYPES[kind])
                for kind in EXCHANGEABLE_KINDS}

    def stepping_order(self, method: str) -> list[str]:
        """Gauss-Seidel steps in its order; Jacobi in declaration order."""
        return list(self.gauss_seidel_order) if method.startswith("gauss-seidel") else list(self.components)


class _SlotTable:
    def __init__(self):
        self.names: dict[str, list[str]] = {kind: [] for kind in EXCHANGEABLE_KINDS}
        self.index: dict[str, tuple[str, int]] = {}

    def add(self, kind: str, name: str) -> int:
        slot = len(self.names[kind])
        self.names[kind].append(name)
        self.index.setdefault(name, (kind, slot))
        return slot


def build_layout(system: System, every_output: bool = False) -> ExchangeLayout:
    """Lay out the buffers: exchanged output blocks, then signal slots, then recorded extras.
    ``every_output``: every output goes into its component's output block, read after
    every step (step control measures its error over all of them, orchestrator.stepcontrol)."""
    slots = _SlotTable()
    kinds: dict[str, dict[str, KindLayout]] = {name: {} for name in system.components}
    exchanged = {conn.source.ref for conn in system.connections}
    exchanged |= {feed.position.ref for feed in system.signals if feed.position is not None}
    for name, comp in system.components.items():
        for kind in EXCHANGEABLE_KINDS:
            outputs = [v for v in comp.outputs(kind) if every_output or v.ref in exchanged]
            kinds[name][kind] = KindLayout(output_vrs=[v.vr for v in outputs],
                                           output_start=len(slots.names[kind]),
                                           output_names=[v.name for v in outputs])
            for v in outputs:
                slots.add(kind, v.ref)
    signals = []
    for feed in system.signals:
        slot = slots.add(feed.kind, f"signal:{feed.spec.name}")
        signals.append(SignalSlot(feed.spec.name, feed.kind, slot, None))
    source_of: dict[str, tuple[str, int]] = {}
    for conn in system.connections:
        source_of[conn.target.ref] = slots.index[conn.source.ref]
    for feed, signal in zip(system.signals, signals):
        for target in feed.targets:
            source_of[target.ref] = (feed.kind, signal.slot)
        if feed.position is not None:
            signal.position_slot = slots.index[feed.position.ref][1]
    for name, comp in system.components.items():
        for v in comp.inputs():
            if v.kind in EXCHANGEABLE_KINDS and v.ref in source_of:
                block = kinds[name][v.kind]
                block.input_vrs.append(v.vr)
                block.input_slots.append(source_of[v.ref][1])
                block.input_names.append(v.name)
    extras: dict[str, dict[str, list[Variable]]] = {name: {k: [] for k in EXCHANGEABLE_KINDS}
                                                    for name in system.components}
    for v in system.record:
        if v.ref not in slots.index and v.ref not in source_of:
            extras[v.component][v.kind].append(v)
    for name in system.components:
        for kind in EXCHANGEABLE_KINDS:
            block = kinds[name][kind]
            block.extra_start = len(slots.names[kind])
            block.extra_vrs = [v.vr for v in extras[name][kind]]
            block.extra_names = [v.name for v in extras[name][kind]]
            for v in extras[name][kind]:
                slots.add(kind, v.ref)
    recorded = []
    for v in system.record:
        kind, slot = slots.index[v.ref] if v.ref in slots.index else source_of[v.ref]
        recorded.append(RecordedColumn(v, kind, slot))
    position = {name: i for i, name in enumerate(system.order)}
    components = {name: ComponentLayout(name, comp.step_multiple, position[name], kinds[name])
                  for name, comp in system.components.items()}
    return ExchangeLayout(slots.names, components, list(system.order), signals, recorded)


def check_finite(layout: ExchangeLayout, buffers: dict[str, np.ndarray], t: float) -> None:
    """Raise SimulationError naming the first exchanged Real value that is NaN or inf."""
    names = layout.slot_names["real"]
    real = buffers["real"]
    bad = np.flatnonzero(~np.isfinite(real[: len(names)]))
    if bad.size:
        name = names[bad[0]]
        comp, _, var = name.partition(".")
        if name.startswith("signal:"):
            comp, var = "signal", name[len("signal:"):]
        raise SimulationError(comp, var, t, f"value is {real[bad[0]]} (not finite)")
