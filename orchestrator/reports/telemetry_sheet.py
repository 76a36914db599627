"""The telemetry sheet: a design's simulated runs drawn the way ShockWiz, BYB or Sufni draw
a recorded ride, from a :class:`~orchestrator.analysis.telemetry.Telemetry`.

- :func:`telemetry_figure` / :func:`plot_telemetry`  one design, optionally over a measured
  ride: (a) travel histogram with sag and stroke limits, (b) velocity histogram with the
  four damper zones and their shares of time, (c) airtimes and bottom-outs, (d) the travel
  spectrum with the natural frequencies
- :func:`telemetry_overlay_figure` / :func:`plot_telemetry_overlay`  several designs
  overlaid: travel and velocity histograms and the zone shares as grouped bars

Histograms are drawn as % of time per bin. When bins differ in width (between the
overlaid histograms or within one), every bin is rescaled to the width of the first
histogram's typical bin, so that areas stay comparable, and the axis label says so.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.telemetry import ZONES, Histogram, Telemetry, write_tables
from . import run_figures, style

__all__ = ["MODEL_CAVEAT", "plot_telemetry", "plot_telemetry_overlay", "telemetry_figure",
           "telemetry_overlay_figure", "write_sheet"]

MODEL_CAVEAT = "simulated: quarter-bike model, wheel travel, no leverage ratio"

_SIMULATED = style.SIMULATED
_MEASURED = style.MEASURED
_BEYOND_STROKE = style.BEYOND_STROKE
_ZONE_COLOURS = style.ZONE_COLOURS
_ZONE_NAMES = {"HSC": "high-speed compression", "LSC": "low-speed compression",
               "LSR": "low-speed rebound", "HSR": "high-speed rebound"}
_MIN_LABEL_WIDTH = 0.09     # a zone narrower than this share of the axis is labelled at its edge
_SPECTRUM_REACH = 4.0       # the spectrum is drawn up to this many times the unsprung frequency
_SPECTRUM_MIN_TOP = 20.0    # Hz, and at least this far
_ZONE_LABEL_ROWS = (0.97, 0.77)   # axes heights of the two rows of zone labels
_WIDE_END_BIN = 4.0         # an end bin this many typical widths wide holds a far tail
_HEADINGS = ("(a) travel: where the suspension spends its time",
             "(b) velocity and damper zones: share of time",
             "(c) airtimes, rim contact and bottom-outs",
             "(d) travel spectrum and natural frequencies")


# --------------------------------------------------------------------------- histograms

def _arrays(histogram: Histogram) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(histogram.edges, dtype=float), np.asarray(histogram.percent, dtype=float)


def _validate(telemetry: Telemetry) -> None:
    """Refuse histograms whose edges do not bound their bins, naming the design."""
    for name, histogram in (("travel", telemetry.travel), ("velocity", telemetry.velocity)):
        edges, percent = _arrays(histogram)
        if edges.ndim != 1 or edges.size != percent.size + 1 or percent.size == 0:
            raise ValueError(f"{telemetry.label}: {name} histogram has {edges.size} edges for "
                             f"{percent.size} bins (there must be one edge more than bins)")


def _typical_width(histogram: Histogram) -> float:
    widths = np.diff(np.asarray(histogram.edges, dtype=float))
    widths = widths[np.isfinite(widths) & (widths > 0)]
    return float(np.median(widths)) if widths.size else 1.0


def _uniform(histograms: Sequence[Histogram], width: float) -> bool:
    return all(np.allclose(np.diff(_drawn(h, width)[0]), width, rtol=1e-6) for h in histograms)


def _per_width(histogram: Histogram, width: float) -> np.ndarray:
    """% of time per bin of the given width: unchanged for bins of that width."""
    edges, percent = _arrays(histogram)
    with np.errstate(divide="ignore", invalid="ignore"):
        scaled = percent * width / np.diff(edges)
    return np.where(np.isfinite(scaled), scaled, 0.0)


def _time_label(histograms: Sequence[Histogram], width: float, unit: str) -> str:
    if _uniform(histograms, width):
        return f"Time [%] (bins of {width:.3g} {unit})"
    return f"Time [% per {width:.3g} {unit}]"


def _occupied_range(histograms: Sequence[Histogram]) -> tuple[float, float]:
    """From the first to the last bin that holds any time, over all histograms, as drawn."""
    lows, highs = [], []
    for histogram in histograms:
        edges, values = _drawn(histogram, _typical_width(histogram))
        used = np.flatnonzero(values > 0)
        if used.size:
            lows.append(edges[used[0]])
            highs.append(edges[used[-1] + 1])
    if not lows:
        return 0.0, 0.0
    return float(min(lows)), float(max(highs))


def _fraction_beyond(histogram: Histogram, limit: float, above: bool) -> float:
    """% of time beyond a limit, counting the part of a straddling bin beyond it."""
    edges, percent = _arrays(histogram)
    left, right = edges[:-1], edges[1:]
    width = np.where(right > left, right - left, np.inf)
    beyond = np.clip(right - limit, 0, None) if above else np.clip(limit - left, 0, None)
    return float(np.sum(percent * np.minimum(beyond, width) / width))


def _drawn(histogram: Histogram, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Edges and heights as drawn. An end bin far wider than the others (all the time past
    some far limit) becomes one bin of the given width holding all its time: drawn at its
    true width it would stretch the axis and flatten to nothing."""
    edges, percent = _arrays(histogram)
    edges, values = edges.copy(), _per_width(histogram, width)
    if edges.size > 2 and edges[1] - edges[0] > _WIDE_END_BIN * width:
        edges[0], values[0] = edges[1] - width, percent[0]
    if edges.size > 2 and edges[-1] - edges[-2] > _WIDE_END_BIN * width:
        edges[-1], values[-1] = edges[-2] + width, percent[-1]
    return edges, values


