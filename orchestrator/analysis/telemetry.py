"""Simulated runs read the way suspension telemetry reads real ones (ShockWiz, BYB, Sufni):
travel and velocity histograms, the four damper zones, airtimes, bottom-outs and the
travel spectrum, over all traced seeds of one design.

Travel is compression in % of the stroke (0 full extension, 100 full compression), that is
-100 * x1 of the FMU. Velocity is v_net (m/s; > 0 rebound, < 0 compression). The zones are
bounded by the tuning's own crossovers: HSC v < v_cross_C, LSC v_cross_C <= v < 0,
LSR 0 <= v < v_cross_R, HSR v >= v_cross_R.

Every statistic is time-weighted: a sample stands for the time until the next one (the
last for the interval before it), so a trace sampled at a fixed interval weighs its samples
equally and an irregular one (a logger's file) weighs them by dt. Seeds are pooled for the
histograms, zones and percentiles; airtimes and bottom-outs are counted per seed, never
joined across the seam between two seeds.

- :func:`analyse`           Telemetry of simulated traces (the FMU's outputs)
- :func:`read_measured`     a measured ``time,travel`` CSV, checked line by line
- :func:`analyse_measured`  Telemetry of a measured travel record
- :func:`write_tables`      ``telemetry.csv`` and ``telemetry_summary.csv``

Numbers only: the sheet is drawn by reports/telemetry_sheet.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import design
from .failed_ride import RideFailure

ZONES = ("HSC", "LSC", "LSR", "HSR")
ZONE_COLUMNS = ("zone", "time_percent", "mean_abs_velocity")
SUMMARY_COLUMNS = ("quantity", "value", "unit")

TRAVEL_BIN_WIDTH = 5.0           # % of stroke: 20 bins over the stroke
TRAVEL_FAR = (-50.0, 150.0)      # travel past these (a diverging run) shares one end bin
VELOCITY_BIN_WIDTH = 0.1         # m/s, doubled until the data need at most MAX_VELOCITY_BINS
MAX_VELOCITY_BINS = 200
MEASURED_TRAVEL_RANGE = (-10.0, 110.0)   # % of stroke a sane sensor reading stays within
MIN_MEASURED_ROWS = 8            # fewer cannot give a velocity, let alone a spectrum
NOT_MEASURED = "n/a: a travel record has no airtime information"


@dataclass
class Histogram:
    edges: np.ndarray          # bin edges, len(percent) + 1
    percent: np.ndarray        # % of the traced time in each bin (sums to 100 over the range)


@dataclass
class Telemetry:
    """What the telemetry sheet shows for one design over its traced seeds."""
    label: str                         # e.g. the design's name or the weighting
    travel: Histogram                  # travel, % of stroke
    velocity: Histogram                # v_net, m/s
    zones: pd.DataFrame                # ZONE_COLUMNS, rows in ZONES order; time_percent sums to 100
    crossovers: tuple[float, float]    # (v_cross_C, v_cross_R), m/s
    sag_percent: float                 # static sag, % of stroke
    airtimes: np.ndarray               # duration of every airborne spell, s
    bottom_outs: int                   # entries into x1 <= -1 (past full compression)
    spectrum: tuple[np.ndarray, np.ndarray]   # (frequency Hz, amplitude of travel, % of stroke)
    natural_frequencies: tuple[float, float]  # (sprung, unsprung) Hz, from k1, k2, m1, m2
    summary: pd.DataFrame              # SUMMARY_COLUMNS: percentiles, airtime, bottom-outs, frequencies
    # False for a measured travel record: airtimes is then empty because nothing is known,
    # not because the wheel never left the ground. Sag and natural frequencies are NaN there.
    has_airtime: bool = True
    # Rim on the ground (x2 <= 0): its total time over the traces (s, time-weighted like the
    # airtimes) and the number of rim strikes (entries into it). NaN and 0 for a measured
    # record, which knows nothing of the tire (has_airtime False).
    rim_time: float = 0.0
    rim_strikes: int = 0
    traced_time: float = math.nan      # s, the time the records stand for
    # A traced ride that failed: the numbers above are of its part before the failure, so the
    # sheet shows the failure instead of them (analysis/failed_ride.py).
    failure: RideFailure | None = None


@dataclass
class _Record:
    """One seed's (or one measured file's) samples, each with the time it stands for."""
    time: np.ndarray
    travel: np.ndarray       # % of stroke
    velocity: np.ndarray     # m/s
    weight: np.ndarray       # s
    bottomed: np.ndarray     # past full compression (x1 <= -1, travel >= 100)


# --------------------------------------------------------------------------- building blocks

def sample_durations(time) -> np.ndarray:
    """The time each sample stands for: until the next sample, the last as long as the one
    before it. At a fixed interval every sample gets that interval."""
    time = np.asarray(time, dtype=float)
    if time.size < 2:
        raise ValueError(f"a record needs at least 2 samples to have a duration, got {time.size}")
    steps = np.diff(time)
    return np.append(steps, steps[-1])


def count_entries(mask) -> int:
    """How many times a condition starts being true (true at the first sample counts)."""
    mask = np.asarray(mask, dtype=bool)
    if mask.size == 0:
        return 0
    return int(mask[0]) + int(np.count_nonzero(mask[1:] & ~mask[:-1]))


def spell_durations(mask, weight) -> np.ndarray:
    """Duration of each run of consecutive true samples: the sum of their sample durations.
    A spell cut by the end of the record counts with the part that was recorded."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    cumulative = np.concatenate(([0.0], np.cumsum(weight)))
    return cumulative[stops] - cumulative[starts]


