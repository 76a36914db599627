"""`simulate --sensitivity`: the sweeps of study/sensitivity.py around any design, on the
problem simulate scores it on, through a pool of workers like a study's. The sweeps of all
the weightings share their points (the design is the same), so each is scored once; the
design itself, already scored by simulate, is not scored again.

reports/sensitivity.py writes and draws what this computes.
"""
from __future__ import annotations

from pathlib import Path

from ..problem import TuningProblem
from ..sim.outcomes import PointResult
from ..study import sensitivity


def sweep_design(x, problem: TuningProblem, weightings, terrain_dir: str | Path, fmu_path=None,
                 workers: int | None = None, scored: PointResult | None = None) -> dict[tuple, list[dict]]:
    """weights -> the rows of sensitivity_<weighting>.csv around x, for each of weightings;
    scored: x's own result, if simulate has it."""
    from ..sim import tasks     # here, not above: this module loads without fmpy
    known = {sensitivity.design_key(scored.x): scored} if scored is not None else {}
    with tasks.make_pool(problem.settings, terrain_dir, fmu_path, workers) as pool:
        return sensitivity.sweep_around({tuple(w): x for w in weightings}, problem,
                                        lambda points: tasks.evaluate_points(pool, points), known)
