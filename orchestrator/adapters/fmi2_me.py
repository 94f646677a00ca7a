"""FMI 2.0 Model Exchange: the master integrates the FMU with classical fixed-step RK4.

Each communication step is split into solver steps of at most the component's
``solver_step_s``. Events are detected at the end of the solver step in which they
occur (an FMU step event, a time event, or an event indicator changing sign) and
handled there by event iteration; there is no root finding.
"""
from __future__ import annotations

import math
from ctypes import byref, c_double, c_int
from typing import Callable

import numpy as np
from fmpy import fmi2

from ..errors import SimulationError
from .fmi2 import Fmi2Instance

#: a time event within this of the end of a solver step is handled at that end [s]
TIME_EVENT_TOLERANCE_S = 1e-12
#: slack when counting solver steps per communication step (h/solver_step rounding)
SOLVER_STEP_COUNT_SLACK = 1e-9


class Fmi2ModelExchange(Fmi2Instance):
    """An FMI 2.0 Model Exchange instance integrated by the master."""

    fmpy_class = fmi2.FMU2Model

    def fmi_calls(self) -> None:
        """None: the master integrates a Model Exchange FMU itself (its RK4 below), so
        only the Python engine steps it."""
        return None

    def exit_initialization(self, t: float) -> None:
        super().exit_initialization(t)
        md = self.comp.md
        self._nx = md.numberOfContinuousStates
        self._nz = md.numberOfEventIndicators
        self._x = (c_double * max(1, self._nx))()
        self._z = (c_double * max(1, self._nz))()
        self._z_prev = (c_double * max(1, self._nz))()
        self._event_info = fmi2.fmi2EventInfo()
        self._me_started = False
        self._event_iteration(t)
        self._me_started = True

    def _event_iteration(self, t: float) -> None:
        """Discrete-state iteration, then back to continuous-time mode with the states
        and event indicators read afresh."""
        f, c = self.f, self.c
        ei = self._event_info
        ei.newDiscreteStatesNeeded = 1
        ei.terminateSimulation = 0
        while ei.newDiscreteStatesNeeded:
            self.check(f["fmi2NewDiscreteStates"](c, byref(ei)), "fmi2NewDiscreteStates", t)
            if ei.terminateSimulation:
                raise SimulationError(self.name, "fmi2NewDiscreteStates", t, "the FMU asked to terminate the simulation")
        self.check(f["fmi2EnterContinuousTimeMode"](c), "fmi2EnterContinuousTimeMode", t)
        if ei.valuesOfContinuousStatesChanged or not self._me_started:
            self.check(f["fmi2GetContinuousStates"](c, self._x, self._nx), "fmi2GetContinuousStates", t)
        self._next_event = ei.nextEventTime if ei.nextEventTimeDefined else math.inf
        if self._nz:
            f["fmi2GetEventIndicators"](c, self._z_prev, self._nz)

    # -- FMU state: the integrator's copies follow a restored FMU state --------------
    def _reread_after_restore(self, t: float) -> None:
        """The restored FMU's continuous states into the RK4's array, its event
        indicators as the reference for the next sign test."""
        if self._nx:
            self.check(self.f["fmi2GetContinuousStates"](self.c, self._x, self._nx), "fmi2GetContinuousStates", t)
        if self._nz:
            self.f["fmi2GetEventIndicators"](self.c, self._z_prev, self._nz)

    def make_state_keeping(self):
        save_fmu, restore_fmu = super().make_state_keeping()
        kept = [math.inf]

        def save(t):
            save_fmu(t)
            kept[0] = self._next_event

        def restore(t):
            restore_fmu(t)
            self._next_event = kept[0]
            self._reread_after_restore(t)
        return save, restore

    def adapter_state(self) -> dict:
        return {"next_event_time_s": self._next_event}

    def set_adapter_state(self, state: dict, t: float) -> None:
        self._next_event = float(state["next_event_time_s"])
        self._reread_after_restore(t)

    def make_do_step(self, timing: list | None = None, rollback: bool = False) -> Callable[[float, float], None]:
        """do_step(t, h): integrate from t over h (inputs already set); the master's
        own integrator needs nothing else for ``rollback``."""
        f, c, check = self.f, self.c, self.check
        nx, nz = self._nx, self._nz
        set_time, set_x, get_dx = f["fmi2SetTime"], f["fmi2SetContinuousStates"], f["fmi2GetDerivatives"]
        completed, get_z = f["fmi2CompletedIntegratorStep"], f["fmi2GetEventIndicators"]
        x = self._x
        xn = np.ctypeslib.as_array(x)[:nx]
        xs = (c_double * max(1, nx))()
        xsn = np.ctypeslib.as_array(xs)[:nx]
        ks = [(c_double * max(1, nx))() for _ in range(4)]
        kn = [np.ctypeslib.as_array(k)[:nx] for k in ks]
        tmp = np.zeros(nx)
        zn = np.ctypeslib.as_array(self._z)[:nz]
        zpn = np.ctypeslib.as_array(self._z_prev)[:nz]
        enter_event, terminate = c_int(0), c_int(0)
        solver_step = self.comp.spec.solver_step_s

        def derivatives(t, state, k):
            s = set_time(c, t) or set_x(c, state, nx) or get_dx(c, k, nx)
            if s:
                check(s, "fmi2GetDerivatives", t)

        def rk4(t, dt):  # classical Runge-Kutta 4
            derivatives(t, x, ks[0])
            np.multiply(kn[0], 0.5 * dt, out=tmp); np.add(xn, tmp, out=xsn)
            derivatives(t + 0.5 * dt, xs, ks[1])
            np.multiply(kn[1], 0.5 * dt, out=tmp); np.add(xn, tmp, out=xsn)
            derivatives(t + 0.5 * dt, xs, ks[2])
            np.multiply(kn[2], dt, out=tmp); np.add(xn, tmp, out=xsn)
            derivatives(t + dt, xs, ks[3])
            # x += dt/6 (k1 + 2 k2 + 2 k3 + k4), in place
            np.add(kn[1], kn[2], out=tmp)
            np.multiply(tmp, 2.0, out=tmp)
            np.add(tmp, kn[0], out=tmp)
            np.add(tmp, kn[3], out=tmp)
            np.multiply(tmp, dt / 6.0, out=tmp)
            np.add(xn, tmp, out=xn)
            s = set_time(c, t + dt) or set_x(c, x, nx)
            if s:
                check(s, "fmi2SetContinuousStates", t + dt)

        def integrate(t, h):
            n_sub = 1 if not solver_step else max(1, int(math.ceil(h / solver_step - SOLVER_STEP_COUNT_SLACK)))
            dt = h / n_sub
            for i in range(n_sub):
                ti = t + i * dt
                if nx:
                    rk4(ti, dt)
                else:
                    s = set_time(c, ti + dt)
                    if s:
                        check(s, "fmi2SetTime", ti + dt)
                s = completed(c, 1, byref(enter_event), byref(terminate))
                if s:
                    check(s, "fmi2CompletedIntegratorStep", ti + dt)
                if terminate.value:
                    raise SimulationError(self.name, "fmi2CompletedIntegratorStep", ti + dt, "the FMU asked to terminate")
                event = enter_event.value or ti + dt >= self._next_event - TIME_EVENT_TOLERANCE_S
                if nz and not event:
                    get_z(c, self._z, nz)
                    event = bool(np.any((zn > 0) != (zpn > 0)))
                    if not event:
                        zpn[:] = zn
                if event:
                    s = f["fmi2EnterEventMode"](c)
                    if s:
                        check(s, "fmi2EnterEventMode", ti + dt)
                    self._event_iteration(ti + dt)
        return integrate
