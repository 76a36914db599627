"""A study's reports drawn side by side on worker processes are the reports of one process: the
same files, the CSV and Markdown byte for byte and the figures pixel for pixel; a failing
figure fails the report as it does in one process, and Ctrl-C stops the workers."""
from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from orchestrator import cli, design, limits
from orchestrator.problem import TuningProblem
from orchestrator.reports import drawing, write_reports
from orchestrator.sim.outcomes import PointResult
from orchestrator.study import sensitivity
from test_report import W10, run_id, synthetic_trace, write_study

INF = math.inf

# One weighting, three optimizers, two trials each (so Table 1 has tests and the study has data
# profiles); some calls fail.
SCORES = {
    (optimizer, W10, trial): [9.0 - trial - shift, 7.0 - shift, INF, 6.5 - 0.5 * trial - shift]
    for shift, optimizer in ((0.0, "ccd"), (0.3, "gps"), (0.6, "cma")) for trial in (0, 1)
}


def quadratic(centre):
    """A score for the sweeps: 2 + the squared distance to centre, as GF with RC 0."""
    def score(points):
        return [PointResult(design.as_vector(x), 2.0 + float(np.sum((np.asarray(x) - centre) ** 2)), 0.0, 0.0,
                            False, "", facts=limits.RideFacts.unknown(10.0), plausible=True) for x in points]
    return score


def a_study(directory):
    """A study with every kind of report: figures of runs and trials, a best's trace (hence its
    ride figures and telemetry sheet), the Pareto front, data profiles and a sweep."""
    write_study(directory, SCORES, budget=4)
    best = pd.read_csv(directory / "runs.csv").set_index("run_id").loc[run_id("cma", W10, 1)]
    x = np.array([best[name] for name in design.NAMES])
    (directory / "traces").mkdir()
    synthetic_trace(x, duration=0.5).to_csv(directory / "traces" / "best_w1-0_seed1.csv", index=False)
    tables = sensitivity.sweep_around({W10: x}, TuningProblem(), quadratic(x))
    for weights, rows in tables.items():
        sensitivity.write_table(sensitivity.csv_path(directory / "reports", weights), rows)
    return directory


def files(directory):
    """Every file of the study's reports and telemetry, by its path in the study."""
    return {p.relative_to(directory): p for folder in ("reports", "telemetry")
            for p in sorted((directory / folder).rglob("*")) if p.is_file()}


def pixels(path):
    with Image.open(path) as image:
        return np.asarray(image.convert("RGBA"))


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    """The same study reported in one process and on two workers: (folder, paths) of each."""
    study = a_study(tmp_path_factory.mktemp("study") / "one")
    shared = study.parent / "two"
    shutil.copytree(study, shared)
    return {1: (study, write_reports(study, workers=1)), 2: (shared, write_reports(shared, workers=2))}


def test_two_workers_write_the_files_of_one_process(reported):
    (one, one_paths), (two, two_paths) = reported[1], reported[2]
    assert [p.relative_to(one) for p in one_paths] == [p.relative_to(two) for p in two_paths]
    one_files, two_files = files(one), files(two)
    assert sorted(one_files) == sorted(two_files)
    names = {path.name for path in one_files}
    assert {"data_profiles.png", "pareto.png", "sensitivity_w1-0.png", "best_w1-0_seed1_damping.png",
            "telemetry.png", "telemetry.csv", "table1_tests.csv", "summary.md"} <= names
    for name, path in one_files.items():
        if path.suffix in (".csv", ".md"):
            assert path.read_bytes() == two_files[name].read_bytes(), name
        else:
            assert path.suffix == ".png"
            assert np.array_equal(pixels(path), pixels(two_files[name])), name


def test_every_path_returned_is_written_and_every_figure_is_in_the_summary(reported):
    directory, paths = reported[2]
    summary = (directory / "reports" / "summary.md").read_text()
    for path in paths:
        assert path.is_file() and path.stat().st_size > 0, path
        if path.suffix == ".png":
            assert f"({path.name})" in summary, path.name


