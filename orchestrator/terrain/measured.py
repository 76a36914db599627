"""A rider's measured trail profile: a CSV `distance,height` in metres, ridden at constant speed.

Lines starting with '#' and blank lines are skipped; the first other line may be a header.
Seed k starts at a fixed offset along the profile (`start_offset`), and heights are taken
relative to the height there. A run never wraps around the profile's end.
"""
from __future__ import annotations

import functools
import hashlib
import math
import os

import numpy as np

from ..files import quoted_cell

GOLDEN = (1 + math.sqrt(5)) / 2
KEY_FIELDS = ("source", "speed", "dt", "duration", "table_step")


def read_profile(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(distance, height) of the profile file, checked; a bad file is a ValueError naming
    the file and, for a bad row, its line."""
    try:
        status = os.stat(path)
    except FileNotFoundError:
        raise ValueError(f"profile '{path}' does not exist") from None
    except OSError as error:
        raise ValueError(f"cannot read profile '{path}': {error.strerror}") from None
    return _parsed(path, status.st_mtime_ns, status.st_size)


@functools.lru_cache(maxsize=8)
def _parsed(path: str, mtime_ns: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Parsed once per version of the file (the stamp is part of the cache key)."""
    try:
        with open(path, encoding="utf-8-sig") as file:
            lines = file.read().splitlines()
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) else "not UTF-8 text"
        raise ValueError(f"cannot read profile '{path}': {reason}") from None
    content = [(number, line.strip()) for number, line in enumerate(lines, start=1)
               if line.strip() and not line.strip().startswith("#")]
    if content and not _starts_with_number(content[0][1]):
        content = content[1:]                       # the header
    rows = []
    for number, text in content:
        rows.append(_row(path, number, text, rows[-1][0] if rows else None))
    if len(rows) < 2:
        raise ValueError(f"profile '{path}' has {len(rows)} row{'s' * (len(rows) != 1)} of distance,height; "
                         f"it needs at least 2")
    distance, height = np.array(rows).T
    distance.flags.writeable = height.flags.writeable = False      # shared by every caller
    return distance, height


def _starts_with_number(text: str) -> bool:
    try:
        float(text.split(",")[0])
    except ValueError:
        return False
    return True


def _row(path: str, number: int, text: str, previous: float | None) -> tuple[float, float]:
    where = f"'{path}' line {number}"
    fields = [f.strip() for f in text.split(",")]
    if len(fields) != 2:
        raise ValueError(f"{where}: expected 2 fields distance,height, got {len(fields)}")
    values = []
    for name, field in zip(("distance", "height"), fields):
        try:
            value = float(field)
        except ValueError:
            raise ValueError(f"{where}: {name} {quoted_cell(field)} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"{where}: {name} {quoted_cell(field)} is not a finite number")
        values.append(value)
    if previous is not None and values[0] <= previous:
        raise ValueError(f"{where}: distance {values[0]:g} m does not increase on the previous row's "
                         f"{previous:g} m")
    return values[0], values[1]


def content_hash(path: str) -> str:
    with open(path, "rb") as file:
        return hashlib.sha256(file.read()).hexdigest()


def key_extras(spec) -> dict:
    """Besides KEY_FIELDS: the file's content, so an edited profile gets new tables."""
    return {"profile_sha256": content_hash(spec.profile_file)}


def run_length(spec) -> float:
    return spec.speed * spec.duration


def start_offset(seed: int, spec) -> float:
    """Metres from the profile's first row to seed's start: the fractional part of
    (seed - 1) times the golden ratio, of the length a run leaves free. Seed 1 starts at
    the beginning; any run of consecutive seeds is spread evenly (for 20 seeds no two
    starts are closer than 3.4 % of the free length) and never wraps around."""
    distance, _ = read_profile(spec.profile_file)
    free = distance[-1] - distance[0] - run_length(spec)
    return ((seed - 1) * GOLDEN) % 1.0 * free


def heights(seed: int, spec) -> np.ndarray:
    """The profile ridden at spec.speed from seed's offset: its height at every dt of the
    run, relative to the height at the start."""
    distance, height = read_profile(spec.profile_file)
    start = distance[0] + start_offset(seed, spec)
    along = start + spec.speed * spec.dt * np.arange(spec.n_samples + 1)
    return np.interp(along, distance, height) - np.interp(start, distance, height)


def problem(spec) -> str | None:
    if spec.source != "profile":
        if spec.profile_file:
            return "terrain.profile_file is the profile of source = 'profile': set that source, or remove it"
        return None
    if not spec.profile_file:
        return "terrain.source = 'profile' needs terrain.profile_file, a CSV of distance,height in metres"
    try:
        distance, _ = read_profile(spec.profile_file)
    except ValueError as error:
        return f"terrain.profile_file: {error}"
    length, needed = distance[-1] - distance[0], run_length(spec)
    if length < needed:
        return (f"terrain.profile_file: profile '{spec.profile_file}' covers {length:g} m, but a run of "
                f"{spec.duration:g} s at {spec.speed:g} m/s needs {needed:g} m: give a profile at least "
                f"{needed:g} m long, or a shorter duration or lower speed")
    return None
