"""Stopping a run on SIGINT (Ctrl-C) or SIGTERM without losing what it recorded.

While :func:`stop_on_signals` is active, the first SIGINT or SIGTERM only records a
stop request; the master looks at it between chunks of steps (:func:`requested`),
ends the run there and the results recorded so far are written, marked INCOMPLETE
with the time reached. A second signal interrupts at once (KeyboardInterrupt).
Without it (a Python caller of :func:`orchestrator.run`), Ctrl-C raises
KeyboardInterrupt inside the stepping loop, which the master handles the same way.
"""
from __future__ import annotations

import contextlib
import signal
from typing import Iterator

#: exit status of a process ended by a signal, as a shell reports it: 128 + number
SIGNAL_EXIT_BASE = 128

_requested: list[int] = []  # the signal numbers received while stop_on_signals is active


def signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def requested() -> int | None:
    """The number of the signal that asked the run to stop, or None."""
    return _requested[0] if _requested else None


def _on_signal(number, frame) -> None:
    if _requested:  # asked twice: stop now
        raise KeyboardInterrupt
    _requested.append(number)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGINT and SIGTERM become stop requests for the run inside the block; the
    previous handlers are restored afterwards."""
    _requested.clear()
    previous = {number: signal.signal(number, _on_signal) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