def _stairs(ax, histogram: Histogram, width: float, colour: str, label: str, filled: bool) -> None:
    edges, values = _drawn(histogram, width)
    if filled:
        ax.stairs(values, edges, fill=True, color=colour, alpha=0.45, lw=0, label=label)
        ax.stairs(values, edges, color=colour, lw=1.0)
    else:
        ax.stairs(values, edges, color=colour, lw=1.8, label=label)


# --------------------------------------------------------------------------- (a) travel

def _travel_panel(ax, simulated: Telemetry, measured: Telemetry | None) -> None:
    histograms = [simulated.travel] + ([measured.travel] if measured else [])
    width = _typical_width(simulated.travel)
    low, high = _occupied_range(histograms)
    low, high = min(low, 0.0), max(high, 100.0)
    margin = 0.04 * (high - low)
    ax.set_xlim(low - margin, high + margin)

    # Past the stroke is where the end stops work: shade it so overflow cannot hide.
    ax.axvspan(100.0, high + margin, color=_BEYOND_STROKE, alpha=0.08, lw=0, zorder=0)
    if low < 0:
        ax.axvspan(low - margin, 0.0, color="0.5", alpha=0.08, lw=0, zorder=0)
    _stairs(ax, simulated.travel, width, _SIMULATED, simulated.label, filled=True)
    if measured:
        _stairs(ax, measured.travel, width, _MEASURED, measured.label, filled=False)
    for limit in (0.0, 100.0):
        ax.axvline(limit, color="0.2", lw=1.1, zorder=3)
    ax.set_ylim(0, ax.get_ylim()[1] * 1.45)   # head room for the notes above the bars
    ax.text(0.0, 0.99, " full extension", transform=ax.get_xaxis_transform(), ha="left", va="top",
            fontsize="x-small", color="0.2")
    ax.text(100.0, 0.99, "full compression ", transform=ax.get_xaxis_transform(), ha="right",
            va="top", fontsize="x-small", color="0.2")
    sag = simulated.sag_percent
    if math.isfinite(sag):
        ax.axvline(sag, color="0.1", lw=1.2, ls="--", zorder=3)
        left = sag > 60.0                   # keep the label inside the stroke
        ax.text(sag, 0.80, f"sag {sag:.0f} %" if left else f" sag {sag:.0f} %",
                transform=ax.get_xaxis_transform(), ha="right" if left else "left", va="top",
                fontsize="small")
    _overflow_notes(ax, simulated, measured)
    ax.set_xlabel("Travel [% of stroke] (0 extended, 100 fully compressed)")
    ax.set_ylabel(_time_label(histograms, width, "%"))
    ax.set_title(_HEADINGS[0], loc="left", fontsize="medium")
    ax.grid(True, alpha=0.3)
    if measured:
        ax.legend(loc="center right", fontsize="x-small")