def small_study(directory, broken_value=None):
    """A study of one weighting, three figures and a sweep, whose sweep's fourth value is
    broken_value if given."""
    write_study(directory, {key: v for key, v in SCORES.items() if key[2] == 0})
    x = np.array(design.DEFAULT)
    tables = sensitivity.sweep_around({W10: x}, TuningProblem(), quadratic(x))
    path = sensitivity.write_table(sensitivity.csv_path(directory / "reports", W10), tables[W10])
    if broken_value is not None:
        table = pd.read_csv(path)
        table["value"] = table["value"].astype(object)
        table.loc[3, "value"] = broken_value
        table.to_csv(path, index=False)
    return directory


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_bad_input_to_a_figure_is_one_error_line(tmp_path, capsys, workers):
    directory = small_study(tmp_path / "bad", broken_value="not a number")
    assert cli.main(["report", str(directory), "--workers", workers]) == 2
    said = capsys.readouterr().err.splitlines()     # after the count of the figures drawn before it, if any
    assert [line for line in said if not line.startswith("progress: report: ")] == [
        "error: could not convert string to float: 'not a number'"]
    assert not any("100 %" in line for line in said)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_bug_in_a_figure_is_raised_with_its_traceback(tmp_path, workers):
    directory = small_study(tmp_path / "bug")
    trace = synthetic_trace(design.DEFAULT).drop(columns=["yg"])
    (directory / "traces").mkdir()
    trace.to_csv(directory / "traces" / "best_w1-0_seed1.csv", index=False)
    with pytest.raises(KeyError, match=r"trace lacks column\(s\) \['yg'\]") as raised:
        write_reports(directory, workers=workers)
    if workers > 1:        # the worker's traceback is the cause: it names the figure that failed
        assert "in positions_figure" in str(raised.value.__cause__)


def test_the_workers_are_counted_from_one():
    assert isinstance(drawing.drawer(1), drawing.Inline)
    assert isinstance(drawing.drawer(2), drawing.FigurePool)
    assert isinstance(drawing.drawer(None), drawing.Inline if drawing.default_workers() == 1
                      else drawing.FigurePool)
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="whole number >= 1"):
            drawing.drawer(bad)


def test_report_workers_0_is_one_error_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["report", str(tmp_path), "--workers", "0"])
    assert exit_.value.code == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("error: argument --workers: must be at least 1, got 0")


def test_a_workers_warnings_and_errors_come_back_in_the_order_submitted():
    with drawing.FigurePool(2) as pool:
        pool.submit(warnings.warn, "first, from a worker")
        pool.submit(warnings.warn, "second, from a worker")
        with pytest.warns(UserWarning) as caught:
            pool.wait()
    assert [str(w.message) for w in caught] == ["first, from a worker", "second, from a worker"]
    with pytest.raises(ValueError, match="invalid literal"), drawing.FigurePool(2) as pool:
        pool.submit(int, "12")
        pool.submit(int, "not a number")
        pool.submit(math.sqrt, -1.0)        # a later failure is not the one reported
        pool.wait()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux only")
def test_beside_another_thread_the_workers_come_from_a_fork_server(tmp_path):
    """Forking a process that runs other threads could copy a lock one of them holds: the
    workers are forked from a fork server instead, which has imported the reports."""
    from orchestrator.reports.figures import plot_convergence
    if threading.active_count() == 1:           # (an earlier test may have left a thread behind)
        assert drawing._context().get_start_method() == "fork"
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, daemon=True)
    thread.start()
    try:
        assert drawing._context().get_start_method() == "forkserver"
        with drawing.FigurePool(2) as pool:
            pool.submit(plot_convergence, {"CCD": (np.arange(1, 4), np.array([3.0, 2.0, 2.0]))},
                        tmp_path / "convergence.png", "a figure drawn by a fork server's worker")
            pool.submit(warnings.warn, "from a fork server's worker")
            with pytest.warns(UserWarning, match="from a fork server's worker"):
                pool.wait()
    finally:
        stop.set()
        thread.join()
    assert (tmp_path / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_stops_the_workers_drawing_the_figures(reported, tmp_path):
    psutil = pytest.importorskip("psutil")
    directory = tmp_path / "study"
    shutil.copytree(reported[1][0], directory)
    shutil.rmtree(directory / "telemetry")
    for png in directory.rglob("*.png"):
        png.unlink()
    # In its own process group, with Ctrl-C's default action, as a terminal runs it.
    process = subprocess.Popen([sys.executable, "-m", "orchestrator", "report", str(directory), "--workers", "2"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 120
    workers = []
    while len(workers) < 2 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
        workers = psutil.Process(process.pid).children(recursive=True)
    assert len(workers) == 2, "the report drew no figure on workers"
    os.killpg(process.pid, signal.SIGINT)           # Ctrl-C reaches the whole process group
    out, err = process.communicate(timeout=60)
    assert (process.returncode, err) == (130, "interrupted\n")
    assert out == ""
    psutil.wait_procs(workers, timeout=10)
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]
