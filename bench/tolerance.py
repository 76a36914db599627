"""Convergence study behind each solver version's default tolerance.

Scores nine designs (the paper's default, a stiff and a soft tuning, light damping, the
paper's three reported optima, and the top-out and soft-tire designs of the event tests)
over the 20 terrain seeds against a converged reference (solver version 2 at rtol 1e-10,
abs_tol 1e-12): version 1 at its default rtol 1e-5, and version 2 at a range of tolerances.

The rule for version 2's default: the cheapest tolerance at which version 2 loses no
accuracy against version 1 at its 1e-5, an error below 3e-5 counting as none: every
design's 20-seed GF and RC within max(version 1's error, 3e-5) of the reference, and the
geometric mean over every ride of the relative error of GF, and that of RC, within
max(version 1's, 3e-5). It also prints how far the events that a limit judges are from the
reference's, and paper seed 1 of the event tests' three designs.

    python bench/tolerance.py [--markdown docs/tolerance.md] [--designs default,soft]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator import design  # noqa: E402
from orchestrator.problem import DEFAULT_RTOL, EvaluationSettings, SolverSettings  # noqa: E402
from orchestrator.sim.evaluator import Evaluator  # noqa: E402

DESIGNS = {
    "default": "",
    "stiff": "k1=12,k2=80,b_RH=2,b_RL=2,b_CL=2,b_CH=2",
    "soft": "k1=3,k2=10,b_RH=0.4,b_RL=0.4,b_CL=0.4,b_CH=0.4",
    "light damping": "b_RH=0.25,b_RL=0.25,b_CL=0.25,b_CH=0.25",
    "paper CCD [1,0]": "9.3482,52448.7,0.929493,1.3534,1.29536,1.18824,2.22229,-0.629508",
    "paper CMA [.5,.5]": "4.39099,26.2983,0.419942,0.236607,0.713198,0.639914,2.73297,-5.30933",
    "paper GPS [0,1]": "3.55062,27.4778,0.51524,0.203226,0.677425,0.286786,1.99681,-5.00467",
    "top-out": "k1=20,b_RL=0.1,b_RH=0.1",
    "soft tire": "k1=2.5,k2=3,b_RH=0.3,b_RL=0.3,b_CL=0.3,b_CH=0.3",
}
EVENT_DESIGNS = ("default", "top-out", "soft tire")      # the event tests' designs, on seed 1
REFERENCE = SolverSettings(version=2, rtol=1e-10, abs_tol=1e-12)
BASELINE = SolverSettings(version=1, rtol=DEFAULT_RTOL[1])
CANDIDATES = tuple(SolverSettings(version=2, rtol=r) for r in (1e-4, 5e-5, 4e-5, 3e-5, 2e-5, 1e-5))
FLOOR = 3e-5          # an error below it counts as no loss
COUNTS = ("rim_strikes", "bottom_outs", "top_outs")


def label(solver: SolverSettings) -> str:
    return f"v{solver.version} rtol {solver.rtol:g}"


@dataclasses.dataclass
class Scored:
    """One design under one solver setting: its point and the per-ride errors against the reference."""
    gf_error: float               # of the 20-seed mean
    rc_error: float
    ride_gf_errors: np.ndarray
    ride_rc_errors: np.ndarray
    count_deviation: int          # the largest |count - reference count| of any ride
    attempts: int                 # integrator steps with rejections, over the 20 rides
    seconds: float
    rides: list


def relative(value: float, reference: float) -> float:
    return abs(value / reference - 1.0) if reference else abs(value)


def score(evaluator: Evaluator, x, reference) -> Scored:
    started = time.perf_counter()
    point = evaluator.evaluate(x)
    seconds = time.perf_counter() - started
    if reference is None:
        reference = point
    pairs = list(zip(point.rides, reference.rides))
    return Scored(relative(point.ground_following, reference.ground_following),
                  relative(point.ride_comfort, reference.ride_comfort),
                  np.array([relative(r.ground_following, q.ground_following) for r, q in pairs]),
                  np.array([relative(r.ride_comfort, q.ride_comfort) for r, q in pairs]),
                  max(abs(getattr(r, c) - getattr(q, c)) for r, q in pairs for c in COUNTS),
                  sum(r.steps + r.rejected for r in point.rides), seconds, point.rides)


def geometric_mean(errors: np.ndarray) -> float:
    """Of relative errors, an error of exactly 0 counted as 1e-12 (it happens when both round alike)."""
    return float(np.exp(np.mean(np.log(np.maximum(errors, 1e-12)))))


def summary_of(scored: dict[str, Scored]) -> dict:
    gf = np.concatenate([s.ride_gf_errors for s in scored.values()])
    rc = np.concatenate([s.ride_rc_errors for s in scored.values()])
    return {"gf_geo": geometric_mean(gf), "rc_geo": geometric_mean(rc),
            "gf_p90": float(np.percentile(gf, 90)), "rc_p90": float(np.percentile(rc, 90)),
            "worst_mean": max(max(s.gf_error, s.rc_error) for s in scored.values()),
            "count_deviation": max(s.count_deviation for s in scored.values()),
            "attempts": sum(s.attempts for s in scored.values()),
            "default_attempts": scored["default"].attempts if "default" in scored else math.nan}


def loses_nothing(scored: dict[str, Scored], summary: dict, baseline: dict[str, Scored], base: dict) -> bool:
    """No error above max(version 1's, FLOOR): of each design's 20-seed means and of the
    per-ride geometric means."""
    means = all(s.gf_error <= max(baseline[n].gf_error, FLOOR) and s.rc_error <= max(baseline[n].rc_error, FLOOR)
                for n, s in scored.items())
    return means and all(summary[k] <= max(base[k], FLOOR) for k in ("gf_geo", "rc_geo"))


def choose(results: dict[SolverSettings, dict[str, Scored]], summaries: dict[SolverSettings, dict]) -> SolverSettings | None:
    passing = [s for s in CANDIDATES if loses_nothing(results[s], summaries[s], results[BASELINE], summaries[BASELINE])]
    return max(passing, key=lambda s: s.rtol) if passing else None


def markdown(results, summaries, choice, reference_points) -> str:
    settings = [BASELINE, *CANDIDATES]
    lines = ["| solver | default design: attempts / ride | all designs: attempts | per-ride GF error: geo. mean "
             "(90th pct.) | per-ride RC error: geo. mean (90th pct.) | worst 20-seed mean error | "
             "events off by at most |", "|---|---|---|---|---|---|---|"]
    for s in settings:
        m = summaries[s]
        lines.append(f"| {label(s)} | {m['default_attempts'] / 20:.0f} | {m['attempts']} | {m['gf_geo']:.1e} "
                     f"({m['gf_p90']:.1e}) | {m['rc_geo']:.1e} ({m['rc_p90']:.1e}) | {m['worst_mean']:.1e} | "
                     f"{m['count_deviation']} |")
    lines += ["", "Per design, the error of the 20-seed means (GF / RC) and the attempts per point:", "",
              "| design | GF (reference) | RC (reference) | " + " | ".join(label(s) for s in settings) + " |",
              "|---|---|---|" + "---|" * len(settings)]
    for name in results[BASELINE]:
        ref = reference_points[name]
        cells = [f"{results[s][name].gf_error:.1e} / {results[s][name].rc_error:.1e}, {results[s][name].attempts}"
                 for s in settings]
        lines.append(f"| {name} | {ref.ground_following:.6g} | {ref.ride_comfort:.6g} | " + " | ".join(cells) + " |")
    lines += ["", "Paper seed 1, one 10 s step: the counts a limit judges and the errors against the reference:", "",
              "| design | solver | attempts | rim strikes | bottom-outs | top-outs | GF error | RC error |",
              "|---|---|---|---|---|---|---|---|"]
    for name in (n for n in EVENT_DESIGNS if n in results[BASELINE]):
        ref = reference_points[name].rides[0]
        lines.append(f"| {name} | reference | {ref.steps + ref.rejected} | {ref.rim_strikes} | {ref.bottom_outs} | "
                     f"{ref.top_outs} | | |")
        for s in (BASELINE, choice or CANDIDATES[-1]):
            r = results[s][name].rides[0]
            lines.append(f"| {name} | {label(s)} | {r.steps + r.rejected} | {r.rim_strikes} | {r.bottom_outs} | "
                         f"{r.top_outs} | {relative(r.ground_following, ref.ground_following):.1e} | "
                         f"{relative(r.ride_comfort, ref.ride_comfort):.1e} |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", type=Path, help="also write the tables as Markdown here")
    parser.add_argument("--designs", help="a comma-separated subset of the designs (default: all)")
    args = parser.parse_args()
    names = args.designs.split(",") if args.designs else list(DESIGNS)
    base = EvaluationSettings()
    results: dict[SolverSettings, dict[str, Scored]] = {}
    with tempfile.TemporaryDirectory() as scratch:
        def evaluator(solver):
            return Evaluator(dataclasses.replace(base, solver=solver), scratch)
        reference = evaluator(REFERENCE)
        reference_points = {name: reference.evaluate(design.parse(DESIGNS[name])) for name in names}
        reference.close()
        for solver in (BASELINE, *CANDIDATES):
            ev = evaluator(solver)
            results[solver] = {name: score(ev, design.parse(DESIGNS[name]), reference_points[name]) for name in names}
            ev.close()
            m = summary_of(results[solver])
            print(f"{label(solver):16s} attempts {m['attempts']:8d} (default design {m['default_attempts']:6d}), "
                  f"per-ride error geo. mean GF {m['gf_geo']:.1e} RC {m['rc_geo']:.1e}, worst 20-seed mean "
                  f"{m['worst_mean']:.1e}, events off by <= {m['count_deviation']}", flush=True)
    summaries = {s: summary_of(r) for s, r in results.items()}
    choice = choose(results, summaries)
    verdict = (f"Version 2's default: rtol {choice.rtol:g}, the cheapest tolerance with no error above max(version "
               f"1's at rtol {BASELINE.rtol:g}, {FLOOR:g}), neither of a design's 20-seed means nor of the per-ride "
               f"geometric means; it takes {summaries[choice]['attempts'] / summaries[BASELINE]['attempts']:.2f}x "
               f"version 1's attempts over the {len(results[BASELINE])} designs, "
               f"{summaries[choice]['default_attempts'] / summaries[BASELINE]['default_attempts']:.2f}x on the "
               f"default design" if choice else "No tolerance tried meets the rule.")
    print(verdict)
    if args.markdown:
        write_between_markers(args.markdown, markdown(results, summaries, choice, reference_points) + "\n" + verdict + "\n")
    return results, summaries, choice


BEGIN, END = "<!-- bench/tolerance.py: begin -->\n", "<!-- bench/tolerance.py: end -->\n"


def write_between_markers(path: Path, text: str) -> None:
    """The tables between the markers of path (its prose kept), or a new file of them alone."""
    old = path.read_text() if path.exists() else ""
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        text = head + BEGIN + text + END + rest.split(END, 1)[1]
    else:
        text = BEGIN + text + END
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


if __name__ == "__main__":
    main()
