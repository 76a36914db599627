"""Figures of one simulated ride (the paper's Figs. 2-4), from its trace.

A *trace* is a DataFrame with the FMU's outputs sampled over one ride (columns ``time, y1,
v1, a1, y2, v2, a2, yg, x1, x2, v_net, b1, k1_mod, k2_mod, gap, ...``, SI units). Design
parameters are a dict of SI values with keys ``k1, k2, b_RH, b_RL, b_CL, b_CH, v_cross_R,
v_cross_C`` and optionally ``damping_steepness``.

- :func:`plot_positions`  ground, wheel and frame position (Fig. 2), with heights above ground
- :func:`plot_travel`     normalized suspension travel and tire height with the spring
  multipliers (Fig. 3)
- :func:`plot_damping`    net suspension rate with the damping curve (Fig. 4)
- :func:`plot_run`        the three above for one ride

A failed ride (one that stopped before its end) is drawn as far as it went: each figure says
FAILED in its title, with the time reached and the reason, and its first panel says so too.

Shading in the positions and travel figures marks the ride events of the trace: grey where
the tire is off the ground (x2 > 1), red where it is fully compressed and the rim is on the
ground (x2 <= 0). Each appears in the legend only when the trace has it.
:func:`positions_figure`, :func:`travel_figure` and :func:`damping_figure` return the figures
unsaved.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import FuncFormatter

from ..analysis.failed_ride import RideFailure
from ..physics import damping_curve
from . import style
from .drawing import INLINE

__all__ = ["damping_figure", "plot_damping", "plot_positions", "plot_run",
           "plot_travel", "positions_figure", "travel_figure"]

_MULTIPLIER_FLOOR = 1e-3            # lower end of the spring multiplier axis
_CROSSOVER_REACH = 1.5              # crossovers farther out than this x the data go off scale


def _require(trace: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in trace.columns]
    if missing:
        raise KeyError(f"trace lacks column(s) {missing}; it has {list(trace.columns)}")


def _column(trace: pd.DataFrame, name: str) -> np.ndarray:
    return trace[name].to_numpy(dtype=float)


@dataclass(frozen=True)
class _Shading:
    """One kind of ride event shaded over the full height of the run figures' panels."""
    name: str                                      # the gid of its shaded areas
    label: str                                     # its legend entry
    colour: str
    alpha: float
    where: Callable[[np.ndarray], np.ndarray]      # x2 -> True during the event

    def mask(self, trace: pd.DataFrame) -> np.ndarray:
        return self.where(_column(trace, "x2"))

    def shade(self, ax, time: np.ndarray, mask: np.ndarray) -> bool:
        """Shade where mask is true over the full height of ``ax``; True if anywhere."""
        if not mask.any():
            return False
        ax.fill_between(time, 0.0, 1.0, where=mask, transform=ax.get_xaxis_transform(),
                        color=self.colour, alpha=self.alpha, linewidth=0.0, step="mid", zorder=0,
                        gid=self.name)
        return True

    def patch(self) -> Patch:
        return Patch(facecolor=self.colour, alpha=self.alpha + 0.2, linewidth=0.0, label=self.label)


AIRBORNE = _Shading("airborne", "tire airborne (x2 > 1)", style.AIR, style.AIR_ALPHA, lambda x2: x2 > 1.0)
RIM_CONTACT = _Shading("rim_contact", "rim on the ground (x2 <= 0)", style.RIM, style.RIM_ALPHA,
                       lambda x2: x2 <= 0.0)
_EVENTS = (AIRBORNE, RIM_CONTACT)


def _shade_events(axes, trace: pd.DataFrame) -> list[Patch]:
    """Shade every ride event of the trace on each of ``axes``; the legend patches of those
    that occur, in the order of _EVENTS."""
    time = _column(trace, "time")
    patches = []
    for event in _EVENTS:
        mask = event.mask(trace)
        if any([event.shade(ax, time, mask) for ax in axes]):
            patches.append(event.patch())
    return patches


def _tire_thickness(trace: pd.DataFrame) -> float | None:
    """The unloaded tire height implied by the trace: x2 = (y2 - yg) / T."""
    x2 = _column(trace, "x2")
    height = _column(trace, "y2") - _column(trace, "yg")
    usable = np.isfinite(x2) & np.isfinite(height) & (np.abs(x2) > 0.05)
    if not usable.any():
        return None
    value = float(np.median(height[usable] / x2[usable]))
    return value if value > 0 else None


