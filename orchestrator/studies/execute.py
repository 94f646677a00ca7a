"""Executing a study's runs: in this process (``workers=0``), on an embedded Dask
``LocalCluster``, or on an existing Dask scheduler.

Each Dask task is one whole run (:func:`~orchestrator.studies.runs.execute_run`):
FMU instances never cross processes, the worker writes the run's folder, and the
client receives only the row of KPIs. At most a few runs per worker are in flight,
so the client's memory stays flat however many runs a study has.

A run whose worker dies (an FMU crashing its process) is given to another worker by
the scheduler, up to its ``distributed.scheduler.allowed-failures`` times (set to
:data:`WORKER_DEATHS_ALLOWED` on the embedded cluster), then recorded as failed.
"""
from __future__ import annotations

import logging
import os
import sys
from contextlib import ExitStack
from typing import Iterator

from tqdm import tqdm

from .runs import RunTask, completed_row, execute_run, failed_row

log = logging.getLogger(__name__)

#: Times a run may lose its worker before it is recorded as failed (embedded cluster).
WORKER_DEATHS_ALLOWED = 2
#: Times a run that raised in the worker (not a run error: those are rows) is retried.
TASK_RETRIES = 1
#: Runs in flight per worker: enough to keep every worker busy between two results.
IN_FLIGHT_PER_WORKER = 2


def default_workers() -> int:
    """One worker per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _run_sequentially(tasks: list[RunTask]) -> Iterator[dict]:
    for task in tasks:
        yield execute_run(task)


def _run_on_dask(tasks: list[RunTask], client) -> Iterator[dict]:
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    window = max(4, IN_FLIGHT_PER_WORKER * n_workers)
    todo = iter(tasks)
    by_future = {}
    finished = as_completed()

    def submit_next() -> None:
        task = next(todo, None)
        if task is not None:
            future = client.submit(execute_run, task, key=f"run-{task.index:05d}-{task.key[:12]}",
                                   retries=TASK_RETRIES, pure=False)
            by_future[future] = task
            finished.add(future)

    for _ in range(window):
        submit_next()
    for future in finished:
        task = by_future.pop(future)
        try:
            yield future.result()
        except Exception as e:  # the worker died (KilledWorker) or the task raised after its retries
            reason = "worker died" if type(e).__name__ == "KilledWorker" else "task failed"
            yield failed_row(task, f"{reason}: {type(e).__name__}: {e}")
        future.release()
        submit_next()


def _dashboard_link(client) -> str | None:
    import importlib.util

    services = client.scheduler_info().get("services", {})
    if "dashboard" not in services:
        return None
    # the scheduler serves the dashboard's pages only with bokeh installed
    hint = "" if importlib.util.find_spec("bokeh") else " (its pages need bokeh: pip install bokeh)"
    return client.dashboard_link + hint


def _open_client(stack: ExitStack, workers: int | None, scheduler: str | None):
    """A client on the given scheduler, or on an embedded LocalCluster of processes
    with one thread each (the FMUs are not thread-safe across instances of one DLL)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return stack.enter_context(Client(scheduler))
    stack.enter_context(dask.config.set({"distributed.scheduler.allowed-failures": WORKER_DEATHS_ALLOWED}))
    cluster = stack.enter_context(LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                                               processes=True, dashboard_address=":0",
                                               silence_logs=logging.ERROR))
    return stack.enter_context(Client(cluster))


def execute(tasks: list[RunTask], workers: int | None = None, scheduler: str | None = None, client=None,
            progress: bool = True, title: str = "study") -> list[dict]:
    """Run the tasks not already completed in their folders; every task's row, in
    run order. Identical runs (the same key) run once."""
    rows: dict[int, dict] = {}
    todo: dict[str, list[RunTask]] = {}
    for task in tasks:
        done = completed_row(task)
        if done is not None:
            rows[task.index] = done
        else:
            todo.setdefault(task.key, []).append(task)
    distinct = [same[0] for same in todo.values()]
    print(f"{title}: {len(tasks)} runs, {len(rows)} already complete, {len(distinct)} to run"
          + (" (sequentially)" if workers == 0 and client is None and not scheduler else ""),
          file=sys.stderr)
    with ExitStack() as stack:
        if not distinct:
            results: Iterator[dict] = iter(())
        elif workers == 0 and client is None and not scheduler:
            results = _run_sequentially(distinct)
        else:
            client = client or _open_client(stack, workers, scheduler)
            link = _dashboard_link(client)
            if link:
                print(f"Dask dashboard: {link}", file=sys.stderr)
            results = _run_on_dask(distinct, client)
        bar = stack.enter_context(tqdm(total=len(tasks), initial=len(rows), unit="run", desc=title,
                                       disable=not progress, file=sys.stderr))
        for row in results:
            for task in todo[row["run_id"]]:
                rows[task.index] = {**row, "run": task.index, **task.columns}
            bar.update(len(todo[row["run_id"]]))
    return [rows[i] for i in sorted(rows)]
