"""FMU state copies for rollback and snapshots, over fmpy's raw ctypes calls.

Two uses, one set of FMI calls (FMI 2.0 ``fmi2GetFMUstate`` ... ``fmi2DeSerializeFMUstate``,
FMI 3.0 ``fmi3GetFMUState`` ... ``fmi3DeserializeFMUState``):

* rollback (iterative coupling, step control): :meth:`FmuStateCalls.make_keeping` gives
  ``save(t)`` and ``restore(t)`` over one state slot the FMU allocates once and
  overwrites at every save, so a step can be repeated from the saved point;
* snapshots: :meth:`FmuStateCalls.serialize` and :meth:`FmuStateCalls.restore_serialized`
  turn the FMU's state into bytes for a file and back.
"""
from __future__ import annotations

import ctypes
from ctypes import byref, c_size_t, c_void_p
from typing import Callable

#: FMI function names of each version: get, set, free, size, serialize, deserialize
STATE_FUNCTIONS = {
    2: ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
        "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"),
    3: ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
        "fmi3SerializeFMUState", "fmi3DeserializeFMUState"),
}
#: the byte type of a serialized state (fmi2Byte is char, fmi3Byte uint8)
STATE_BYTE = {2: ctypes.c_char, 3: ctypes.c_uint8}


class FmuStateCalls:
    """The state calls of one instance; ``check(status, call, t)`` reports a failure."""

    def __init__(self, fmi_major: int, functions: dict, component, check: Callable[[int, str, float], None]):
        names = STATE_FUNCTIONS[fmi_major]
        self.get, self.set, self.release, self.size, self.write, self.read = (functions[n] for n in names)
        self.names = names
        self.byte = STATE_BYTE[fmi_major]
        self.c = component
        self.check = check
        self.held: list[c_void_p] = []

    def make_keeping(self) -> tuple[Callable[[float], None], Callable[[float], None]]:
        """(save(t), restore(t)) over one state slot of this instance."""
        c, check, get, set_state = self.c, self.check, self.get, self.set
        slot = c_void_p()
        self.held.append(slot)
        get_name, set_name = self.names[0], self.names[1]

        def save(t):
            s = get(c, byref(slot))  # a non-NULL slot is overwritten in place (FMI 2.0 section 2.1.8)
            if s:
                check(s, get_name, t)

        def restore(t):
            s = set_state(c, slot)
            if s:
                check(s, set_name, t)
        return save, restore

    def serialize(self, t: float) -> bytes:
        """The instance's current state as bytes."""
        c, check = self.c, self.check
        state, size = c_void_p(), c_size_t()
        check(self.get(c, byref(state)), self.names[0], t)
        try:
            check(self.size(c, state, byref(size)), self.names[3], t)
            data = (self.byte * size.value)()
            check(self.write(c, state, data, size), self.names[4], t)
            return bytes(data)
        finally:
            self.release(c, byref(state))

    def restore_serialized(self, data: bytes, t: float) -> None:
        """Set the instance to a state serialized by :meth:`serialize`."""
        c, check = self.c, self.check
        state = c_void_p()
        buffer = (self.byte * len(data)).from_buffer_copy(data)
        check(self.read(c, buffer, len(data), byref(state)), self.names[5], t)
        try:
            check(self.set(c, state), self.names[1], t)
        finally:
            self.release(c, byref(state))

    def free(self) -> None:
        """Free the rollback slots (before the instance is freed)."""
        for slot in self.held:
            if slot.value:
                self.release(self.c, byref(slot))
        self.held = []


class StateMethods:
    """The FMU-state part of the adapter protocol, shared by the adapters: they set
    ``self.states`` (a :class:`FmuStateCalls`) and ``self.comp``, and override what
    their interface does differently (input and output derivatives in FMI 2.0
    Co-Simulation, the integrator's own state in Model Exchange)."""

    def _interface(self):
        md = self.comp.md
        return md.coSimulation if self.comp.interface == "cs" else md.modelExchange

    def can_get_and_set_state(self) -> bool:
        return bool(self._interface().canGetAndSetFMUstate)

    def can_serialize_state(self) -> bool:
        return bool(self._interface().canSerializeFMUstate)

    def make_state_keeping(self) -> tuple[Callable[[float], None], Callable[[float], None]]:
        """(save(t), restore(t)): keep the FMU state in one slot, and go back to it."""
        return self.states.make_keeping()

    def serialize_state(self, t: float) -> bytes:
        return self.states.serialize(t)

    def restore_serialized_state(self, data: bytes, t: float) -> None:
        self.states.restore_serialized(data, t)

    def make_set_input_derivatives(self, tracker, interpolated_slots: set[int] = frozenset()
                                   ) -> Callable[[float], None] | None:
        """Input extrapolation: None where the interface takes no input derivatives
        (FMI 2.0 Model Exchange; FMI 3.0 Co-Simulation holds its inputs over a step)."""
        return None

    def make_get_output_derivatives(self, slopes) -> Callable[[float], None] | None:
        return None

    def adapter_state(self) -> dict:
        """What the adapter itself holds between steps beyond the FMU state (JSON data)."""
        return {}

    def set_adapter_state(self, state: dict, t: float) -> None:
        """Restore :meth:`adapter_state` after the FMU state was restored."""
