"""FMI 2.0 Co-Simulation: the FMU advances itself with ``fmi2DoStep`` and takes the
derivatives of its inputs (input extrapolation, :mod:`orchestrator.extrapolation`)."""
from __future__ import annotations

from ctypes import c_bool, c_double, c_int, c_uint
from typing import Callable

import numpy as np
from fmpy import fmi2

from .fmi import FmiCoSimulation
from .fmi2 import Fmi2Instance


class Fmi2CoSimulation(FmiCoSimulation, Fmi2Instance):
    """An FMI 2.0 Co-Simulation instance."""

    fmpy_class = fmi2.FMU2Slave

    def do_step_outputs(self) -> tuple[tuple, c_bool]:
        """No arguments and a flag that stays false: fmi2DoStep has no output
        arguments; an FMU that asks to terminate returns fmi2Discard, which
        :meth:`check` reports."""
        return (), c_bool(False)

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
