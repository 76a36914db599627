"""The paper's terrain beside ISO 8608 classes C to F: docs/terrain_psd.png and the numbers of
docs/terrain.md.

The displacement PSD of each source is the Welch estimate over the 20 runs a study rides
(seeds 1-20, 10 s at 5 m/s, in space); the ISO roads are also fitted over 1 km. The default
design is scored on each source (and on the example trail profile) with the orchestrator.

    python bench/terrain_psd.py [--out docs/terrain_psd.png]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.signal import welch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator import design, terrain  # noqa: E402
from orchestrator.problem import EvaluationSettings  # noqa: E402
from orchestrator.sim.evaluator import Evaluator  # noqa: E402
from orchestrator.terrain import iso8608  # noqa: E402

SEEDS = range(1, 21)
CLASSES = "CDEF"
FIT_BAND = (0.05, 2.0)          # cycles/m, as the tests fit
PAPER_FIT_BAND = (0.05, 0.5)    # below the paper's wheel-diameter smoothing (1/0.711 m)
OCTAVES = ((0.05, 0.2), (0.2, 0.7), (0.7, 2.0), (2.0, 10.0))   # cycles/m, for the equivalent class by band


def sources() -> dict[str, terrain.TerrainSpec]:
    specs = {"paper": terrain.TerrainSpec()}
    specs.update({f"ISO {c}": terrain.TerrainSpec(source="iso8608", iso_class=c) for c in CLASSES})
    specs["trail profile"] = terrain.TerrainSpec(source="profile",
                                                 profile_file=str(ROOT / "examples" / "trail_profile.csv"))
    return specs


def spatial_psd(spec: terrain.TerrainSpec, seeds=SEEDS, segment=8192) -> tuple[np.ndarray, np.ndarray]:
    """Welch's displacement PSD (m^3 against cycles/m), averaged over the seeds' tables."""
    fs = 1.0 / (spec.speed * spec.table_step)              # samples per metre
    estimates = [welch(terrain.table(seed, spec)[1], fs=fs, nperseg=segment, detrend="linear")
                 for seed in seeds]
    return estimates[0][0], np.mean([p for _, p in estimates], axis=0)


def fit(n, psd, band) -> tuple[float, float]:
    """The slope of log PSD against log n in band, and the fitted line's value at n0."""
    inside = (n >= band[0]) & (n <= band[1])
    slope, intercept = np.polyfit(np.log10(n[inside]), np.log10(psd[inside]), 1)
    return slope, 10 ** (intercept + slope * np.log10(iso8608.N0))


def equivalent_gd(n, psd, band) -> float:
    """The Gd(n0) of the w = 2 line carrying the same mean PSD-to-line ratio in band."""
    inside = (n >= band[0]) & (n <= band[1])
    return float(np.mean(psd[inside] * (n[inside] / iso8608.N0) ** 2))


def long_road_fit(iso_class: str, waviness: float = 2.0, seed: int = 1) -> tuple[float, float]:
    """The fit over one 1 km road (10 m/s x 100 s), as tests/test_terrain_sources.py does."""
    spec = terrain.TerrainSpec(source="iso8608", iso_class=iso_class, waviness=waviness, speed=10.0,
                               duration=100.0)
    return fit(*spatial_psd(spec, [seed], segment=2 ** 14), FIT_BAND)


def score_default(spec: terrain.TerrainSpec, cache: Path):
    evaluator = Evaluator(dataclasses.replace(EvaluationSettings(), terrain=spec), cache)
    try:
        return evaluator.evaluate(design.DEFAULT)
    finally:
        evaluator.close()


def plot(curves: dict, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5.5))
    lines = np.geomspace(0.01, 30, 200)
    colors = plt.cm.viridis(np.linspace(0.1, 0.85, len(CLASSES)))
    for c, color in zip(CLASSES, colors):
        ax.loglog(lines, iso8608.psd(lines, iso8608.CLASSES[c], 2.0), "--", color=color, lw=1)
        n, p = curves[f"ISO {c}"]
        ax.loglog(n[1:], p[1:], color=color, lw=1.2, label=f"ISO class {c} (line dashed)")
    n, p = curves["paper"]
    ax.loglog(n[1:], p[1:], color="crimson", lw=2, label="paper's terrain at 5 m/s")
    ax.axvspan(*FIT_BAND, color="0.9", zorder=0, label="fit band 0.05-2 cycles/m")
    ax.axvline(iso8608.N0, color="0.5", lw=0.8)
    ax.set(xlim=(0.02, 30), ylim=(1e-12, 1), xlabel="spatial frequency n, cycles/m",
           ylabel="displacement PSD Gd(n), m$^3$",
           title="Terrain roughness: the paper's process and ISO 8608 classes C-F\n"
                 "(Welch over the 20 runs of 10 s at 5 m/s a study rides)")
    top = ax.secondary_xaxis("top", functions=(lambda n: 5.0 * n, lambda f: f / 5.0))
    top.set_xlabel("frequency at 5 m/s, Hz")
    ax.legend(loc="lower left", fontsize=8)
    ax.grid(True, which="major", lw=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "terrain_psd.png")
    args = parser.parse_args()
    specs = sources()
    curves = {name: spatial_psd(spec) for name, spec in specs.items() if name != "trail profile"}
    plot(curves, args.out)

    slope, gd = fit(*curves["paper"], PAPER_FIT_BAND)
    print(f"paper's terrain at 5 m/s: slope {slope:.2f} in {PAPER_FIT_BAND} cycles/m, "
          f"Gd(n0) {gd * 1e6:.0f}e-6 m^3: class {iso8608.class_of(gd)}")
    for band in OCTAVES:
        gd = equivalent_gd(*curves["paper"], band)
        print(f"  in {band[0]:g}-{band[1]:g} cycles/m like a w = 2 road of Gd(n0) {gd * 1e6:.0f}e-6 m^3: "
              f"class {iso8608.class_of(gd)}")
    print("\nISO roads over 1 km, fitted in 0.05-2 cycles/m (seed 1):")
    for c, w in [*((c, 2.0) for c in "ACDEFH"), ("D", 1.5), ("D", 3.0)]:
        slope, gd = long_road_fit(c, w)
        print(f"  class {c}, w {w:g}: slope {slope:.3f}, Gd(n0) {gd * 1e6:.1f}e-6 m^3 -> class {iso8608.class_of(gd)}")

    print("\n| terrain | GF | RC (m/s^2) | failed | plausible | steps per point | steps / paper's |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache:
        points = {name: score_default(spec, Path(cache)) for name, spec in specs.items()}
    paper_steps = sum(s.steps + s.rejected for s in points["paper"].rides)
    for name, point in points.items():
        steps = sum(s.steps + s.rejected for s in point.rides)
        plausible = "yes" if point.plausible else point.implausible_reasons
        print(f"| {name} | {point.ground_following:.4g} | {point.ride_comfort:.4g} | "
              f"{point.reason or 'no'} | {plausible} | {steps} | {steps / paper_steps:.2f} |")


if __name__ == "__main__":
    main()
