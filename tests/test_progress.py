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

from helpers import cli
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


def timed_lines(command) -> tuple[int, list[tuple[float, str]]]:
    """A command's exit status and its output lines (stdout and stderr), each with the time it came."""
    import time
    started = time.monotonic()
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = [(time.monotonic() - started, line.rstrip("\n")) for line in child.stdout]
    return child.wait(timeout=600), lines


@pytest.mark.slow
def test_a_quick_study_logged_to_a_file_reports_its_progress_to_100_percent(tmp_path):
    status, timed = timed_lines([sys.executable, "-m", "orchestrator", "run", "--quick", "--out", str(tmp_path)])
    assert status == 0
    lines = [line for _, line in timed]
    assert not any("\r" in line or "\x1b" in line for line in lines)
    assert lines[0].startswith(f"study {tmp_path}/quick:")
    finished = next(i for i, line in enumerate(lines) if line.startswith("finished in"))
    calls_done = next(i for i, line in enumerate(lines) if line.startswith("progress: 1260/1260 calls (100 %)"))
    finishing = [line for line in lines[calls_done + 1:finished] if line.startswith("progress: finishing: ")]
    assert len(finishing) >= 3 and all(line.startswith("progress: finishing: ") for line in lines[calls_done + 1:finished])
    assert "(100 %)" in lines[finished - 1] and lines[finished - 1].endswith("elapsed, done")
    gaps = [later - earlier for (earlier, _), (later, _) in zip(timed, timed[1:finished + 1])]
    assert max(gaps) < 30.0, "a silent stretch longer than the promised 30 s"
    assert any(line.startswith("writing the reports") for line in lines)
    report_lines = [line for line in lines if line.startswith("progress: report: ")]
    assert report_lines and "(100 %)" in report_lines[-1]
    assert any(line.startswith("reports written in") for line in lines)


def test_the_last_line_is_100_percent_once_the_work_is_done_and_only_then():
    stream, clock = io.StringIO(), Clock()
    with Progress(40, "ride", "simulate", stream=stream, clock=clock) as progress:
        for _ in range(40):
            clock.now += 0.5
            progress.count(1)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1] == "progress: 40/40 rides (100 %), 20 s elapsed, done"
    stopped = io.StringIO()
    with Progress(40, "ride", "simulate", stream=stopped, clock=clock) as progress:
        progress.count(39)                  # e.g. Ctrl-C: no 100 % line
    assert "100 %" not in stopped.getvalue()


def test_a_phase_names_itself_and_its_total_grows_with_the_work_it_finds():
    stream, clock = io.StringIO(), Clock()
    with Progress(10, "point", "finishing", stream=stream, clock=clock, phase=True) as progress:
        progress.expect(10)                 # within the estimate: no growth
        assert progress.total == 10
        progress.count(10)
        progress.expect(5)                  # a bisection round beyond it
        assert progress.total == 15
        progress.count(5)
        progress.grow(2)                    # submitted while others are under way
        progress.count(1)
        progress.complete()
    lines = stream.getvalue().splitlines()
    assert all(line.startswith("progress: finishing: ") for line in lines)
    assert lines[-1].startswith("progress: finishing: 17/17 points (100 %)")


def test_report_counts_its_figures_and_no_progress_silences_it(tmp_path, monkeypatch, capsys):
    from orchestrator import cli
    from orchestrator.reports import writer

    def fake_write_all(study, out, rank_method, drawer):
        with drawer:
            for _ in range(4):
                drawer.submit(lambda: None)
            drawer.wait()
        return []
    monkeypatch.setattr(writer, "load_study", lambda directory: SimpleNamespace(directory=tmp_path))
    monkeypatch.setattr(writer, "_write_all", fake_write_all)
    assert cli.main(["report", str(tmp_path), "--workers", "1"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("progress: report: 4/4 figures (100 %)")
    assert cli.main(["report", str(tmp_path), "--workers", "1", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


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
    tables = [line for line in lines if line.startswith("progress: terrain: ")]    # its start-up, counted
    assert lines[:len(tables)] == tables and tables[0].startswith("progress: terrain: 3/30 tables (10 %), ")
    assert tables[-1].startswith("progress: terrain: 30/30 tables (100 %), ")
    rides = lines[len(tables):]
    assert rides[0].startswith("progress: 3/31 rides (10 %), ") and rides[-1].startswith("progress: 31/31 rides (100 %)")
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