def weighted_percentile(values, weight, q: float) -> float:
    """The smallest value below which at least q % of the time lies (inverted CDF; for equal
    weights this is numpy's percentile with method='inverted_cdf')."""
    order = np.argsort(values, kind="stable")
    cumulative = np.cumsum(np.asarray(weight, dtype=float)[order])
    index = int(np.searchsorted(cumulative, q / 100.0 * cumulative[-1], side="left"))
    return float(np.asarray(values, dtype=float)[order][min(index, len(order) - 1)])


def natural_frequencies(x, m1: float, m2: float) -> tuple[float, float]:
    """(sprung, unsprung) natural frequencies in Hz, the usual quarter-car approximations
    with the nominal spring rates (no progressive ramp, no end stops):
    sprung sqrt(k_ride / m1) / 2 pi with the springs in series k_ride = k1 k2 / (k1 + k2),
    unsprung sqrt((k1 + k2) / m2) / 2 pi with the frame held still."""
    si = design.to_fmu_parameters(x)
    k1, k2 = si["k1"], si["k2"]
    k_ride = k1 * k2 / (k1 + k2)
    return (math.sqrt(k_ride / m1) / (2 * math.pi), math.sqrt((k1 + k2) / m2) / (2 * math.pi))


def crossovers_of(x) -> tuple[float, float]:
    """(v_cross_C, v_cross_R) of design x, m/s."""
    si = design.to_fmu_parameters(x)
    return (si["v_cross_C"], si["v_cross_R"])


# --------------------------------------------------------------------------- histograms and zones

def travel_histogram(travel, weight) -> Histogram:
    """Bins of TRAVEL_BIN_WIDTH over [0, 100] %, continued on the same grid past either end
    as far as the travel goes (past full extension, < 0, and from full compression, >= 100,
    on); beyond TRAVEL_FAR the rest of either side is one bin."""
    width = TRAVEL_BIN_WIDTH
    low, high = float(np.min(travel)), float(np.max(travel))
    first = max(min(math.floor(low / width) * width, 0.0), TRAVEL_FAR[0])
    last = min(max((math.floor(high / width) + 1) * width, 100.0), TRAVEL_FAR[1])
    edges = np.linspace(first, last, int(round((last - first) / width)) + 1)
    edges = np.concatenate(([low] if low < first else [], edges, [high] if high > last else []))
    return _histogram(travel, weight, edges)


def velocity_histogram(velocity, weight) -> Histogram:
    """Bins on a grid of multiples of the bin width (0 is always an edge, so compression and
    rebound never share a bin, and two records' bins line up), covering every sample."""
    width = VELOCITY_BIN_WIDTH
    low, high = float(np.min(velocity)), float(np.max(velocity))
    while (math.floor(high / width) + 1 - math.floor(low / width)) > MAX_VELOCITY_BINS:
        width *= 2.0
    first, last = math.floor(low / width), math.floor(high / width) + 1
    return _histogram(velocity, weight, width * np.arange(first, last + 1))