def _overflow_notes(ax, simulated: Telemetry, measured: Telemetry | None) -> None:
    """Say how much time lies past either end of the stroke, on the end stops."""
    lines = ["time on the end stops"]
    for telemetry in (simulated, measured):
        if telemetry is None:
            continue
        compressed = _fraction_beyond(telemetry.travel, 100.0, above=True)
        extended = _fraction_beyond(telemetry.travel, 0.0, above=False)
        who = "" if measured is None else ("simulated: " if telemetry is simulated else "measured: ")
        lines.append(f"{who}{compressed:.1f} % past 100 %, {extended:.1f} % below 0 %")
    ax.text(0.985, 0.91, "\n".join(lines), transform=ax.transAxes, ha="right", va="top",
            fontsize="x-small", color=_BEYOND_STROKE,
            bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1.5))


# --------------------------------------------------------------------------- (b) velocity

def _zone_bounds(crossovers: tuple[float, float]) -> dict[str, tuple[float, float]]:
    v_cross_c, v_cross_r = crossovers
    return {"HSC": (-math.inf, v_cross_c), "LSC": (v_cross_c, 0.0),
            "LSR": (0.0, v_cross_r), "HSR": (v_cross_r, math.inf)}


def _zone_shares(telemetry: Telemetry) -> dict[str, tuple[float, float]]:
    """zone -> (% of time, mean |v| in m/s), in ZONES order whatever the frame's order."""
    rows = telemetry.zones.set_index("zone")
    missing = [z for z in ZONES if z not in rows.index]
    if missing:
        raise ValueError(f"{telemetry.label}: zones lack the row(s) {', '.join(missing)}")
    return {z: (float(rows.loc[z, "time_percent"]), float(rows.loc[z, "mean_abs_velocity"]))
            for z in ZONES}


def _velocity_limits(histograms: Sequence[Histogram], crossovers) -> tuple[float, float]:
    """The occupied range, widened to crossovers near it (far ones stay off scale)."""
    low, high = _occupied_range(histograms)
    low, high, _ = run_figures.rate_range(np.array([low, high]), crossovers)
    return low, high


def _zone_label(zone: str, share: float, mean_speed: float, measured_share: float | None) -> str:
    text = f"{zone} {share:.1f} %"
    if measured_share is not None:
        text += f"\n(measured {measured_share:.1f} %)"
    if math.isfinite(mean_speed) and share > 0:
        text += f"\nmean {mean_speed:.2g} m/s"
    return text


def _velocity_panel(ax, simulated: Telemetry, measured: Telemetry | None) -> None:
    histograms = [simulated.velocity] + ([measured.velocity] if measured else [])
    width = _typical_width(simulated.velocity)
    low, high = _velocity_limits(histograms, simulated.crossovers)
    ax.set_xlim(low, high)
    bounds = _zone_bounds(simulated.crossovers)
    for zone, (start, stop) in bounds.items():
        start, stop = max(start, low), min(stop, high)
        if stop > start:
            ax.axvspan(start, stop, color=_ZONE_COLOURS[zone], alpha=0.7, lw=0, zorder=0)
    ax.axvline(0.0, color="0.35", lw=0.9, zorder=1)
    for name, crossover in zip(("C", "R"), simulated.crossovers):
        if low <= crossover <= high:
            ax.axvline(crossover, color="0.25", lw=0.9, ls="--", zorder=1)
            ax.text(crossover, 0.02, f" $v_{{cross,{name}}}$ = {crossover:.3g} m/s ", rotation=90,
                    transform=ax.get_xaxis_transform(), ha="right", va="bottom",
                    fontsize="x-small", color="0.25")

    _stairs(ax, simulated.velocity, width, _SIMULATED, simulated.label, filled=True)
    if measured:
        _stairs(ax, measured.velocity, width, _MEASURED, measured.label, filled=False)
    ax.set_ylim(0, ax.get_ylim()[1] * 1.8)    # two rows of zone labels sit above the peak
    _label_zones(ax, simulated, measured, bounds, low, high)
    ax.set_xlabel("Net suspension rate $v_{net}$ [m/s] (< 0 compression, > 0 rebound)")
    ax.set_ylabel(_time_label(histograms, width, "m/s"))
    ax.set_title(_HEADINGS[1], loc="left", fontsize="medium")
    ax.grid(True, axis="y", alpha=0.3)
    if measured:
        ax.legend(loc="center right", fontsize="x-small")


