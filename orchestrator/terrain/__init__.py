"""Terrain: the ground height the FMU's wheel rolls over, as a table `time,y_ground`.

Three sources make the same table, seed k giving the same table everywhere:

- paper: the paper's stochastic slopes (paper.py), the default;
- iso8608: an ISO 8608 roughness class road, generated in space (iso8608.py);
- profile: a rider's measured trail profile, a CSV distance,height (measured.py).

Each gives the height at every `dt` of a run at constant `speed`, 0 at the start; the FMU
receives it decimated to `table_step` (docs/terrain.md).
"""
from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import naming
from . import iso8608, measured, paper
from .iso8608 import CLASSES as ISO_CLASSES
from .measured import read_profile
from .paper import smoothed_slopes

SOURCES = {"paper": paper, "iso8608": iso8608, "profile": measured}

__all__ = ["ISO_CLASSES", "SOURCES", "TerrainSpec", "describe", "ensure_tables", "profile", "read_profile",
           "sample_times", "smoothed_slopes", "spec_key", "table", "write_table"]


@dataclass(frozen=True)
class TerrainSpec:
    source: str = "paper"             # paper | iso8608 | profile
    iso_class: str = ""               # iso8608: A..H
    gd_n0: float = 0.0                # iso8608: Gd(n0) in m^3, overriding the class; 0 = the class's
    waviness: float = 2.0             # iso8608: w, the PSD's slope is -w
    profile_file: str = ""            # profile: CSV distance,height in metres
    slope_mean: float = -0.2          # paper: m/m
    slope_variance: float = 20.0      # paper: (m/m)^2, of the raw slopes before smoothing
    wheel_diameter: float = 0.711     # paper: m, the smoothing length
    speed: float = 5.0                # m/s, constant horizontal speed
    dt: float = 1e-4                  # s, sample spacing of the full-resolution profile
    duration: float = 10.0            # s
    table_step: float = 1e-3          # s, spacing of the table handed to the FMU
    table_version: int = 2            # the times of a table: 2 exact decimals (0.003), 1 the doubles
                                      # i * dt (0.0030000000000000001) of solver version 1's studies

    def __post_init__(self):
        problem = self._problem()
        if problem:
            raise ValueError(problem)

    def _problem(self) -> str | None:
        if self.source not in SOURCES:
            return f"terrain.source = {self.source!r} is not a terrain source; choose one of {', '.join(SOURCES)}"
        for name in ("speed", "dt", "duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                return f"terrain.{name} must be > 0, got {value!r}"
        if self.table_version not in (1, 2):
            return f"the terrain table version must be 1 or 2, got {self.table_version!r}"
        return iso8608.problem(self) or measured.problem(self)

    @property
    def n_scale(self) -> int:
        """Raw samples in the paper's moving average: one wheel diameter of travel."""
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


def profile(seed: int, spec: TerrainSpec = TerrainSpec()) -> tuple[np.ndarray, np.ndarray]:
    """Full-resolution (time, height), every dt, with height 0 at time 0."""
    height = SOURCES[spec.source].heights(seed, spec)
    return sample_times(height.size, spec), height


def sample_times(count: int, spec: TerrainSpec) -> np.ndarray:
    """i * dt for i < count; from table version 2 on, each the double nearest the decimal a
    reader writes (0.003 rather than 3 * 0.001 = 0.0030000000000000001)."""
    times = np.arange(count) * spec.dt
    return times if spec.table_version == 1 else np.round(times, decimals(spec.dt))


def decimals(step: float) -> int:
    """How many decimals the shortest text of step has: 4 for 1e-4, 5 for 2.5e-4 (at most 12)."""
    text = f"{step:.12f}".rstrip("0")
    return min(12, len(text.split(".")[1]) if "." in text else 0)


def table(seed: int, spec: TerrainSpec = TerrainSpec()) -> tuple[np.ndarray, np.ndarray]:
    """The (time, height) table for the FMU: the profile decimated to table_step."""
    time, height = profile(seed, spec)
    keep = slice(None, None, spec.decimation)
    return time[keep], height[keep]


def describe(spec: TerrainSpec, seed: int | None = None) -> str:
    """'the paper's terrain', 'ISO 8608 class D road (Gd(n0) 1024e-6 m^3, w 2)', or
    'profile trail.csv' (with seed: 'from 212.5 m')."""
    if spec.source == "iso8608":
        named = f"class {spec.iso_class} " if spec.iso_class and not spec.gd_n0 else ""
        return f"ISO 8608 {named}road (Gd(n0) {iso8608.gd_n0(spec) * 1e6:g}e-6 m^3, w {spec.waviness:g})"
    if spec.source == "profile":
        start = "" if seed is None else f" from {measured.start_offset(seed, spec):.1f} m"
        return f"profile {Path(spec.profile_file).name}{start}"
    return "the paper's terrain"


def write_table(path: str | Path, time: np.ndarray, height: np.ndarray) -> Path:
    """Write the CSV the FMU reads (`time,y_ground`), each number as the shortest decimal that
    reads back to the same double (0.003, not 0.0030000000000000001), as every CSV here."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"{t!r},{h!r}\n" for t, h in zip(np.asarray(time, dtype=float).tolist(),
                                              np.asarray(height, dtype=float).tolist())]
    with naming(path), open(path, "w", encoding="ascii", newline="") as f:
        f.write("time,y_ground\n")
        f.writelines(lines)
    return path


def spec_key(spec: TerrainSpec) -> str:
    """A short name that changes with every setting the source's tables depend on (a folder
    per spec); the paper's is that of its settings alone, as before there were sources."""
    source = SOURCES[spec.source]
    settings = {**{name: getattr(spec, name) for name in source.KEY_FIELDS}, **source.key_extras(spec)}
    if spec.table_version != 1:          # version 1's tables keep their folders
        settings["table_version"] = spec.table_version
    text = repr(sorted(settings.items()))
    return "terrain-" + hashlib.sha256(text.encode()).hexdigest()[:12]


def table_path(seed: int, spec: TerrainSpec, directory: str | Path) -> Path:
    """Where ensure_tables keeps seed's table (absolute: the FMU resolves relative names elsewhere)."""
    return Path(directory).resolve() / spec_key(spec) / f"seed_{seed:04d}.csv"


def ensure_tables(seeds, spec: TerrainSpec, directory: str | Path) -> dict[int, Path]:
    """The table file of every seed under directory, written once and then reused.

    Files are written under a temporary name and renamed, so a reader in another
    process never sees half a table."""
    paths = {}
    for seed in seeds:
        path = table_path(seed, spec, directory)
        if not path.is_file():
            partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
            write_table(partial, *table(seed, spec))
            os.replace(partial, path)
        paths[seed] = path
    return paths