def _histogram(values, weight, edges) -> Histogram:
    counts, _ = np.histogram(values, bins=edges, weights=weight)
    return Histogram(np.asarray(edges, dtype=float), 100.0 * counts / float(np.sum(weight)))


def zone_of(velocity, crossovers: tuple[float, float]) -> np.ndarray:
    """Index into ZONES of each velocity sample."""
    v_cross_c, v_cross_r = crossovers
    return np.select([velocity < v_cross_c, velocity < 0.0, velocity < v_cross_r], [0, 1, 2], 3)


def zone_table(velocity, weight, crossovers: tuple[float, float]) -> pd.DataFrame:
    """Time in each zone (% of the recorded time) and its time-weighted mean |v| (m/s).
    An empty zone has mean_abs_velocity 0 (its time_percent 0 says it is empty), so the
    CSV holds numbers only."""
    zone = zone_of(velocity, crossovers)
    total = float(np.sum(weight))
    rows = []
    for index, name in enumerate(ZONES):
        inside = zone == index
        time_in = float(np.sum(weight[inside]))
        mean_abs = float(np.sum(weight[inside] * np.abs(velocity[inside])) / time_in) if time_in > 0 else 0.0
        rows.append((name, 100.0 * time_in / total, mean_abs))
    return pd.DataFrame(rows, columns=list(ZONE_COLUMNS))


# --------------------------------------------------------------------------- spectrum

def travel_spectrum(records: list[_Record]) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of travel (% of stroke), averaged over the records.

    Each record has its mean removed and a Hann window applied (the runs do not start and
    end at the same travel, and unwindowed edges would smear every peak); the amplitude is
    corrected for the window's gain, so a sine of amplitude A at a bin's frequency reads A.
    A record sampled irregularly is first interpolated onto its median interval. Records of
    another length are interpolated onto the first record's frequency grid before averaging."""
    spectra = [_amplitude_spectrum(r.time, r.travel) for r in records]
    frequency = spectra[0][0]
    amplitudes = [np.interp(frequency, f, a) for f, a in spectra]
    return frequency, np.mean(amplitudes, axis=0)


def _amplitude_spectrum(time, values) -> tuple[np.ndarray, np.ndarray]:
    time, values = _uniformly_sampled(time, values)
    window = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(values.size) / values.size)   # periodic Hann
    transform = np.fft.rfft((values - values.mean()) * window)
    amplitude = np.abs(transform) / window.sum()
    amplitude[1:] *= 2.0            # the negative frequencies' half
    if values.size % 2 == 0:
        amplitude[-1] /= 2.0        # the Nyquist bin has no mirror
    return np.fft.rfftfreq(values.size, time[1] - time[0]), amplitude


def _uniformly_sampled(time, values) -> tuple[np.ndarray, np.ndarray]:
    steps = np.diff(time)
    step = float(np.median(steps))
    if np.allclose(steps, step, rtol=1e-6, atol=0.0):
        return time, values
    grid = time[0] + step * np.arange(int(math.floor((time[-1] - time[0]) / step)) + 1)
    return grid, np.interp(grid, time, values)


# --------------------------------------------------------------------------- analysis

def analyse(traces: list[pd.DataFrame], x, model, label: str,
            sag_percent: float | None = None, failure: RideFailure | None = None) -> Telemetry:
    """Telemetry of design x over its traces (the FMU's outputs, columns time, x1, v_net, gap).

    model gives m1 and m2 (kg), e.g. problem.ModelConstants. sag_percent is the static
    sag; by default the travel at the first sample of the first trace, which is the static
    equilibrium when the runs start in it (start_mode 'equilibrium'). failure, if given, is
    that of a traced ride that stopped early; it is kept with the numbers (the tables are
    written as computed) for the sheet to show instead of them."""
    if not traces:
        raise ValueError("telemetry needs at least one trace")
    records = [_simulated_record(trace) for trace in traces]
    airtimes = np.concatenate([spell_durations(t["gap"].to_numpy() > 0.0, r.weight)
                               for t, r in zip(traces, records)])
    rim_time, rim_strikes = rim_contact(traces, records)
    if sag_percent is None:
        sag_percent = float(records[0].travel[0])
    analysed = _telemetry(records, label, crossovers_of(x), sag_percent, airtimes, True,
                          natural_frequencies(x, model.m1, model.m2), rim_time, rim_strikes)
    analysed.failure = failure
    return analysed