def _zone_range(start: float, stop: float) -> str:
    if math.isinf(start):
        return f"below {stop:.3g} m/s"
    if math.isinf(stop):
        return f"above {start:.3g} m/s"
    return f"{start:.3g} to {stop:.3g} m/s"


def _label_zones(ax, simulated, measured, bounds, low, high) -> None:
    shares = _zone_shares(simulated)
    measured_shares = _zone_shares(measured) if measured else {}
    span = high - low
    for row, (zone, (start, stop)) in enumerate(bounds.items()):
        share, mean_speed = shares[zone]
        label = _zone_label(zone, share, mean_speed, measured_shares.get(zone, (None,))[0])
        shown_start, shown_stop = max(start, low), min(stop, high)
        box = dict(facecolor=_ZONE_COLOURS[zone], edgecolor="0.5", lw=0.5, alpha=0.95, pad=2)
        if shown_stop - shown_start >= _MIN_LABEL_WIDTH * span:
            # Neighbouring zones alternate rows, so narrow ones do not overprint each other.
            height = _ZONE_LABEL_ROWS[row % 2]
            ax.text(0.5 * (shown_start + shown_stop), height, label, ha="center", va="top",
                    transform=ax.get_xaxis_transform(), fontsize="x-small", bbox=box)
        else:
            # Too narrow or off scale: in the corner on its side of zero, high-speed zones
            # above low-speed ones.
            right = start >= 0
            where = "off scale" if shown_stop <= shown_start else "narrow"
            height = 0.55 if zone in ("HSC", "HSR") else 0.35
            ax.text(0.99 if right else 0.01, height, f"{label}\n({where}, {_zone_range(start, stop)})",
                    transform=ax.transAxes, ha="right" if right else "left", va="top",
                    fontsize="x-small", bbox=box)


# --------------------------------------------------------------------------- (c) airtime

def _airtime_stats(telemetry: Telemetry) -> tuple[int, float, float]:
    durations = np.asarray(telemetry.airtimes, dtype=float)
    durations = durations[np.isfinite(durations)]
    if not durations.size:
        return 0, math.nan, math.nan
    return int(durations.size), float(durations.mean()), float(durations.max())


def _seconds(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.3f} s"


def _airtime_column(telemetry: Telemetry) -> list[str]:
    """Count, mean and longest airtime; n/a for a record that cannot know them."""
    if not telemetry.has_airtime:
        return ["n/a"] * 3
    count, mean, longest = _airtime_stats(telemetry)
    return [str(count), _seconds(mean), _seconds(longest)]


def rim_share(telemetry: Telemetry) -> float:
    """Time with the rim on the ground, % of the traced time; NaN when unknown."""
    total = telemetry.traced_time
    if not telemetry.has_airtime or not math.isfinite(telemetry.rim_time) or not total > 0:
        return math.nan
    return 100.0 * telemetry.rim_time / total


def _rim_column(telemetry: Telemetry) -> list[str]:
    """Time on the rim (s and % of the traced time) and rim strikes; n/a when unknown."""
    if not telemetry.has_airtime:
        return ["n/a"] * 2
    share = rim_share(telemetry)
    time = f"{telemetry.rim_time:.3f} s" + (f" ({share:.1f} %)" if math.isfinite(share) else "")
    return [time, str(int(telemetry.rim_strikes))]


def _airtime_text(simulated: Telemetry, measured: Telemetry | None) -> str:
    columns = [simulated] + ([measured] if measured else [])
    airtime = [_airtime_column(t) for t in columns]
    rim = [_rim_column(t) for t in columns]
    rows = [("airtimes", [a[0] for a in airtime]),
            ("mean duration", [a[1] for a in airtime]),
            ("longest", [a[2] for a in airtime]),
            ("time on rim", [r[0] for r in rim]),
            ("rim strikes", [r[1] for r in rim]),
            ("bottom-outs", [str(int(t.bottom_outs)) for t in columns])]
    width = max(10, *(len(v) + 2 for _, values in rows for v in values))
    header = "" if measured is None else f"{'':<14}{'simulated':>{width}}{'measured':>{width}}\n"
    return header + "\n".join(f"{name:<14}" + "".join(f"{v:>{width}}" for v in values)
                              for name, values in rows)


