"""What the command line does when things go wrong: every expected failure is one `error:`
line naming what failed and exit status 2, Ctrl-C is `interrupted` and 130, and a write that
fails mid-study loses nothing already saved.

Tests run as root, where permissions stop nothing: failures are injected (a writer raising
OSError, os.write failing on one file, /dev/full as a file target) instead."""
from __future__ import annotations

import errno
import os
import pathlib
import subprocess
import sys

import pandas as pd
import pytest

from orchestrator.analysis import compare
from orchestrator.reports import comparison
from orchestrator.study import results
from orchestrator.analysis import simulate
from orchestrator.reports import simulation
from orchestrator.problem import TuningProblem
from orchestrator.sim.outcomes import failed_point
from orchestrator import cli, design, reports, terrain
from orchestrator.reports import writer


def run_cli(capsys, *argv):
    """Exit status and stderr lines of the command line, run in this process."""
    try:
        status = cli.main([str(a) for a in argv])
    except SystemExit as exit_:               # argparse's usage errors
        status = exit_.code
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped main()")
    return status, capsys.readouterr().err.splitlines()


def one_error_line(capsys, *argv, banner_lines=0) -> str:
    """The single `error:` line a failing command prints (after `run`'s banner, if any)."""
    status, lines = run_cli(capsys, *argv)
    assert status == 2, lines
    assert len(lines) == banner_lines + 1, lines
    assert lines[-1].startswith("error: ") and "Traceback" not in "\n".join(lines)
    return lines[-1]


def oserror(number, filename=None):
    return OSError(number, os.strerror(number), *([filename] if filename else []))


def raising(error):
    def fail(*args, **kwargs):
        raise error
    return fail


def tunings_csv(tmp_path):
    path = tmp_path / "tunings.csv"
    pd.DataFrame([dict(zip(design.NAMES, design.DEFAULT))]).to_csv(path, index=False)
    return path


def empty_study(tmp_path):
    directory = tmp_path / "study"
    directory.mkdir()
    (directory / "evaluations.csv").write_text(",".join(results.EVALUATION_COLUMNS) + "\n")
    return directory


# --------------------------------------------------------------------------- paths given by the user

def test_config_that_is_a_directory(capsys, tmp_path):
    line = one_error_line(capsys, "run", "--config", tmp_path)
    assert line == f"error: cannot read config file '{tmp_path}': Is a directory; give a readable TOML file"


def test_config_that_cannot_be_read(capsys, tmp_path, monkeypatch):
    path = tmp_path / "study.toml"
    path.write_text("[study]\n")
    real_open = open

    def open_refusing_the_config(file, *args, **kwargs):
        if str(file) == str(path):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(file))
        return real_open(file, *args, **kwargs)
    monkeypatch.setattr("builtins.open", open_refusing_the_config)
    line = one_error_line(capsys, "run", "--config", path)
    assert f"cannot read config file '{path}': Permission denied" in line


def test_output_dir_that_is_a_file(capsys, tmp_path):
    blocker = tmp_path / "results"
    blocker.write_text("")
    line = one_error_line(capsys, "run", "--quick", "--out", blocker)
    assert line.startswith(f"error: cannot use '{blocker / 'quick'}': Not a directory; part of that path is a file")


def test_output_dir_that_cannot_be_written(capsys, tmp_path, monkeypatch):
    target = tmp_path / "locked" / "quick"
    real_mkdir = pathlib.Path.mkdir

    def mkdir_refused_in_locked(self, *args, **kwargs):
        if "locked" in self.parts:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return real_mkdir(self, *args, **kwargs)
    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir_refused_in_locked)
    line = one_error_line(capsys, "run", "--quick", "--out", tmp_path / "locked")
    assert line == (f"error: cannot use '{target}': Permission denied; "
                    "check its permissions, or choose another location")


def test_compare_out_that_is_a_file(capsys, tmp_path):
    blocker = tmp_path / "out.txt"
    blocker.write_text("")
    line = one_error_line(capsys, "compare", tunings_csv(tmp_path), "--out", blocker)
    assert line.startswith(f"error: cannot use '{blocker}': File exists; a file of that name is in the way")