def _title(fig: Figure, title: str | None, default: str, failure: RideFailure | None) -> None:
    """The figure's title; a failed ride's says FAILED, when and why, and its first panel
    carries the failure's note, so that the trace cannot be read as a whole ride."""
    if failure is None:
        style.title(fig, title, default)
        return
    style.title(fig, failure.titled(title or default), default)
    style.failure_note(fig.axes[0], failure.note())


def _finish_time_axis(ax, time: np.ndarray) -> None:
    ax.set_xlabel("Time [s]")
    if time.size and np.isfinite(time).all():
        ax.set_xlim(time[0], time[-1])



# --------------------------------------------------------------------------- Fig. 2

def positions_figure(trace: pd.DataFrame, title: str | None = None,
                     failure: RideFailure | None = None) -> Figure:
    """Ground, wheel and frame position against time (the paper's Fig. 2) as a Figure;
    fig.axes are the panels (a)-(c).

    Three panels on a common time axis: (a) the positions as simulated, yg, y2 and y1,
    which show the terrain trend; (b) the frame and (c) the wheel height above the local
    ground, y1 - yg and y2 - yg, which show the motion at a readable scale. Panel (c)
    marks the unloaded tire height: above that line the tire is off the ground; at or
    below the ground line it is fully compressed, the rim on the ground.
    """
    _require(trace, ["time", "y1", "y2", "yg", "x2"])
    t = _column(trace, "time")
    y1, y2, yg = _column(trace, "y1"), _column(trace, "y2"), _column(trace, "yg")
    thickness = _tire_thickness(trace)

    fig = style.figure(8.0, 7.0)
    ax_abs, ax_frame, ax_wheel = fig.subplots(3, 1, sharex=True,
                                              gridspec_kw={"height_ratios": [1.3, 1.0, 1.0]})

    ax_abs.plot(t, yg, color=style.GROUND, lw=1.4, label="ground $y_g$")
    ax_abs.plot(t, y2, color=style.WHEEL, lw=1.0, label="wheel $y_2$")
    ax_abs.plot(t, y1, color=style.FRAME, lw=1.0, label="frame $y_1$")
    low = np.nanmin(yg) if yg.size else 0.0
    ax_abs.fill_between(t, yg, low - 0.05 * (np.nanmax(y1) - low + 1e-9), color=style.GROUND,
                        alpha=0.15, linewidth=0.0)
    ax_abs.set_ylabel("Position [m]")
    ax_abs.set_title("(a) positions", loc="left", fontsize="medium")
    ax_abs.legend(loc="upper right", ncols=3, fontsize="small")
    ax_abs.text(0.01, 0.04, "at this scale the wheel hides the ground: (b) and (c) show the\n"
                "heights above the local ground", transform=ax_abs.transAxes, fontsize="x-small",
                color="0.3", va="bottom")

    frame_height = y1 - yg
    ax_frame.plot(t, frame_height, color=style.FRAME, lw=1.0)
    ax_frame.set_ylabel("Frame $y_1 - y_g$ [m]")
    ax_frame.set_title("(b) frame height above ground", loc="left", fontsize="medium")

    wheel_height = y2 - yg
    ax_wheel.plot(t, wheel_height, color=style.WHEEL, lw=1.0, label="wheel $y_2 - y_g$")
    ax_wheel.axhline(0.0, color=style.GROUND, lw=1.2, label="ground")
    if thickness is not None:
        ax_wheel.axhline(thickness, color="0.3", lw=0.9, ls="--",
                         label=f"unloaded tire height ({thickness * 1000:.1f} mm)")
    ax_wheel.set_ylabel("Wheel $y_2 - y_g$ [m]")
    ax_wheel.set_title("(c) wheel height above ground", loc="left", fontsize="medium")

    panels = (ax_abs, ax_frame, ax_wheel)
    patches = _shade_events(panels, trace)
    for ax in panels:
        ax.grid(True, alpha=0.3)
    handles, _ = ax_wheel.get_legend_handles_labels()
    handles += patches
    ax_wheel.legend(handles=handles, loc="upper right", fontsize="small",
                    ncols=len(handles) if len(handles) <= 4 else 3)
    finite = wheel_height[np.isfinite(wheel_height)]
    top = max(float(finite.max()) if finite.size else 0.0, thickness or 0.0)
    bottom = min(float(finite.min()) if finite.size else 0.0, 0.0)
    ax_wheel.set_ylim(bottom - 0.05 * (top - bottom), top + 0.45 * (top - bottom))
    _finish_time_axis(ax_wheel, t)

    _title(fig, title, "Ground, wheel and frame position", failure)
    return fig