def _airtime_panel(ax, simulated: Telemetry, measured: Telemetry | None) -> None:
    drawn = [(t, c) for t, c in ((simulated, _SIMULATED), (measured, _MEASURED))
             if t is not None and t.has_airtime]
    longest = max((_airtime_stats(t)[2] for t, _ in drawn if _airtime_stats(t)[0]), default=math.nan)
    if math.isfinite(longest):
        edges = np.linspace(0.0, longest * 1.05, 13)
        for telemetry, colour in drawn:
            durations = np.asarray(telemetry.airtimes, dtype=float)
            counts, _ = np.histogram(durations[np.isfinite(durations)], edges)
            ax.stairs(counts, edges, fill=telemetry is simulated, color=colour,
                      alpha=0.45 if telemetry is simulated else 1.0, lw=1.8)
        ax.set_ylim(0, ax.get_ylim()[1] * 2.0)    # the numbers go in the upper half
    else:
        ax.set_ylim(0, 1)
        never = "the tire never left the ground" if simulated.has_airtime else "no airtime information"
        ax.text(0.5, 0.3, never, transform=ax.transAxes,
                ha="center", va="center", color="0.4")
    table = ax.text(0.03, 0.96, _airtime_text(simulated, measured), transform=ax.transAxes, ha="left",
                    va="top", family="monospace", fontsize="small",
                    bbox=dict(facecolor="white", edgecolor="0.7", alpha=0.9, pad=3))
    ax.set_xlabel("Airtime duration [s]")
    ax.set_ylabel("Airtimes [count]")
    share = rim_share(simulated)
    if math.isfinite(share) and simulated.rim_strikes:
        # Just below the table, whatever its width: beside it, it would run into it.
        ax.annotate(f"rim on the ground {share:.1f} % of the time "
                    f"({simulated.rim_strikes} rim strike{'s' if simulated.rim_strikes != 1 else ''})",
                    xy=(0.0, 0.0), xycoords=table, xytext=(0, -8), textcoords="offset points",
                    ha="left", va="top", fontsize="small", color=style.RIM_TEXT, fontweight="bold",
                    gid="rim_note")
    ax.set_title(_HEADINGS[2], loc="left", fontsize="medium")
    ax.grid(True, alpha=0.3)


# --------------------------------------------------------------------------- (d) spectrum

def _positive_spectrum(telemetry: Telemetry) -> tuple[np.ndarray, np.ndarray]:
    frequency, amplitude = (np.asarray(a, dtype=float) for a in telemetry.spectrum)
    if frequency.shape != amplitude.shape:
        raise ValueError(f"{telemetry.label}: spectrum has {frequency.size} frequencies for "
                         f"{amplitude.size} amplitudes")
    keep = np.isfinite(frequency) & np.isfinite(amplitude) & (frequency > 0) & (amplitude > 0)
    return frequency[keep], amplitude[keep]


def _spectrum_limits(ax, telemetry: Telemetry, frequency: np.ndarray, amplitude: np.ndarray) -> None:
    """Up to a few times the unsprung frequency: beyond it the travel has decayed by
    orders of magnitude and says nothing a rider feels."""
    unsprung = telemetry.natural_frequencies[1]
    reach = _SPECTRUM_REACH * unsprung if math.isfinite(unsprung) and unsprung > 0 else math.inf
    top = min(float(frequency.max()), max(reach, _SPECTRUM_MIN_TOP))
    shown = amplitude[frequency <= top]
    ax.set_xlim(float(frequency.min()), top)
    if shown.size:
        ax.set_ylim(float(shown.min()) / 2.0, float(shown.max()) * 3.0)


def _spectrum_panel(ax, simulated: Telemetry, measured: Telemetry | None) -> None:
    frequency, amplitude = _positive_spectrum(simulated)
    ax.plot(frequency, amplitude, color=_SIMULATED, lw=1.2, label=simulated.label)
    if measured:
        ax.plot(*_positive_spectrum(measured), color=_MEASURED, lw=1.2, label=measured.label)
    if frequency.size:
        ax.set_xscale("log")
        ax.set_yscale("log")
        _spectrum_limits(ax, simulated, frequency, amplitude)
    for name, value in zip(("sprung", "unsprung"), simulated.natural_frequencies):
        if math.isfinite(value) and value > 0:
            ax.axvline(value, color="0.15", lw=1.0, ls="--")
            ax.text(value, 0.02, f" {name} {value:.2g} Hz", transform=ax.get_xaxis_transform(),
                    ha="left", va="bottom", fontsize="x-small", rotation=90)
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel("Travel amplitude [% of stroke]")
    ax.set_title(_HEADINGS[3], loc="left", fontsize="medium")
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", alpha=0.12)
    if measured:
        ax.legend(loc="lower left", fontsize="x-small")


