"""Every fuzz target builds with sanitizers, replays its corpus and its crash corpus (the
inputs of past bugs) cleanly, and survives a short seeded fuzzing run."""
from __future__ import annotations

import pytest

from . import run_fuzz

pytestmark = pytest.mark.slow     # whole studies, sanitizers, valgrind, fuzzing, kill loops, Dask

TARGETS = run_fuzz.targets()
RUNS = 20000  # mutated inputs per target: a fixed count and seed, so the test is repeatable


def test_the_expected_targets_are_found():
    assert {"terrain_table", "resource_uri", "fmu_state"} <= set(TARGETS)


@pytest.fixture(scope="module")
def executables(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fuzz")
    return {target: run_fuzz.build(target, directory / target) for target in TARGETS}


@pytest.mark.parametrize("target", TARGETS)
def test_corpus_and_crashes_replay_cleanly(executables, target, tmp_path):
    result = run_fuzz.run(target, executables[target], crash_dir=tmp_path)
    assert result.ok, result.output[-4000:]
    replayed = sum(1 for d in (run_fuzz.corpus_dir(target), run_fuzz.crashes_dir(target))
                   if d.is_dir() for f in d.iterdir() if f.is_file() and not f.name.startswith("."))
    assert replayed > 0 and result.executions >= replayed


@pytest.mark.parametrize("target", TARGETS)
def test_a_short_fuzzing_run_finds_nothing(executables, target, tmp_path):
    result = run_fuzz.run(target, executables[target], runs=RUNS, seed=1, crash_dir=tmp_path)
    assert result.ok, result.output[-4000:]
    assert result.executions >= RUNS
    assert not any(tmp_path.iterdir()), "crash inputs were saved"
