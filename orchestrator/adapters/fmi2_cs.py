"""FMI 2.0 Co-Simulation: the FMU advances itself with ``fmi2DoStep``."""
from __future__ import annotations

import time
from ctypes import c_double, c_int, c_uint
from typing import Callable

import numpy as np
from fmpy import fmi2

from ..modeldesc import EXCHANGEABLE_KINDS
from .blocks import FmiCalls, function_address
from .fmi2 import Fmi2Instance


class Fmi2CoSimulation(Fmi2Instance):
    """An FMI 2.0 Co-Simulation instance."""

    fmpy_class = fmi2.FMU2Slave

    def fmi_calls(self) -> FmiCalls:
        """The instance and its fmi2DoStep, fmi2Set/Get{Real,Integer,Boolean}."""
        return FmiCalls(self.name, 2, self.c, function_address(self.f["fmi2DoStep"]),
                        {kind: function_address(self._function(kind, "Set")) for kind in EXCHANGEABLE_KINDS},
                        {kind: function_address(self._function(kind, "Get")) for kind in EXCHANGEABLE_KINDS},
                        self.check)

    def make_do_step(self, timing: list | None = None, rollback: bool = False) -> Callable[[float, float], None]:
        """do_step(t, h): one ``fmi2DoStep`` from t over h (inputs already set);
        with ``timing``, the time spent inside the FMU is added to ``timing[0]``.
        ``rollback``: the master may set an earlier FMU state afterwards
        (noSetFMUStatePriorToCurrentPoint = false)."""
        c, check, do_step = self.c, self.check, self.f["fmi2DoStep"]
        no_earlier_state = 0 if rollback else 1
        if timing is None:
            def step(t, h):
                s = do_step(c, t, h, no_earlier_state)
                if s:
                    check(s, "fmi2DoStep", t)
            return step
        clock = time.perf_counter

        def step_timed(t, h):
            t0 = clock()
            s = do_step(c, t, h, no_earlier_state)
            timing[0] += clock() - t0
            if s:
                check(s, "fmi2DoStep", t)
        return step_timed

    # -- input extrapolation (orchestrator.extrapolation) ----------------------------
    def can_interpolate_inputs(self) -> bool:
        return bool(self.comp.md.coSimulation.canInterpolateInputs)

    def make_set_input_derivatives(self, tracker, interpolated_slots: set[int] = frozenset()
                                   ) -> Callable[[float], None] | None:
        """set_derivatives(t), after set_inputs(t): the first derivative of every Real
        input (``fmi2SetRealInputDerivatives``), from ``tracker.slopes`` at the input's
        source slot. An input whose source slot is in ``interpolated_slots`` (Gauss-Seidel:
        its source has already stepped to t + h) is interpolated instead: set back to
        its value at t (``tracker.previous``) with the slope to its value at t + h.
        None when this FMU cannot interpolate its inputs or has no Real input."""
        block = self.in_blocks.get("real")
        if not self.can_interpolate_inputs() or block is None or not block.n:
            return None
        c, check = self.c, self.check
        set_real, set_derivatives_call = self.f["fmi2SetReal"], self.f["fmi2SetRealInputDerivatives"]
        vr, n, src = block.vr, block.n, block.src
        orders = (c_int * n)(*([1] * n))
        derivatives = (c_double * n)()
        derivative_view = np.ctypeslib.as_array(derivatives)
        slopes, previous, real, step_s = tracker.slopes, tracker.previous, self.buffers["real"], tracker.step_s
        take = np.take
        positions = [j for j, slot in enumerate(src) if int(slot) in interpolated_slots]
        if positions:
            m = len(positions)
            interp_src = src[positions]
            interp_vr = (c_uint * m)(*[block.vr[j] for j in positions])
            interp_values = (c_double * m)()
            interp_view = np.ctypeslib.as_array(interp_values)
            at = np.array(positions, dtype=np.intp)

        def set_derivatives(t):
            take(slopes, src, out=derivative_view)
            s = set_derivatives_call(c, vr, n, orders, derivatives)
            if s:
                check(s, "fmi2SetRealInputDerivatives", t)

        if not positions:
            return set_derivatives

        def set_interpolated(t):
            take(slopes, src, out=derivative_view)
            take(previous, interp_src, out=interp_view)          # the value at t ...
            derivative_view[at] = (real[interp_src] - interp_view) / step_s  # ... to the one at t + h
            s = set_real(c, interp_vr, m, interp_values) or set_derivatives_call(c, vr, n, orders, derivatives)
            if s:
                check(s, "fmi2SetRealInputDerivatives", t)
        return set_interpolated

    def make_get_output_derivatives(self, slopes: np.ndarray) -> Callable[[float], None] | None:
        """get_derivatives(t): the FMU's first derivatives of its Real outputs that are
        continuous states (the model computes those) into ``slopes`` at the outputs'
        slots (``fmi2GetRealOutputDerivatives``); None when there are none."""
        block = self.out_blocks.get("real")
        if block is None or not block.n or (self.comp.md.coSimulation.maxOutputDerivativeOrder or 0) < 1:
            return None
        states = {u.variable.derivative.name for u in self.comp.md.derivatives if u.variable.derivative is not None}
        start = self.real_output_start
        picked = [(j, self.comp.variables[name].vr) for j, name in enumerate(self.real_output_names) if name in states]
        if not picked:
            return None
        c, check, fget = self.c, self.check, self.f["fmi2GetRealOutputDerivatives"]
        n = len(picked)
        vr = (c_uint * n)(*[v for _, v in picked])
        orders = (c_int * n)(*([1] * n))
        values = (c_double * n)()
        view = np.ctypeslib.as_array(values)
        slots = np.array([start + j for j, _ in picked], dtype=np.intp)

        def get_derivatives(t):
            s = fget(c, vr, n, orders, values)
            if s:
                check(s, "fmi2GetRealOutputDerivatives", t)
            slopes[slots] = view
        return get_derivatives
