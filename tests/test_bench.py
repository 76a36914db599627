"""The scoring bench builds and measures the same runs as the FMU driver: a bench that no
longer links (a new FMU source it does not know) fails here, not on the next person to
run it. The optimizer bench is run on a tiny setting: its table, its checks and the docs
section it rewrites."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from orchestrator import design, terrain
from orchestrator.problem import EvaluationSettings
from orchestrator.sim.evaluator import Evaluator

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
    assert c_steps == sum(s.steps + s.rejected for s in point.rides)


# --- bench/optimizers.py: the optimizer benchmark and its table in docs/optimizers.md ----------
def _load_optimizer_bench():
    # By file, under its own name: a plain "import optimizers" could meet tests/optimizers/.
    import importlib.util
    path = Path(__file__).resolve().parent.parent / "bench" / "optimizers.py"
    spec = importlib.util.spec_from_file_location("bench_optimizers", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


optimizer_bench = _load_optimizer_bench()
TINY = ["--budget", "60", "--seeds", "2", "--dims", "2", "--functions", "sphere,rastrigin"]
SOLVER_COLUMNS = [f"{name} {preset}" for name in ("CCD", "GPS", "NMS", "ASA", "CMA", "PSO", "Firefly")
                  for preset in ("paper", "tuned")] + ["pycma", "scipy NM"]


def _docs_table(text: str) -> tuple[list[str], list[list[str]]]:
    section = text[text.index(optimizer_bench.BEGIN):text.index(optimizer_bench.END)]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in section.splitlines() if line.startswith("|")]
    header, separator, body = rows[0], rows[1], rows[2:]
    assert all(set(c) <= set("-:") for c in separator)
    return header, body


def test_the_optimizer_bench_writes_its_table_between_the_markers_only(tmp_path, capsys):
    docs = tmp_path / "optimizers.md"
    optimizer_bench.main(TINY + ["--write-docs", "--docs", str(docs), "--json", str(tmp_path / "raw.json")])
    printed = capsys.readouterr().out
    assert all(column in printed for column in SOLVER_COLUMNS)
    first = docs.read_text(encoding="utf-8")
    assert first.startswith("# Optimizer benchmark")  # created with its header

    header, body = _docs_table(first)
    assert header == ["problem", "n", "f(x0)"] + SOLVER_COLUMNS
    assert [(r[0], r[1]) for r in body] == [("sphere", "2"), ("Rastrigin", "2")]
    medians = [{h: float(c) for h, c in zip(header[2:], r[2:])} for r in body]  # every number parses
    assert "python bench/optimizers.py --budget 60 --seeds 2 --dims 2 --functions sphere,rastrigin" in first
    assert "tuned CMA / pycma" in first and "paper NMS / scipy NM" in first and "tuned NMS / scipy NM" in first
    assert "Lowest median per problem" in first

    # The bench is right about what it measures: on the sphere nobody ends above the start,
    # and the paper's Nelder-Mead is scipy's from the same simplex (the same calls, to round-off).
    sphere = medians[0]
    assert sphere["f(x0)"] > 1
    assert all(sphere[s] <= sphere["f(x0)"] for s in SOLVER_COLUMNS)
    raw = json.loads((tmp_path / "raw.json").read_text())
    best = {(r["problem"], r["solver"], r["seed"]): r["best"] for r in raw["results"]}
    assert len(best) == 2 * len(SOLVER_COLUMNS) * 2
    for seed in range(2):
        assert best["sphere", "NMS paper", seed] == pytest.approx(best["sphere", "scipy NM", seed], rel=1e-9)
    f_x0 = optimizer_bench.make_problem("sphere", 2)(optimizer_bench.DEFAULT[:2])
    assert f_x0 == pytest.approx(math.e**2 * (2.0**2 + 2.0**2))  # x_star = x0 - e * step
    assert all(r["calls"] <= 60 for r in raw["results"])

    # A rewrite replaces the section and nothing else; the same flags give the same text.
    before, after = "# My notes\n\nkept above\n\n", "\n\nkept below, untouched\n"
    start, stop = first.index(optimizer_bench.BEGIN), first.index(optimizer_bench.END) + len(optimizer_bench.END)
    docs.write_text(before + first[start:stop].replace("| sphere |", "| stale |") + after, encoding="utf-8")
    optimizer_bench.main(TINY + ["--write-docs", "--docs", str(docs)])
    second = docs.read_text(encoding="utf-8")
    assert second == before + first[start:stop] + after


# --- bench/tolerance.py and bench/study.py: the solver versions' convergence study and timing --
def _load_bench(name: str):
    import importlib.util
    path = Path(__file__).resolve().parent.parent / "bench" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow     # a reference ride at rtol 1e-10 on 20 seeds, and 7 tolerances
def test_the_tolerance_bench_chooses_by_its_rule_and_keeps_the_docs_prose(tmp_path, monkeypatch, capsys):
    bench = _load_bench("tolerance")
    docs = tmp_path / "tolerance.md"
    docs.write_text("# Prose above\n\n" + bench.BEGIN + "stale\n" + bench.END + "\nprose below\n")
    monkeypatch.setattr(sys, "argv", ["tolerance.py", "--designs", "default", "--markdown", str(docs)])
    results, summaries, choice = bench.main()
    text = docs.read_text()
    assert text.startswith("# Prose above\n\n" + bench.BEGIN) and text.endswith(bench.END + "\nprose below\n")
    assert "stale" not in text and "| default | reference |" in text
    assert all(f"| {bench.label(s)} |" in text for s in (bench.BASELINE, *bench.CANDIDATES))
    # The chosen tolerance meets the rule and every looser one breaks it.
    def meets(s):
        return bench.loses_nothing(results[s], summaries[s], results[bench.BASELINE], summaries[bench.BASELINE])
    assert choice is not None and meets(choice)
    assert not any(meets(s) for s in bench.CANDIDATES if s.rtol > choice.rtol)
    assert f"Version 2's default: rtol {choice.rtol:g}" in capsys.readouterr().out


@pytest.mark.slow     # two small studies
def test_the_study_bench_times_both_versions(tmp_path):
    bench = _load_bench("study")
    results = {v: bench.run_study(tmp_path / f"v{v}", 1, 2, v) for v in (1, 2)}
    for version, result in results.items():
        assert result["settings"].solver.version == version and result["calls"] == 21
        assert 0 < result["simulated"] <= result["calls"] and result["wall"] > 0
        assert bench.attempts_per_ride(result, sample=2) > 100
