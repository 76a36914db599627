"""Progress of the study (its calls), compare and simulate (their rides): plain lines off a
terminal (at most every 10 % or 30 s), one bar on a terminal that leaves nothing behind,
silence with --no-progress, and numbers that do not change with it."""
from __future__ import annotations

import io
import re
import subprocess
import sys
from types import SimpleNamespace

import pandas as pd
import pytest

from orchestrator import design
from orchestrator.problem import EvaluationSettings
from orchestrator.sim import tasks
from orchestrator.sim.evaluator import Evaluator
from orchestrator.sim.workers import GuardedPool, note
from orchestrator.study.progress import Progress, StudyProgress, duration_text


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


# ---- any unit: the rides of compare and simulate --------------------------------------------

def test_rides_are_shown_as_the_studys_calls_are_without_points():
    stream, clock = io.StringIO(), Clock()
    progress = Progress(40, "ride", "simulate", stream=stream, clock=clock)
    for _ in range(40):
        clock.now += 0.5
        progress.count(1)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 9
    assert lines[0] == "progress: 4/40 rides (10 %), 2 s elapsed, about 18 s left"
    assert not any("points" in line for line in lines)


def test_rides_on_a_terminal_are_one_bar_that_is_cleared_at_the_end():
    stream = Terminal()
    with Progress(20, "ride", "compare", stream=stream) as progress:
        for _ in range(20):
            progress.count(1)
        assert progress.overall.unit == "ride" and progress.overall.leave is False
    assert "progress:" not in stream.getvalue() and progress.overall.n == 20


def test_counts_after_the_end_show_nothing():
    stream, clock = io.StringIO(), Clock()
    progress = Progress(10, "ride", "compare", stream=stream, clock=clock)
    progress.close()
    clock.now += 60.0
    progress.count(5)
    assert stream.getvalue() == ""


class ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_stderr_stops_the_lines_not_the_work():
    progress = Progress(10, "ride", "compare", stream=ClosedPipe())
    for _ in range(10):
        progress.count(1)
    assert progress.done == 10 and not progress.enabled


def note_rides_then_stop(done, marker=None, note_rides=False):
    """A task noting its rides 1..done, as a point does until a ride fails; with a marker file,
    its first attempt kills its worker after 3 rides."""
    if marker is not None and not marker.exists():
        marker.write_text("tried")
        for ride in range(1, 4):
            note(ride)
        import os
        os._exit(3)
    for ride in range(1, done + 1):
        note(ride)
    return note_rides


def test_a_tasks_rides_are_counted_as_they_finish_and_to_the_end():
    counted = []
    with GuardedPool(1) as pool:
        future = tasks.submit_counting_rides(pool, counted.append, 5, note_rides_then_stop, 3)
        assert future.result() is True           # the task was asked to note its rides
    assert counted == [1, 1, 1, 2]               # its three rides, then the two it never rode


def test_a_task_run_again_after_a_lost_worker_never_counts_back(tmp_path):
    counted = []
    with GuardedPool(1) as pool:
        tasks.submit_counting_rides(pool, counted.append, 5, note_rides_then_stop, 5, tmp_path / "tried").result()
    assert counted == [1, 1, 1, 1, 1] and sum(counted) == 5


def test_a_callback_per_ride_changes_no_number(fmu_path, tmp_path):
    evaluator = Evaluator(EvaluationSettings(seeds=(1, 2, 3)), tmp_path / "terrain", fmu_path)
    try:
        x = design.parse("k1=4.4,b_RL=0.24")
        plain = evaluator.evaluate(x)
        seen = []
        followed = evaluator.evaluate(x, on_ride=lambda ride: seen.append(ride.seed))
    finally:
        evaluator.close()
    assert seen == [1, 2, 3]
    assert (followed.ground_following, followed.ride_comfort, followed.penalty) == \
        (plain.ground_following, plain.ride_comfort, plain.penalty)
    assert [r.steps for r in followed.rides] == [r.steps for r in plain.rides]


# ---- the commands, off a terminal ------------------------------------------------------------

def cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], capture_output=True,
                          text=True, timeout=600)


def progress_lines(stderr: str) -> list[str]:
    assert "\r" not in stderr and "\x1b" not in stderr
    return [line for line in stderr.splitlines() if line.startswith("progress: ")]


def with_and_without_progress(args, out, files):
    """stdout and the files (name -> frame) of the command run twice into out: with progress,
    then with --no-progress; and the progress lines of each."""
    runs = []
    for flags in ([], ["--no-progress"]):
        done = cli(*args, "--out", out, *flags)
        assert done.returncode == 0, done.stderr
        runs.append((done.stdout, {name: pd.read_csv(out / name) for name in files}, progress_lines(done.stderr)))
    return runs


def without_wall_times(frames: dict) -> dict:
    """The measured seconds differ run to run, whatever the progress."""
    return {name: frame.drop(columns=["wall_time"], errors="ignore") for name, frame in frames.items()}


@pytest.mark.slow
def test_simulate_over_many_seeds_reports_its_rides_and_prints_the_same_numbers(tmp_path):
    (stdout, files, lines), (quiet_stdout, quiet_files, quiet_lines) = with_and_without_progress(
        ["simulate", "--design", "k1=4.4,b_RL=0.24", "--seeds", "1-30", "--duration", "3"], tmp_path / "sim",
        ["scores.csv", "summary.csv", "telemetry.csv", "telemetry_summary.csv"])
    assert len(lines) >= 5 and quiet_lines == []
    assert lines[0].startswith("progress: 3/31 rides (10 %), ") and lines[-1].endswith(" left")
    table_row = re.compile(r"^(\s+\d+ .*(?:True|False)\s+\d+)\s+\S+$", re.MULTILINE)   # its last column: wall_time
    assert table_row.sub(r"\1", stdout) == table_row.sub(r"\1", quiet_stdout)
    assert len(table_row.findall(stdout)) == 30
    for name, frame in without_wall_times(files).items():
        pd.testing.assert_frame_equal(frame, without_wall_times(quiet_files)[name], check_exact=True)


@pytest.mark.slow
def test_compare_rescore_reports_its_rides_and_writes_the_same_numbers(tmp_path):
    tunings = tmp_path / "tunings.csv"
    pd.DataFrame([{"label": "default", **dict(zip(design.NAMES, design.DEFAULT))},
                  {"label": "soft", **dict(zip(design.NAMES, design.parse("k1=4.4,b_RL=0.24")))}]
                 ).to_csv(tunings, index=False)
    (stdout, files, lines), (quiet_stdout, quiet_files, quiet_lines) = with_and_without_progress(
        ["compare", tunings, "--rescore", "--seeds", "101-110", "--workers", "2"], tmp_path / "cmp",
        ["comparison.csv"])
    assert len(lines) >= 5 and quiet_lines == []
    assert lines[0].startswith("progress: 2/20 rides (10 %), ")
    assert stdout == quiet_stdout
    pd.testing.assert_frame_equal(files["comparison.csv"], quiet_files["comparison.csv"], check_exact=True)