def test_terrain_speed_zero_is_a_usage_error(capsys, tmp_path):
    line = one_error_line(capsys, "terrain", "--seed", "1", "--speed", "0", "--out", tmp_path / "t.csv")
    assert line.startswith("error: argument --speed: must be a finite number > 0, got 0")
    assert not (tmp_path / "t.csv").exists()


def test_terrain_out_that_is_a_directory(capsys, tmp_path):
    line = one_error_line(capsys, "terrain", "--seed", "1", "--out", tmp_path)
    assert line == f"error: cannot use '{tmp_path}': Is a directory; that is a folder: give a file name"


def test_terrain_out_on_a_full_disk(capsys):
    line = one_error_line(capsys, "terrain", "--seed", "1", "--duration", "0.1", "--out", "/dev/full")
    assert line == ("error: cannot write '/dev/full': No space left on device; "
                    "free some disk space and run again")


def test_report_into_a_full_disk_names_the_reports_folder(capsys, tmp_path, monkeypatch):
    directory = empty_study(tmp_path)
    monkeypatch.setattr(writer, "_write", raising(oserror(errno.ENOSPC)))   # a write naming no file
    line = one_error_line(capsys, "report", directory)
    assert line.startswith(f"error: cannot write '{directory / 'reports'}': No space left on device")


def test_report_whose_reports_folder_is_a_file(capsys, tmp_path):
    directory = empty_study(tmp_path)
    (directory / "reports").write_text("")
    line = one_error_line(capsys, "report", directory)
    assert line.startswith(f"error: cannot use '{directory / 'reports'}': File exists")


@pytest.mark.slow
def test_simulate_into_a_full_disk_names_the_output_folder(capsys, tmp_path, monkeypatch, fmu_path):
    monkeypatch.setattr(pd.DataFrame, "to_csv", raising(oserror(errno.ENOSPC)))
    out = tmp_path / "sim"
    line = one_error_line(capsys, "simulate", "--seeds", "1", "--trace-seeds", "1", "--duration", "0.2",
                          "--out", out, "--fmu", fmu_path, "--no-progress")   # the error is then the only line
    assert line.startswith(f"error: cannot write '{out}': No space left on device")


# --------------------------------------------------------------------------- designs

@pytest.mark.parametrize("given, reason", [
    ("k1=-1", "k1 = -1 must be > 0"),
    ("v_cross_C=0.5", "v_cross_C = 0.5 must be < 0"),
])
def test_simulate_refuses_an_unphysical_design(capsys, tmp_path, given, reason):
    out = tmp_path / "sim"
    line = one_error_line(capsys, "simulate", "--design", given, "--out", out)
    assert line == f"error: unphysical design, not simulated: {reason}"
    assert not out.exists()


def test_simulate_report_lists_only_what_it_wrote():
    point = design.DEFAULT
    failed = simulate.SimulationReport(failed_point(point, "seed 1: gave up"), TuningProblem(), {}, {}, {})
    text = simulation.format_report(failed, pathlib.Path("out"))
    assert text.splitlines()[-1] == "written to out/ (scores.csv, summary.csv)"


# --------------------------------------------------------------------------- Ctrl-C

@pytest.mark.parametrize("command, module, function", [
    (["terrain", "--seed", "1", "--out", "t.csv"], terrain, "write_table"),
    (["simulate"], simulate, "simulate_design"),
    (["report", "somewhere"], reports, "write_reports"),
    (["compare", "somewhere"], compare, "compare_tunings"),
])
def test_ctrl_c_is_one_line_and_status_130(capsys, monkeypatch, command, module, function):
    monkeypatch.setattr(module, function, raising(KeyboardInterrupt()))
    assert run_cli(capsys, *command) == (130, ["interrupted"])


# --------------------------------------------------------------------------- the study's CSV log