def plot_positions(trace: pd.DataFrame, path: str | Path, title: str | None = None,
                   failure: RideFailure | None = None) -> Path:
    """Write :func:`positions_figure` of the trace as a PNG."""
    return style.save(positions_figure(trace, title, failure), path)


# --------------------------------------------------------------------------- Fig. 3

def _limits_showing(values: np.ndarray, low: float, high: float, margin: float) -> tuple[float, float]:
    """Axis limits over the finite values that always show [low, high] (the reference lines),
    widened by margin of the span."""
    finite = values[np.isfinite(values)]
    low = min(float(finite.min()), low) if finite.size else low
    high = max(float(finite.max()), high) if finite.size else high
    pad = margin * (high - low)
    return low - pad, high + pad


def travel_figure(trace: pd.DataFrame, k1: float, k2: float, title: str | None = None,
                  failure: RideFailure | None = None) -> Figure:
    """Suspension travel, tire height and the spring multipliers (the paper's Fig. 3) as a
    Figure; fig.axes are the panels (a)-(c) on a common time axis.

    (a) the suspension travel in % of stroke, as the telemetry sheet shows it: 0 % at full
    extension, 100 % at full compression (travel = -100 x1); (b) the normalized tire height
    x2 with the unloaded contact x2 = 1 and the rim on the ground x2 = 0; (c) the spring
    multipliers k1_mod/k1 and k2_mod/k2 on a logarithmic axis. ``k1``, ``k2`` are the
    nominal spring rates [N/m] of the run. The shading shows where the tire is off the
    ground (x2 > 1) and where the rim is on the ground (x2 <= 0).
    """
    _require(trace, ["time", "x1", "x2", "k1_mod", "k2_mod"])
    if not (k1 > 0 and k2 > 0):
        raise ValueError(f"spring rates must be positive, got k1={k1}, k2={k2}")
    t = _column(trace, "time")
    travel, x2 = -100.0 * _column(trace, "x1"), _column(trace, "x2")
    m1 = _column(trace, "k1_mod") / k1
    m2 = _column(trace, "k2_mod") / k2

    fig = style.figure(9.0, 7.2)
    ax, ax_tire, ax_mult = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [1.4, 1.0, 0.8]})
    patches = _shade_events((ax, ax_tire, ax_mult), trace)

    ax.plot(t, travel, color=style.X1, lw=1.4, label="suspension travel $-100\\,x_1$")
    ax.axhline(0.0, color=style.X1, lw=1.0, ls="--", label="full extension (0 %)")
    ax.axhline(100.0, color=style.X1, lw=1.0, ls=":", label="full compression (100 %)")
    ax.set_ylim(*_limits_showing(travel, 0.0, 100.0, 0.05))
    ax.set_ylabel("Travel [% of stroke]")
    ax.set_title("(a) suspension travel (0 % extended, 100 % fully compressed)", loc="left",
                 fontsize="medium")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")

    ax_tire.plot(t, x2, color=style.X2, lw=1.2, label="tire height $x_2$")
    ax_tire.axhline(1.0, color=style.X2, lw=1.0, ls="--", label="unloaded contact $x_2 = 1$")
    ax_tire.axhline(0.0, color=style.RIM, lw=1.0, ls=":", label="$x_2 = 0$: rim on the ground")
    ax_tire.set_ylim(*_limits_showing(x2, 0.0, 1.0, 0.08))
    ax_tire.set_ylabel("Tire height $x_2$ [-]")
    ax_tire.set_title("(b) normalized tire height (1 unloaded, 0 rim on the ground)", loc="left",
                      fontsize="medium")
    ax_tire.legend(handles=ax_tire.get_legend_handles_labels()[0] + patches,
                   loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")

    ax_mult.plot(t, m1, color=style.X1_LIGHT, lw=0.9, label="$k_{1,mod}/k_1$")
    ax_mult.set_yscale("log")
    positive = np.concatenate((m1[m1 > 0], m2[m2 > 0]))
    clipped = False
    if positive.size:
        lo, hi = float(positive.min()), float(positive.max())
        # While airborne k2_mod/k2 collapses to ~exp(-10 x2); those decades carry no
        # information beyond "no tire force", so the axis stops at _MULTIPLIER_FLOOR.
        clipped = lo < _MULTIPLIER_FLOOR
        ax_mult.set_ylim(max(min(lo, 0.5) / 2.0, _MULTIPLIER_FLOOR), max(hi, 2.0) * 2.0)
    ax_mult.plot(t, m2, color=style.X2_LIGHT, lw=0.9,
                 label="$k_{2,mod}/k_2$" + (", ~0 in the air" if clipped else ""))
    ax_mult.set_ylabel("$k_{mod}/k$ [-]")
    ax_mult.set_title("(c) spring multipliers (log scale)", loc="left", fontsize="medium")
    ax_mult.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    for panel in (ax, ax_tire, ax_mult):
        panel.grid(True, alpha=0.3)
    _finish_time_axis(ax_mult, t)

    _title(fig, title, "Suspension travel and tire displacement", failure)
    return fig


def plot_travel(trace: pd.DataFrame, k1: float, k2: float, path: str | Path,
                title: str | None = None, failure: RideFailure | None = None) -> Path:
    """Write :func:`travel_figure` of the trace as a PNG."""
    return style.save(travel_figure(trace, k1, k2, title, failure), path)


# --------------------------------------------------------------------------- Fig. 4

def rate_range(v_net: np.ndarray, crossovers: Sequence[float]) -> tuple[float, float, list[float]]:
    """Rate axis limits: the observed range, widened to show the crossovers within
    _CROSSOVER_REACH times the largest observed rate, plus a margin.
    Returns (low, high, crossovers left off the axis)."""
    finite = v_net[np.isfinite(v_net)]
    lo = float(finite.min()) if finite.size else 0.0
    hi = float(finite.max()) if finite.size else 0.0
    reach = max(abs(lo), abs(hi))
    off_scale = []
    for vc in crossovers:
        if not math.isfinite(vc):
            continue
        if reach == 0.0 or abs(vc) <= _CROSSOVER_REACH * reach:
            lo, hi = min(lo, vc), max(hi, vc)
        else:
            off_scale.append(vc)
    span = hi - lo
    if span <= 0.0:
        span = max(abs(hi), 1.0)
    margin = 0.12 * span
    return lo - margin, hi + margin, off_scale


def plot_damping(trace: pd.DataFrame, params: Mapping[str, float], path: str | Path,
                 title: str | None = None, failure: RideFailure | None = None) -> Path:
    """Write :func:`damping_figure` of the trace as a PNG."""
    return style.save(damping_figure(trace, params, title, failure), path)


def damping_figure(trace: pd.DataFrame, params: Mapping[str, float], title: str | None = None,
                   failure: RideFailure | None = None) -> Figure:
    """Net suspension rate against time beside the damping curve (the paper's Fig. 4).

    The two panels share the rate axis: the left shows v_net(t), the right the damping
    coefficient b1(vn) from :func:`damping_curve` over the observed rates and somewhat
    beyond, with the run's (v_net, b1) samples on it. Background bands mark the four
    damping regimes and dashed lines the crossover rates v_cross_R and v_cross_C.
    """
    _require(trace, ["time", "v_net", "b1"])
    t = _column(trace, "time")
    vn = _column(trace, "v_net")
    b1 = _column(trace, "b1")
    vc_r, vc_c = float(params["v_cross_R"]), float(params["v_cross_C"])
    lo, hi, off_scale = rate_range(vn, (vc_r, vc_c))

    fig = style.figure(10.5, 4.8)
    ax_t, ax_b = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [2.3, 1.0]})

    # Regime bands, identical in both panels.
    bands = [("CH", -np.inf, vc_c), ("CL", vc_c, 0.0), ("RL", 0.0, vc_r), ("RH", vc_r, np.inf)]
    names = {"CH": "compression, high speed", "CL": "compression, low speed",
             "RL": "rebound, low speed", "RH": "rebound, high speed"}
    for ax in (ax_t, ax_b):
        for key, start, stop in bands:
            start, stop = max(start, lo), min(stop, hi)
            if stop > start:
                ax.axhspan(start, stop, color=style.REGIME_COLOURS[key], alpha=0.6, lw=0, zorder=0)
        ax.axhline(0.0, color="0.35", lw=0.8, zorder=1)
        for vc in (vc_r, vc_c):
            if lo <= vc <= hi:
                ax.axhline(vc, color="0.25", lw=0.9, ls="--", zorder=1)
        ax.grid(True, alpha=0.3)

    ax_t.plot(t, vn, color=style.RATE, lw=0.9, zorder=2)
    ax_t.set_ylim(lo, hi)
    ax_t.set_ylabel("Net suspension rate $v_{net} = v_1 - v_2$ [m/s]")
    ax_t.set_title("(a) net suspension rate (> 0 rebound, < 0 compression)", loc="left",
                   fontsize="medium")
    _finish_time_axis(ax_t, t)
    crossings = ((vc_r, r"$v_{cross,R}$", "RH"), (vc_c, r"$v_{cross,C}$", "CH"))
    for vc, name, beyond in crossings:
        label = f"{name} = {vc:.3g} m/s"
        if lo <= vc <= hi:
            ax_t.annotate(label, xy=(0.995, vc), xycoords=("axes fraction", "data"),
                          ha="right", va="bottom", fontsize="x-small", color="0.2")
        elif vc in off_scale:
            above = vc > 0
            b_beyond = float(params["b_" + beyond]) / 1000.0
            ax_t.annotate(f"{label} off scale {'above' if above else 'below'}; "
                          f"beyond it $b_{{{beyond}}}$ = {b_beyond:.3g} kN·s/m",
                          xy=(0.995, 0.98 if above else 0.02), xycoords="axes fraction",
                          ha="right", va="top" if above else "bottom", fontsize="x-small",
                          color="0.2", bbox=dict(facecolor="white", edgecolor="none",
                                                 alpha=0.8, pad=1))

    grid = np.linspace(lo, hi, 1201)
    curve = damping_curve(params, grid) / 1000.0
    ax_b.scatter(b1 / 1000.0, vn, s=16, color=style.RATE, alpha=0.2, lw=0, zorder=3,
                 label="run samples $(v_{net}, b_1)$")
    ax_b.plot(curve, grid, color="black", lw=1.1, zorder=4, label="$b_1(v_{net})$, Eq. 3a")
    ax_b.set_xlabel("Damping coefficient $b_1$ [kN·s/m]")
    ax_b.set_title("(b) damping curve", loc="left", fontsize="medium")
    values = np.concatenate((curve, b1[np.isfinite(b1)] / 1000.0))
    b_lo, b_hi = float(values.min()), float(values.max())
    pad = 0.12 * (b_hi - b_lo) if b_hi > b_lo else max(0.1 * abs(b_hi), 0.05)
    ax_b.set_xlim(max(0.0, b_lo - pad) if b_lo >= 0 else b_lo - pad, b_hi + 2.2 * pad)
    ax_b.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:.3g}"))
    x_lo, x_hi = ax_b.get_xlim()
    for key, start, stop in bands:
        start, stop = max(start, lo), min(stop, hi)
        if stop - start > 0.06 * (hi - lo):
            b_key = float(params["b_" + key]) / 1000.0
            # Write on the side of the panel away from this regime's branch of the curve.
            right = b_key < 0.5 * (x_lo + x_hi)
            ax_b.text(0.98 if right else 0.02, 0.5 * (start + stop),
                      f"{names[key]}\n$b_{{{key}}}$ = {b_key:.3g} kN·s/m",
                      transform=ax_b.get_yaxis_transform(), ha="right" if right else "left",
                      va="center", fontsize="x-small", color="0.25", zorder=5)
    ax_b.legend(loc="best", fontsize="x-small", markerscale=1.5)

    _title(fig, title, "Net suspension motion rate and damping coefficient", failure)
    return fig


# --------------------------------------------------------------------------- one run

def plot_run(trace: pd.DataFrame, params: Mapping[str, float], directory: str | Path,
             stem: str, title: str | None = None, drawer=INLINE,
             failure: RideFailure | None = None) -> list[Path]:
    """Write the three run figures as ``{stem}_positions.png``, ``{stem}_travel.png`` and
    ``{stem}_damping.png`` in ``directory`` (created if missing). ``title``, if given,
    prefixes each figure's own title; ``failure``, that of a ride that stopped early, is
    named in each (:func:`_title`). ``drawer`` draws them (reports/drawing.py; by default
    now, in this process)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)

    def titled(default: str) -> str | None:
        return None if title is None else f"{title}: {default}"

    paths = [directory / f"{stem}_{kind}.png" for kind in ("positions", "travel", "damping")]
    drawer.submit(plot_positions, trace, paths[0], titled("ground, wheel and frame position"), failure)
    drawer.submit(plot_travel, trace, float(params["k1"]), float(params["k2"]), paths[1],
                  titled("suspension travel and tire displacement"), failure)
    drawer.submit(plot_damping, trace, dict(params), paths[2], titled("net suspension rate and damping"),
                  failure)
    return paths
