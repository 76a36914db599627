"""The scoring bench builds and measures the same runs as the FMU driver: a bench that no
longer links (a new FMU source it does not know) fails here, not on the next person to
run it."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from orchestrator import design, terrain
from orchestrator.evaluation import EvaluationSettings, Evaluator

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import evaluate as scoring_bench  # noqa: E402


def test_the_c_loop_builds_and_scores_the_drivers_runs(fmu_path, tmp_path):
    settings = EvaluationSettings(seeds=(1, 2), duration=2.0)
    tables = terrain.ensure_tables(settings.seeds, settings.terrain, tmp_path / "terrain")
    binary = scoring_bench.compile_c_loop(tmp_path)
    _, c_gf, c_rc, c_steps = scoring_bench.time_c_loop(binary, settings, tables.values(), 1)

    evaluator = Evaluator(settings, tmp_path / "terrain", fmu_path)
    try:
        point = evaluator.evaluate(design.DEFAULT)
    finally:
        evaluator.close()
    # The same model and integrator code: equal runs, means summed in another order.
    assert c_gf == pytest.approx(point.ground_following, rel=1e-12)
    assert c_rc == pytest.approx(point.ride_comfort, rel=1e-12)
    assert c_steps == sum(s.steps + s.rejected for s in point.seeds)