def fail_writes_to(name, number, after, partial):
    """os.write failing on the file `name` once `after` writes to it succeeded, with `number`
    and naming no file, as the OS does; if `partial`, a short write of half the data first."""
    real_write, done = os.write, []

    def write(fd, data):
        if not os.readlink(f"/proc/self/fd/{fd}").endswith(name):
            return real_write(fd, data)
        done.append(fd)
        if len(done) <= after:
            return real_write(fd, data)
        if partial and len(done) == after + 1:
            return real_write(fd, data[: len(data) // 2])
        raise oserror(number)
    return write


COLUMNS = ("call", "score")


def test_a_write_cut_short_is_taken_back(tmp_path, monkeypatch):
    path = tmp_path / "log.csv"
    log = results.CsvLog(path, COLUMNS)
    log.write({"call": 1, "score": 0.25})
    monkeypatch.setattr(os, "write", fail_writes_to("log.csv", errno.ENOSPC, after=0, partial=True))
    with pytest.raises(OSError) as error:
        log.write({"call": 2, "score": 0.125})
    assert error.value.errno == errno.ENOSPC and error.value.filename == str(path)
    monkeypatch.undo()
    log.write({"call": 3, "score": 0.5})
    log.close()
    assert path.read_bytes() == b"call,score\r\n1,0.25\r\n3,0.5\r\n"
    assert results.read_rows(path, COLUMNS) == [{"call": 1, "score": 0.25}, {"call": 3, "score": 0.5}]


def test_a_last_row_without_its_line_end_is_dropped(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("call,score\n1,0.25\n2,0.12")      # "2,0.125" cut short: parses, but is not whole
    assert results.read_rows(path, COLUMNS) == [{"call": 1, "score": 0.25}]


def test_a_failed_rewrite_keeps_the_old_file(tmp_path, monkeypatch):
    path = results.write_rows(tmp_path / "runs.csv", COLUMNS, [{"call": 1, "score": 0.25}])
    monkeypatch.setattr(results, "_format", raising(oserror(errno.ENOSPC)))
    with pytest.raises(OSError) as error:
        results.write_rows(path, COLUMNS, [{"call": 2, "score": 0.5}])
    assert error.value.filename == str(path)
    assert os.listdir(tmp_path) == ["runs.csv"]          # no partial file left behind
    assert results.read_rows(path, COLUMNS) == [{"call": 1, "score": 0.25}]


# --------------------------------------------------------------------------- a study whose disk fails

SMALL = """
[study]
name = "small"
output_dir = "{out}"
budget = 6
optimizers = ["gps"]
weightings = [[0.5, 0.5]]
fmu = "{fmu}"
workers = 1

[evaluation]
seeds = [1]
duration = 1.0
"""




@pytest.mark.parametrize("number, partial, message", [
    (errno.EROFS, False, "Read-only file system"),       # the study folder made read-only
    (errno.ENOSPC, True, "No space left on device"),     # disk full in the middle of a row
])
@pytest.mark.slow
def test_a_study_whose_writes_fail_loses_nothing_and_resumes(capsys, tmp_path, monkeypatch, fmu_path,
                                                             number, partial, message):
    config = tmp_path / "small.toml"
    config.write_text(SMALL.format(out=tmp_path / "results", fmu=fmu_path))
    directory = tmp_path / "results" / "small"
    evaluations = directory / "evaluations.csv"
    monkeypatch.setattr(os, "write", fail_writes_to("evaluations.csv", number, after=3, partial=partial))
    line = one_error_line(capsys, "run", "--config", config, "--no-progress", banner_lines=1)
    assert line.startswith(f"error: cannot write '{evaluations}': {message}")
    assert line.endswith("continue with `run --resume <study folder>`")
    monkeypatch.undo()

    assert evaluations.read_text().endswith("\n")                 # no half row
    saved = pd.read_csv(evaluations)
    assert saved["call"].tolist() == [1, 2, 3]

    status, lines = run_cli(capsys, "run", "--resume", directory, "--no-progress")
    assert status == 0, lines
    resumed = pd.read_csv(evaluations)
    assert resumed["call"].tolist() == [1, 2, 3, 4, 5, 6]
    kept = list(design.NAMES) + ["score"]
    pd.testing.assert_frame_equal(resumed.loc[:2, kept], saved[kept])


@pytest.mark.parametrize("section, message", [
    ("[constraints]\nbounds.k9 = [1.0, 2.0]\n", "constraints.bounds.k9: unknown parameter 'k9'"),
    ("[constraints]\nbounds.k2 = [131.0, 46.0]\n", "constraints.bounds.k2 = [131.0, 46.0]: lo must be below hi"),
    ("[constraints]\nmax_bottom_outs = -2\n", "constraints.max_bottom_outs must be >= 0, got -2"),
    ("[plausibility]\nsag_percent = [30.0]\n", "plausibility.sag_percent must be a range [lo, hi]"),
])
def test_a_bad_limit_stops_the_run_before_anything_runs(capsys, tmp_path, section, message):
    config = tmp_path / "bad.toml"
    config.write_text(f'[study]\noutput_dir = "{tmp_path / "out"}"\n{section}')
    line = one_error_line(capsys, "run", "--config", config)
    assert message in line
    assert not (tmp_path / "out").exists()          # nothing was created, let alone simulated


@pytest.mark.parametrize("argv, message", [
    (["--hyperparameters", "best"], "error: optimizers.hyperparameters = 'best' is not a preset; "
                                    "choose one of paper, tuned"),
    (["--hyperparameters", "tuned", "--resume", "x"], "drop --config, --quick, --budget, --trials, "
                                                     "--hyperparameters and --name"),
])
def test_a_bad_preset_is_one_line_listing_the_presets(capsys, tmp_path, argv, message):
    line = one_error_line(capsys, "run", "--out", tmp_path / "out", *argv)
    assert line.startswith("error: ") and message in line
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- what a message quotes

def test_a_nul_byte_in_a_design_cell_is_named_not_echoed(capsys, tmp_path):
    path = tmp_path / "nul.csv"
    path.write_bytes(b",".join(n.encode() for n in design.NAMES) + b"\n4.4,1\x001,0.24,1,1,1,2,-2\n")
    line = one_error_line(capsys, "simulate", "--from-csv", path, "--out", tmp_path / "out")
    assert "\x00" not in line
    assert "column k2: the cell has '1\\x001' (it holds a NUL byte" in line


def test_a_nul_byte_in_a_profile_is_named(tmp_path):
    path = tmp_path / "profile.csv"
    path.write_bytes(b"0,0\n1,1\x002\n")
    with pytest.raises(ValueError, match=r"height '1\\x002' \(it holds a NUL byte") as error:
        terrain.measured.read_profile(str(path))
    assert "\x00" not in str(error.value)


def test_report_of_a_folder_that_is_no_study_advises_a_command_that_works(capsys, tmp_path):
    line = one_error_line(capsys, "report", tmp_path)
    advice = line.split("`")[1]
    assert advice == "python -m orchestrator run [--config F]"
    parser = cli.build_parser()          # the advice parses, with and without its option
    assert parser.parse_args(["run", "--config", "F"]).config == "F"
    assert parser.parse_args(["run"]).handler is cli.command_run


# --------------------------------------------------------------------------- a reader that goes away

def test_a_closed_pipe_ends_run_quietly_and_the_rows_resume(tmp_path, fmu_path):
    """`run ... 2>&1 | head -2`: the command stops with 141 (128 + SIGPIPE) and writes nothing
    more; the rows it saved resume to the whole study."""
    config = tmp_path / "small.toml"
    config.write_text(SMALL.format(out=tmp_path, fmu=fmu_path))
    reader = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "--config", str(config)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    first = reader.stdout.readline()
    reader.stdout.close()                   # what `head -1` does once it has its line
    assert reader.wait(timeout=600) == 141
    assert first.startswith(b"study ")
    status = cli.main(["run", "--resume", str(tmp_path / "small"), "--no-progress", "--no-report"])
    assert status == 0
    assert len(results.read_rows(tmp_path / "small" / "evaluations.csv", results.EVALUATION_COLUMNS)) == 6
