"""FMI 2.0 Co-Simulation: the FMU advances itself with ``fmi2DoStep``."""
from __future__ import annotations

import time
from typing import Callable

from fmpy import fmi2

from .fmi2 import Fmi2Instance


class Fmi2CoSimulation(Fmi2Instance):
    """An FMI 2.0 Co-Simulation instance."""

    fmpy_class = fmi2.FMU2Slave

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
