"""FMI 2.0 Co-Simulation: the FMU advances itself with ``fmi2DoStep``."""
from __future__ import annotations

import time
from typing import Callable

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

    def make_do_step(self, timing: list | None = None) -> Callable[[float, float], None]:
        """do_step(t, h): one ``fmi2DoStep`` from t over h (inputs already set);
        with ``timing``, the time spent inside the FMU is added to ``timing[0]``."""
        c, check, do_step = self.c, self.check, self.f["fmi2DoStep"]
        if timing is None:
            def step(t, h):
                s = do_step(c, t, h, 1)
                if s:
                    check(s, "fmi2DoStep", t)
            return step
        clock = time.perf_counter

        def step_timed(t, h):
            t0 = clock()
            s = do_step(c, t, h, 1)
            timing[0] += clock() - t0
            if s:
                check(s, "fmi2DoStep", t)
        return step_timed
