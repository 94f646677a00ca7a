"""Progress display: a live bar on a terminal, plain lines in a log."""
from __future__ import annotations

import io
import re

from orchestrator.progress import LogProgress, NoProgress, TerminalProgress, format_duration, progress_meter


class TerminalStream(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_terminal_gets_a_live_bar_that_redraws_in_place():
    stream = TerminalStream()
    meter = progress_meter(1000, "step", "simulating", True, stream)
    assert isinstance(meter, TerminalProgress)
    for _ in range(10):
        meter.update(100)
    meter.close()
    text = stream.getvalue()
    assert "simulating" in text
    assert "\r" in text  # tqdm redraws its frame with carriage returns


def test_a_log_gets_plain_lines_every_ten_percent_never_carriage_returns():
    stream = io.StringIO()  # not a terminal
    clock = FakeClock()
    meter = LogProgress(30000, "step", "simulating", stream, time_per_unit_s=1e-3, start_time_s=0.0, clock=clock)
    for _ in range(200):  # the master updates 200 times per run
        clock.now += 0.02
        meter.update(150)
    meter.close()
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    # 10 %, 20 %, ... 90 % and the closing line: 10 lines, not 200 frames
    assert len(lines) == 10
    percents = [int(re.search(r"(\d+)%", line).group(1)) for line in lines[:-1]]
    assert percents == [10, 20, 30, 40, 50, 60, 70, 80, 90]
    # the time reached: 10 % of 30 000 steps of 1 ms is 3 s of simulated time
    assert "t = 3 s of 30 s" in lines[0]
    # speed: 1500 steps per 0.2 s of wall time
    assert "7.5e+03 step/s" in lines[0]
    # what is left at 10 %: 27 000 steps at 7500 step/s = 3.6 s
    assert "ETA 3.6 s" in lines[0]
    assert lines[-1].startswith("simulating: done, 30000/30000 step, t = 30 s of 30 s in 4.0 s")


def test_a_slow_run_gets_a_line_every_thirty_seconds_between_percent_marks():
    stream = io.StringIO()
    clock = FakeClock()
    meter = LogProgress(1000, "step", "", stream, clock=clock)
    for _ in range(50):  # 5 % in 100 s: no percent mark crossed
        clock.now += 2.0
        meter.update(1)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3  # at 30 s, 60 s, 90 s
    assert lines[0].startswith("  2% (15/1000 step)")
    assert "ETA 32 min 50 s" in lines[0]  # 985 steps at 0.5 step/s


def test_disabled_progress_writes_nothing():
    stream = TerminalStream()
    meter = progress_meter(1000, enabled=False, stream=stream)
    assert isinstance(meter, NoProgress)
    meter.update(500)
    meter.close()
    assert stream.getvalue() == ""


def test_durations_read_like_a_person_would_write_them():
    assert format_duration(3.64) == "3.6 s"
    assert format_duration(42.4) == "42 s"
    assert format_duration(185) == "3 min 05 s"
    assert format_duration(3725) == "1 h 02 min"


def test_a_run_logged_to_a_file_holds_a_few_plain_progress_lines(capsys):
    """The master's progress on stderr captured (not a terminal): a handful of lines."""
    from orchestrator import run
    run("paper2", stop_time_s=20.0, plots=False, progress=True)  # 20 000 steps: the display threshold
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = [line for line in err.splitlines() if line.startswith("simulating")]
    assert 2 <= len(lines) <= 11
    assert lines[-1].startswith("simulating: done, 20000/20000 step, t = 20 s of 20 s")
