"""Stochastic terrain (design brief section 3, items 1-2).

Raw slopes g_i ~ N(mean, variance) are drawn every `dt` seconds of travel at constant
speed, smoothed by a simple moving average over the last `n_scale` raw samples
(n_scale = wheel diameter / distance travelled per sample), and summed into a height
profile. The FMU receives the profile as a table `time,y_ground`, decimated to
`table_step`: the smoothed profile is smooth at that scale.
"""
from __future__ import annotations

import hashlib
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .results import naming


@dataclass(frozen=True)
class TerrainSpec:
    slope_mean: float = -0.2          # m/m
    slope_variance: float = 20.0      # (m/m)^2, of the raw slopes before smoothing
    wheel_diameter: float = 0.711     # m, the smoothing length
    speed: float = 5.0                # m/s, constant horizontal speed
    dt: float = 1e-4                  # s, raw sample spacing
    duration: float = 10.0            # s
    table_step: float = 1e-3          # s, spacing of the table handed to the FMU

    @property
    def n_scale(self) -> int:
        """Raw samples in the moving average: one wheel diameter of travel."""
        return max(1, round(self.wheel_diameter / (self.speed * self.dt)))

    @property
    def n_samples(self) -> int:
        return round(self.duration / self.dt)

    @property
    def decimation(self) -> int:
        factor = self.table_step / self.dt
        if factor < 1 or abs(factor - round(factor)) > 1e-9:
            raise ValueError(f"table_step {self.table_step} must be a whole multiple of dt {self.dt}")
        return round(factor)


def smoothed_slopes(seed: int, spec: TerrainSpec = TerrainSpec()) -> np.ndarray:
    """Slope of each of the n_samples raw intervals after the moving average.

    n_scale - 1 extra samples are drawn first, so every interval, the first included,
    averages a full window and the statistics do not change along the run.
    """
    rng = np.random.default_rng(seed)
    n = spec.n_scale
    raw = rng.normal(spec.slope_mean, math.sqrt(spec.slope_variance), spec.n_samples + n - 1)
    running = np.concatenate(([0.0], np.cumsum(raw)))
    return (running[n:] - running[:-n]) / n


def profile(seed: int, spec: TerrainSpec = TerrainSpec()) -> tuple[np.ndarray, np.ndarray]:
    """Full-resolution (time, height) with height 0 at time 0."""
    slopes = smoothed_slopes(seed, spec)
    height = np.concatenate(([0.0], np.cumsum(slopes * spec.speed * spec.dt)))
    time = np.arange(height.size) * spec.dt
    return time, height


def table(seed: int, spec: TerrainSpec = TerrainSpec()) -> tuple[np.ndarray, np.ndarray]:
    """The (time, height) table for the FMU: the profile decimated to table_step."""
    time, height = profile(seed, spec)
    keep = slice(None, None, spec.decimation)
    return time[keep], height[keep]


def write_table(path: str | Path, time: np.ndarray, height: np.ndarray) -> Path:
    """Write the CSV the FMU reads (`time,y_ground`), with round-trip precision."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.column_stack((time, height))
    with naming(path):      # numpy's failed writes name no file
        np.savetxt(path, data, delimiter=",", header="time,y_ground", comments="", fmt="%.17g")
    return path


def spec_key(spec: TerrainSpec) -> str:
    """A short name that changes with every setting of the spec (a folder per spec)."""
    text = repr(sorted(asdict(spec).items()))
    return "terrain-" + hashlib.sha256(text.encode()).hexdigest()[:12]


def ensure_tables(seeds, spec: TerrainSpec, directory: str | Path) -> dict[int, Path]:
    """The table file of every seed under directory, written once and then reused.

    Files are written under a temporary name and renamed, so a reader in another
    process never sees half a table."""
    folder = Path(directory).resolve() / spec_key(spec)   # absolute: the FMU resolves relative names elsewhere
    paths = {}
    for seed in seeds:
        path = folder / f"seed_{seed:04d}.csv"
        if not path.is_file():
            partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
            write_table(partial, *table(seed, spec))
            os.replace(partial, path)
        paths[seed] = path
    return paths