def rim_contact(traces: list[pd.DataFrame], records: list[_Record]) -> tuple[float, int]:
    """Time with the rim on the ground (x2 <= 0; s, each sample weighted by the time it
    stands for, as the airtimes are) and rim strikes (entries into it) over the traces. A
    trace without x2 counts neither."""
    time, strikes = 0.0, 0
    for trace, record in zip(traces, records):
        if "x2" not in trace:
            continue
        on_rim = trace["x2"].to_numpy(dtype=float) <= 0.0
        time += float(record.weight[on_rim].sum())
        strikes += count_entries(on_rim)
    return time, strikes


def _simulated_record(trace: pd.DataFrame) -> _Record:
    time = trace["time"].to_numpy(dtype=float)
    x1 = trace["x1"].to_numpy(dtype=float)
    return _Record(time, -100.0 * x1, trace["v_net"].to_numpy(dtype=float), sample_durations(time),
                   x1 <= -1.0)


def analyse_measured(frame: pd.DataFrame, stroke_m: float, crossovers: tuple[float, float],
                     label: str) -> Telemetry:
    """Telemetry of a measured travel record (columns time s, travel % of stroke, as from
    read_measured), zoned with the given (v_cross_C, v_cross_R) in m/s.

    Velocity is the derivative of travel in metres, v_net = -d(travel / 100 * stroke_m)/dt
    (second-order differences; negative in compression like the model's), unsmoothed. A
    travel record says nothing about the tire, so there are no airtimes (has_airtime False,
    and the summary says so); sag and natural frequencies are unknown (NaN)."""
    time = frame["time"].to_numpy(dtype=float)
    travel = frame["travel"].to_numpy(dtype=float)
    velocity = -np.gradient(travel / 100.0 * stroke_m, time)
    record = _Record(time, travel, velocity, sample_durations(time), travel >= 100.0)
    return _telemetry([record], label, tuple(map(float, crossovers)), math.nan, np.zeros(0), False,
                      (math.nan, math.nan), math.nan, 0)


def _telemetry(records: list[_Record], label: str, crossovers: tuple[float, float], sag_percent: float,
               airtimes: np.ndarray, has_airtime: bool,
               frequencies: tuple[float, float], rim_time: float = 0.0,
               rim_strikes: int = 0) -> Telemetry:
    travel = np.concatenate([r.travel for r in records])
    velocity = np.concatenate([r.velocity for r in records])
    weight = np.concatenate([r.weight for r in records])
    bottom_outs = sum(count_entries(r.bottomed) for r in records)
    percentiles = {q: weighted_percentile(travel, weight, q) for q in (50, 95, 99)}
    summary = summary_table(percentiles, airtimes, has_airtime, bottom_outs, frequencies, sag_percent,
                            rim_time, rim_strikes)
    return Telemetry(label, travel_histogram(travel, weight), velocity_histogram(velocity, weight),
                     zone_table(velocity, weight, crossovers), crossovers, sag_percent, airtimes,
                     bottom_outs, travel_spectrum(records), frequencies, summary, has_airtime,
                     rim_time, rim_strikes, float(weight.sum()))


