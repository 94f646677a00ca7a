"""How many threads the kernel steps a run with, and which components each steps.

Within a Jacobi macro step every due component's set-inputs, doStep and get-outputs
is independent of the others' (the inputs are gathered from the values the previous
step exchanged, the outputs go to disjoint slots), so the kernel splits the stepping
order into contiguous groups, one per thread, and joins the threads at a barrier
before any output is read and again at the end of the step. Each component makes
exactly the calls it makes on one thread, with the same arguments, so the results
are the same bit for bit whatever the count. Under Gauss-Seidel each component reads
what the one before it just produced: the kernel steps it on one thread.

The default count is the machine's cores, but no more than one thread per
:data:`MIN_COMPONENTS_PER_THREAD` stepped components: a thread's share must outweigh
the barriers a step then waits at (three per step, a microsecond or so each when the
cores are free, against about a microsecond per FMU doStep at paper1's load)."""
from __future__ import annotations

import logging
import os

from .binding import MAX_THREADS

log = logging.getLogger("orchestrator.native")

#: the fewest stepped components per thread the default count gives each thread
MIN_COMPONENTS_PER_THREAD = 8


def check_threads(threads) -> int | None:
    """``threads`` as given (None: the default), or ValueError naming what is wrong."""
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, int):
        raise ValueError(f"threads must be a whole number from 1 to {MAX_THREADS}, not {threads!r}")
    if not 1 <= threads <= MAX_THREADS:
        raise ValueError(f"threads must be from 1 to {MAX_THREADS}, not {threads}")
    return threads


def default_threads(n_components: int, cores: int | None = None) -> int:
    """The machine's cores, at most one thread per MIN_COMPONENTS_PER_THREAD
    components, at least one."""
    if cores is None:
        cores = os.cpu_count() or 1
    return max(1, min(cores, n_components // MIN_COMPONENTS_PER_THREAD))


def thread_count(threads: int | None, n_components: int, gauss_seidel: bool) -> int:
    """The threads a run is stepped by: ``threads`` (checked), the default when None;
    one under Gauss-Seidel and never more than there are components (each said in a
    log line when it changes what was asked)."""
    threads = check_threads(threads)
    if gauss_seidel:
        if threads is not None and threads > 1:
            log.info("threads: %d asked, Gauss-Seidel steps each component after the one before it: 1 thread",
                     threads)
        return 1
    if threads is None:
        return default_threads(n_components)
    if threads > max(1, n_components):
        log.info("threads: %d asked, the system steps %d components: %d threads", threads, n_components,
                 max(1, n_components))
        return max(1, n_components)
    return threads


def group_boundaries(step_multiples: list[int], n_threads: int) -> list[int]:
    """Where each thread's group starts in the stepping order (n_threads + 1 indices,
    the last the number of components): contiguous, none empty, balanced by the
    share of base steps each component is due at (1/m for step multiple m)."""
    n = len(step_multiples)
    n_threads = max(1, min(n_threads, n))
    weights = [1.0 / m for m in step_multiples]
    total = sum(weights)
    bounds, done, i = [0], 0.0, 0
    for g in range(1, n_threads):
        target = total * g / n_threads
        while i < n and done + weights[i] / 2 < target:   # a component goes where most of it falls
            done += weights[i]
            i += 1
        i = min(max(i, bounds[-1] + 1), n - (n_threads - g))
        done = sum(weights[:i])
        bounds.append(i)
    bounds.append(n)
    return bounds
