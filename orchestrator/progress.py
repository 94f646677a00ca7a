"""Progress of a long loop, shown the way its output is read.

On a terminal a live tqdm bar redraws itself in place. When the output is a log file
or a CI log (not a terminal), redrawn frames would pile up as hundreds of
carriage-return lines, so a plain line is written instead every few percent or every
few seconds, whichever comes first: how far, the simulated time reached, the speed
and the time left.

    meter = progress_meter(n_steps, "step", "simulating", enabled=True,
                           time_per_unit_s=h, start_time_s=t0)
    for ...:
        meter.update(1)
    meter.close()
"""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO


def format_duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``1 h 02 min`` (for people reading a log)."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s" if seconds >= 10 else f"{seconds:.1f} s"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class NoProgress:
    """Shows nothing (progress disabled, or a loop too short to be worth it)."""

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


class TerminalProgress:
    """A live tqdm bar, for a terminal."""

    def __init__(self, total: int, unit: str, desc: str, stream: TextIO):
        from tqdm import tqdm

        self._bar = tqdm(total=total, unit=unit, unit_scale=True, desc=desc, leave=False, file=stream)

    def update(self, n: int = 1) -> None:
        self._bar.update(n)

    def close(self) -> None:
        self._bar.close()


class LogProgress:
    """Plain lines for a log: one each ``percent_step`` percent or ``interval_s``
    seconds of wall time, whichever comes first, and one when done. Never ``\\r``."""

    def __init__(self, total: int, unit: str, desc: str, stream: TextIO,
                 time_per_unit_s: float | None = None, start_time_s: float = 0.0,
                 percent_step: float = 10.0, interval_s: float = 30.0,
                 clock: Callable[[], float] = time.monotonic):
        self.total = max(int(total), 1)
        self.unit = unit
        self.desc = desc
        self.stream = stream
        self.time_per_unit_s = time_per_unit_s
        self.start_time_s = start_time_s
        self.percent_step = percent_step
        self.interval_s = interval_s
        self.clock = clock
        self.done = 0
        self.started = clock()
        self.last_line_at = self.started
        self.next_percent = percent_step
        self.closed = False

    def _simulated_time(self) -> str:
        if self.time_per_unit_s is None:
            return ""
        t = self.start_time_s + self.done * self.time_per_unit_s
        t_end = self.start_time_s + self.total * self.time_per_unit_s
        return f", t = {t:g} s of {t_end:g} s"

    def _write(self, now: float, final: bool = False) -> None:
        elapsed = now - self.started
        speed = self.done / elapsed if elapsed > 0 else 0.0
        percent = 100.0 * self.done / self.total
        head = f"{self.desc}: " if self.desc else ""
        if final:
            line = (f"{head}done, {self.done}/{self.total} {self.unit}{self._simulated_time()}"
                    f" in {format_duration(elapsed)} ({speed:.3g} {self.unit}/s)")
        else:
            eta = (self.total - self.done) / speed if speed > 0 else None
            line = (f"{head}{percent:3.0f}% ({self.done}/{self.total} {self.unit}){self._simulated_time()}"
                    f", {speed:.3g} {self.unit}/s, ETA "
                    + (format_duration(eta) if eta is not None else "unknown"))
        self.stream.write(line + "\n")
        self.stream.flush()
        self.last_line_at = now

    def update(self, n: int = 1) -> None:
        self.done = min(self.done + n, self.total)
        percent = 100.0 * self.done / self.total
        now = self.clock()
        if self.done >= self.total:
            return  # the closing line says it
        if percent >= self.next_percent or now - self.last_line_at >= self.interval_s:
            while self.next_percent <= percent:
                self.next_percent += self.percent_step
            self._write(now)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._write(self.clock(), final=True)


def progress_meter(total: int, unit: str = "step", desc: str = "", enabled: bool = True,
                   stream: TextIO | None = None, *, time_per_unit_s: float | None = None,
                   start_time_s: float = 0.0) -> NoProgress | TerminalProgress | LogProgress:
    """The progress display that suits ``stream`` (default: ``sys.stderr`` at call time):
    a live bar on a terminal, plain log lines otherwise, nothing when not ``enabled``.
    ``time_per_unit_s`` (e.g. the communication step) lets log lines say the simulated
    time reached."""
    if not enabled:
        return NoProgress()
    stream = sys.stderr if stream is None else stream
    is_terminal = getattr(stream, "isatty", None)
    if is_terminal is not None and is_terminal():
        try:
            return TerminalProgress(total, unit, desc, stream)
        except ImportError:  # tqdm missing: log lines still work
            pass
    return LogProgress(total, unit, desc, stream, time_per_unit_s=time_per_unit_s, start_time_s=start_time_s)
