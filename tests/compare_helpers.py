"""compare as the command runs it: score the tunings, then write every file."""
from __future__ import annotations

from orchestrator.analysis import compare
from orchestrator.problem import TuningProblem
from orchestrator.reports import comparison


def run_compare(inputs, out_dir, settings=None, **options):
    """compare_tunings (on the given settings' problem, if any) and write_comparison."""
    problem = None if settings is None else TuningProblem(settings=settings)
    result = compare.compare_tunings(inputs, out_dir, problem=problem, **options)
    comparison.write_comparison(result)
    return result