def summary_table(percentiles: dict[int, float], airtimes: np.ndarray, has_airtime: bool,
                  bottom_outs: int, frequencies: tuple[float, float], sag_percent: float,
                  rim_time: float = 0.0, rim_strikes: int = 0) -> pd.DataFrame:
    """SUMMARY_COLUMNS rows. With no airborne spell the mean and longest airtime are 0;
    without airtime information (a measured record) the three airtime values are NaN (an
    empty cell in the CSV) and the unit says why."""
    if not has_airtime:
        airtime = [(name, math.nan, NOT_MEASURED)
                   for name in ("airtime_count", "airtime_mean", "airtime_longest")]
    else:
        airtime = [("airtime_count", float(airtimes.size), "count"),
                   ("airtime_mean", float(airtimes.mean()) if airtimes.size else 0.0, "s"),
                   ("airtime_longest", float(airtimes.max()) if airtimes.size else 0.0, "s")]
    rows = [(f"travel_p{q}", value, "% of stroke") for q, value in percentiles.items()]
    rows += airtime
    if has_airtime:
        rows += [("rim_time", rim_time, "s"), ("rim_strikes", float(rim_strikes), "count")]
    else:
        rows += [(name, math.nan, NOT_MEASURED) for name in ("rim_time", "rim_strikes")]
    rows += [("bottom_outs", float(bottom_outs), "count"),
             ("sprung_natural_frequency", frequencies[0], "Hz"),
             ("unsprung_natural_frequency", frequencies[1], "Hz"),
             ("sag", sag_percent, "% of stroke")]
    return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))


# --------------------------------------------------------------------------- measured files

def read_measured(path: str | Path) -> pd.DataFrame:
    """A measured travel record: CSV lines `time,travel` (s, % of stroke), an optional header
    line first, blank lines ignored. Time must increase strictly, every value be finite and
    travel stay within MEASURED_TRAVEL_RANGE. A problem is a one-line ValueError naming the
    file and line."""
    path = Path(path)
    rows: list[tuple[float, float]] = []
    number, first = 0, True
    for number, raw in enumerate(path.read_bytes().splitlines(), start=1):
        text = _decoded(raw, path, number)
        if not text:
            continue
        row = _measured_row(text, path, number, header_allowed=first)
        first = False
        if row is None:
            continue
        if rows and row[0] <= rows[-1][0]:
            raise ValueError(f"{path}, line {number}: time {row[0]:g} s does not increase "
                             f"(the previous row is at {rows[-1][0]:g} s)")
        rows.append(row)
    if len(rows) < MIN_MEASURED_ROWS:
        raise ValueError(f"{path}, line {number}: the file ends after {len(rows)} data rows; "
                         f"at least {MIN_MEASURED_ROWS} are needed")
    return pd.DataFrame(rows, columns=["time", "travel"])


def _decoded(raw: bytes, path: Path, number: int) -> str:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}, line {number}: not UTF-8 text") from None
    return (text.removeprefix("\ufeff") if number == 1 else text).strip()


def _measured_row(text: str, path: Path, number: int, header_allowed: bool) -> tuple[float, float] | None:
    """(time, travel) of a data line, None for the header."""
    fields = [f.strip() for f in text.split(",")]
    if len(fields) == 2 and header_allowed and not _is_number(fields[0]):
        return None
    if len(fields) != 2 or not all(_is_number(f) for f in fields):
        shown = text if len(text) <= 40 else text[:40] + "..."
        raise ValueError(f"{path}, line {number}: expected two numbers 'time,travel', got '{shown}'")
    time, travel = (float(f) for f in fields)
    for name, value in (("time", time), ("travel", travel)):
        if not math.isfinite(value):
            raise ValueError(f"{path}, line {number}: {name} '{value}' is not a finite number")
    low, high = MEASURED_TRAVEL_RANGE
    if not low <= travel <= high:
        raise ValueError(f"{path}, line {number}: travel {travel:g} % is outside [{low:g}, {high:g}] % "
                         f"of the stroke (give travel in % of the stroke)")
    return time, travel


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# --------------------------------------------------------------------------- files

def write_tables(telemetry: Telemetry, directory: str | Path, stem: str = "telemetry") -> list[Path]:
    """<stem>.csv (ZONE_COLUMNS, one row per zone in ZONES order) and <stem>_summary.csv
    (SUMMARY_COLUMNS) in directory."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    zones, summary = directory / f"{stem}.csv", directory / f"{stem}_summary.csv"
    telemetry.zones[list(ZONE_COLUMNS)].to_csv(zones, index=False)
    telemetry.summary[list(SUMMARY_COLUMNS)].to_csv(summary, index=False)
    return [zones, summary]
