"""Cost of the check that tries each scenario on its FMUs before a run
(:func:`orchestrator.preflight.check_in_fmus`), per shipped scenario, in milliseconds.

The first check unpacks the FMUs into the factory's folders; a run does that anyway,
on the same factory (``orchestrator.api.run``), so what the check adds to a run is a
check on FMUs already unpacked: instantiating each (fmpy loads the library and its
functions), setting the scenario's parameters and start values, initialization mode,
the signal values, and freeing it. Its median over the repetitions is printed.

    python benchmarks/preflight_cost.py [--repeat N]

Not a test: it prints one line per scenario and the load average.
"""
from __future__ import annotations

import argparse
import logging
import os
import statistics
import time

from orchestrator.adapters import FmuFactory
from orchestrator.api import prepare, release
from orchestrator.preflight import check_in_fmus

SCENARIOS = ("paper1", "realistic1", "paper2", "realistic2")


def measure(name: str, repeat: int) -> tuple[int, float, float]:
    """(number of FMUs, first check with unpacking [s], median check on unpacked FMUs [s])."""
    system = prepare(name)
    factory = FmuFactory(start_s=system.scenario.start_time_s)
    try:
        started = time.perf_counter()
        check_in_fmus(system, factory)
        first = time.perf_counter() - started
        again = []
        for _ in range(repeat):
            started = time.perf_counter()
            check_in_fmus(system, factory)
            again.append(time.perf_counter() - started)
    finally:
        factory.close()
        release(system.scenario)
    return len(system.components), first, statistics.median(again)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="checks on unpacked FMUs per scenario")
    args = parser.parse_args()
    logging.disable(logging.WARNING)  # the unconnected-input warnings of paper2 and realistic2
    print("load average %.1f %.1f %.1f" % os.getloadavg())
    for name in SCENARIOS:
        n_fmus, first, check = measure(name, args.repeat)
        print(f"{name:<11} {n_fmus} FMUs: first check (unpacking) {first * 1e3:6.1f} ms; "
              f"check on unpacked FMUs {check * 1e3:5.1f} ms = {check * 1e3 / n_fmus:4.1f} ms per FMU")
    print("load average %.1f %.1f %.1f" % os.getloadavg())


if __name__ == "__main__":
    main()