# --------------------------------------------------------------------------- one design

def telemetry_figure(telemetry: Telemetry, measured: Telemetry | None = None,
                     title: str | None = None) -> Figure:
    """The telemetry sheet of one design as a Figure; fig.axes are the panels (a)-(d). The
    sheet of a failed ride says FAILED in its title and shows the failure in every panel
    instead of the statistics of a ride that did not happen."""
    for given in (telemetry, measured):
        if given is not None:
            _validate(given)
    fig = style.figure(13.0, 9.0)
    grid = fig.add_gridspec(2, 5, height_ratios=[1.15, 1.0])
    panels = (fig.add_subplot(grid[0, :2]), fig.add_subplot(grid[0, 2:]),
              fig.add_subplot(grid[1, :2]), fig.add_subplot(grid[1, 2:]))
    default = f"Telemetry: {telemetry.label}"
    if telemetry.failure is not None:
        for ax, heading in zip(panels, _HEADINGS):
            _failed_panel(ax, heading, telemetry.failure)
        style.title(fig, telemetry.failure.titled(title or default), default)
        return fig
    for ax, draw in zip(panels, (_travel_panel, _velocity_panel, _airtime_panel, _spectrum_panel)):
        draw(ax, telemetry, measured)
    style.title(fig, title, default)
    if measured is not None:
        # A figure-level label, so the layout makes room for it.
        fig.supxlabel(f"{MODEL_CAVEAT}  |  {measured.label}: as recorded. "
                      "Compare shapes, not exact values.", fontsize="small", color="0.15")
    return fig


def _failed_panel(ax, heading: str, failure) -> None:
    """A panel of a failed ride's sheet: its heading and the failure, no statistic."""
    ax.set_title(heading, loc="left", fontsize="medium")
    ax.set_xticks([])
    ax.set_yticks([])
    style.failure_note(ax, failure.note())


def plot_telemetry(telemetry: Telemetry, path: str | Path, measured: Telemetry | None = None,
                   title: str | None = None) -> Path:
    """Write the telemetry sheet of one design (optionally over a measured ride) as a PNG."""
    return style.save(telemetry_figure(telemetry, measured, title), path)


# --------------------------------------------------------------------------- several designs

def _zone_bars(ax, telemetries: Mapping[str, Telemetry], colours: Mapping[str, str]) -> None:
    count = len(telemetries)
    positions = np.arange(len(ZONES))
    width = 0.8 / max(count, 1)
    for k, (label, telemetry) in enumerate(telemetries.items()):
        shares = [_zone_shares(telemetry)[z][0] for z in ZONES]
        offset = (k - (count - 1) / 2) * width
        bars = ax.bar(positions + offset, shares, width * 0.92, color=colours[label], label=label)
        if count <= 6:
            ax.bar_label(bars, fmt="%.1f", fontsize="x-small", padding=1)
    for position, zone in zip(positions, ZONES):
        ax.axvspan(position - 0.45, position + 0.45, color=_ZONE_COLOURS[zone], alpha=0.6, lw=0,
                   zorder=0)
    ax.set_xticks(positions, [f"{z}\n{_ZONE_NAMES[z]}" for z in ZONES], fontsize="small")
    ax.set_xlim(-0.5, len(ZONES) - 0.5)
    ax.set_ylim(0, ax.get_ylim()[1] * 1.12)
    ax.set_ylabel("Time in zone [%]")
    ax.set_title("(c) damper zones, each tuning's own crossovers: share of time", loc="left",
                 fontsize="medium")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_axisbelow(True)


