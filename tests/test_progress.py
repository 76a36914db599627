"""A study's progress: plain lines off a terminal (at most every 10 % of the calls or 30 s),
one bar on a terminal that leaves nothing behind, and silence with --no-progress."""
from __future__ import annotations

import io
import subprocess
import sys
from types import SimpleNamespace

import pytest

from orchestrator.study.progress import StudyProgress, duration_text


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


def runs(count):
    return {f"run{i}": SimpleNamespace(search=SimpleNamespace(calls=0, best_f=1.0), spec=SimpleNamespace(run_id=f"run{i}"))
            for i in range(count)}


def test_off_a_terminal_a_line_every_tenth_of_the_calls():
    stream, clock = io.StringIO(), Clock()
    progress = StudyProgress(runs(2), 50, stream=stream, clock=clock)    # 100 calls
    for _ in range(99):
        clock.now += 0.01
        progress.simulated(0.01)
        progress.count(1)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 9 and lines[0].startswith("progress: 10/100 calls (10 %), 10 points simulated")
    assert all("elapsed, about" in line and line.endswith("left") for line in lines)
    assert "\r" not in stream.getvalue() and "\x1b" not in stream.getvalue()


def test_off_a_terminal_a_slow_study_still_says_something_every_30_seconds():
    stream, clock = io.StringIO(), Clock()
    progress = StudyProgress(runs(1), 1000, stream=stream, clock=clock)
    for _ in range(5):
        clock.now += 31.0
        progress.count(1)
    assert len(stream.getvalue().splitlines()) == 5


def test_no_progress_is_silent():
    stream = Terminal()
    progress = StudyProgress(runs(2), 10, enabled=False, stream=stream)
    for _ in range(20):
        progress.count(1)
    progress.close()
    assert stream.getvalue() == ""


def test_on_a_terminal_one_bar_that_is_cleared_at_the_end():
    stream = Terminal()
    progress = StudyProgress(runs(3), 10, stream=stream)
    assert progress.overall is not None and progress.bars == {}
    for _ in range(30):
        progress.count(1)
    progress.close()
    assert not stream.getvalue().startswith("progress:")
    assert progress.overall.leave is False


def test_run_bars_on_request():
    progress = StudyProgress(runs(3), 10, stream=Terminal(), run_bars=True)
    assert len(progress.bars) == 3 and all(bar.leave is False for bar in progress.bars.values())
    progress.close()


@pytest.mark.parametrize("seconds, text", [(42.4, "42 s"), (185, "3 min 5 s"), (3725, "1 h 02 min")])
def test_durations_read_as_people_say_them(seconds, text):
    assert duration_text(seconds) == text


@pytest.mark.slow
def test_a_quick_study_logged_to_a_file_reports_its_progress(tmp_path):
    log = tmp_path / "log"
    with open(log, "w") as out:
        done = subprocess.run([sys.executable, "-m", "orchestrator", "run", "--quick", "--out", str(tmp_path)],
                              stdout=out, stderr=subprocess.STDOUT, timeout=600)
    assert done.returncode == 0
    text = log.read_text()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0].startswith(f"study {tmp_path}/quick:")
    assert sum(line.startswith("progress: ") for line in lines[1:-1]) >= 3
    assert any(line.startswith("writing the reports") for line in lines)
    assert any(line.startswith("reports written in") for line in lines)