def _overlay_travel(ax, telemetries: Mapping[str, Telemetry], colours) -> None:
    histograms = [t.travel for t in telemetries.values()]
    width = _typical_width(histograms[0])
    low, high = _occupied_range(histograms)
    low, high = min(low, 0.0), max(high, 100.0)
    margin = 0.04 * (high - low)
    ax.set_xlim(low - margin, high + margin)
    ax.axvspan(100.0, high + margin, color=_BEYOND_STROKE, alpha=0.08, lw=0, zorder=0)
    for label, telemetry in telemetries.items():
        _stairs(ax, telemetry.travel, width, colours[label], label, filled=False)
        if math.isfinite(telemetry.sag_percent):
            ax.axvline(telemetry.sag_percent, color=colours[label], lw=1.0, ls=":")
    for limit in (0.0, 100.0):
        ax.axvline(limit, color="0.2", lw=1.1)
    ax.set_ylim(0, ax.get_ylim()[1] * 1.1)
    ax.text(0.99, 0.97, "dotted: each tuning's sag\nshaded: past full compression",
            transform=ax.transAxes, ha="right", va="top", fontsize="x-small", color="0.3")
    ax.set_xlabel("Travel [% of stroke] (0 extended, 100 fully compressed)")
    ax.set_ylabel(_time_label(histograms, width, "%"))
    ax.set_title("(a) travel", loc="left", fontsize="medium")
    ax.grid(True, alpha=0.3)


def _overlay_velocity(ax, telemetries: Mapping[str, Telemetry], colours) -> None:
    histograms = [t.velocity for t in telemetries.values()]
    width = _typical_width(histograms[0])
    crossovers = [c for t in telemetries.values() for c in t.crossovers]
    low, high = _velocity_limits(histograms, crossovers)
    ax.set_xlim(low, high)
    ax.axvspan(low, 0.0, color=_ZONE_COLOURS["LSC"], alpha=0.6, lw=0, zorder=0)
    ax.axvspan(0.0, high, color=_ZONE_COLOURS["LSR"], alpha=0.6, lw=0, zorder=0)
    ax.axvline(0.0, color="0.35", lw=0.9)
    for label, telemetry in telemetries.items():
        _stairs(ax, telemetry.velocity, width, colours[label], label, filled=False)
        for crossover in telemetry.crossovers:
            if low <= crossover <= high:
                ax.axvline(crossover, color=colours[label], lw=1.0, ls="--")
    ax.set_ylim(0, ax.get_ylim()[1] * 1.1)
    ax.text(0.01, 0.97, "compression", transform=ax.transAxes, ha="left", va="top",
            fontsize="x-small", color="0.3")
    ax.text(0.99, 0.97, "rebound\ndashed: each tuning's crossovers", transform=ax.transAxes,
            ha="right", va="top", fontsize="x-small", color="0.3")
    ax.set_xlabel("Net suspension rate $v_{net}$ [m/s]")
    ax.set_ylabel(_time_label(histograms, width, "m/s"))
    ax.set_title("(b) velocity", loc="left", fontsize="medium")
    ax.grid(True, axis="y", alpha=0.3)


def telemetry_overlay_figure(telemetries: Mapping[str, Telemetry], title: str | None = None) -> Figure:
    """Travel and velocity histograms of several designs overlaid, with their zone shares
    as grouped bars; the mapping's keys are the legend labels."""
    if not telemetries:
        raise ValueError("no telemetry to overlay: give at least one design's Telemetry")
    for given in telemetries.values():
        _validate(given)
    colours = style.optimizer_colours(list(telemetries))
    fig = style.figure(13.0, 8.5)
    grid = fig.add_gridspec(2, 2, height_ratios=[1.0, 0.9])
    ax_travel, ax_velocity = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_zones = fig.add_subplot(grid[1, :])
    _overlay_travel(ax_travel, telemetries, colours)
    _overlay_velocity(ax_velocity, telemetries, colours)
    _zone_bars(ax_zones, telemetries, colours)
    handles, labels = ax_zones.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 3),
               fontsize="small")
    style.title(fig, title, "Telemetry of the tunings compared")
    return fig


def plot_telemetry_overlay(telemetries: Mapping[str, Telemetry], path: str | Path,
                           title: str | None = None) -> Path:
    """Write the overlay of several designs' telemetry as a PNG."""
    return style.save(telemetry_overlay_figure(telemetries, title), path)


def write_sheet(telemetry: Telemetry, directory: str | Path, measured: Telemetry | None = None,
                title: str | None = None) -> list[Path]:
    """telemetry.csv, telemetry_summary.csv and the telemetry.png sheet (with the measured
    record drawn over the simulated one when given, whose own tables are then
    telemetry_measured.csv and telemetry_measured_summary.csv)."""
    written = write_tables(telemetry, directory)
    if measured is not None:
        written += write_tables(measured, directory, "telemetry_measured")
    written.append(plot_telemetry(telemetry, Path(directory) / "telemetry.png", measured=measured,
                                  title=title))
    return written
