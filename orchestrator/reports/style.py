"""The look every figure shares: one colour per physical quantity and per optimizer, the figure
size and resolution, and how a figure is made and written.

Figures are built as :class:`matplotlib.figure.Figure` objects on an Agg canvas, never
through pyplot: nothing is registered with a GUI, the user's backend is left alone, and a
figure is freed as soon as it has been written.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 120

# One colour per physical quantity, the same in every figure.
GROUND = "#8c6d46"
WHEEL = "#d62728"
FRAME = "#1f77b4"
X1 = "#1f77b4"
X2 = "#ff7f0e"
X1_LIGHT = "#9ecae1"
X2_LIGHT = "#fdc38d"
AIR = "#c7c7c7"
AIR_ALPHA = 0.25
RIM = "#c44e52"
RIM_ALPHA = 0.22
REGIME_COLOURS = {             # background bands of the damping regimes
    "CH": "#fdd0a2",
    "CL": "#fee6ce",
    "RL": "#deebf7",
    "RH": "#c6dbef",
}
IMPLAUSIBLE = "#b2182b"        # a tuning no rider could fit
FAILED = "#b2182b"             # a ride that stopped before its end
RATE = "#08519c"               # net suspension rate v_net (damping figure, comparison scores)
SIMULATED = "#2171b5"          # the telemetry sheet's simulated record
MEASURED = "#e6550d"           # ... and a measured one drawn beside it
BEYOND_STROKE = "#d62728"      # travel past full compression
RIM_TEXT = "#a50f15"           # notes on rim contact
ZONE_COLOURS = {               # the telemetry's damper zones, in the damping regime colours
    "HSC": REGIME_COLOURS["CH"],
    "LSC": REGIME_COLOURS["CL"],
    "LSR": REGIME_COLOURS["RL"],
    "HSR": REGIME_COLOURS["RH"],
}
IDENTICAL_TOLERANCE = 1e-12    # relative: curves or scores closer than this are the same
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


def figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | Path) -> Path:
    """Write the figure as a PNG and free it.

    The constrained layout is run once, here, and then switched off for the write: given a
    figure with a layout engine, savefig would first draw the whole figure without output
    only to lay it out, then draw it again. The pixels are the same either way (the layout is
    computed from the same figure at the same size and resolution); the first draw, 5 to 15 %
    of a figure's cost, is saved."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        _lay_out(fig)
        fig.savefig(path, dpi=DPI, format="png")
    finally:
        fig.clear()
    return path


def _lay_out(fig: Figure) -> None:
    """Run the figure's layout engine now and leave it without one (whatever the rcParams say
    a figure without a layout engine gets)."""
    engine = fig.get_layout_engine()
    if engine is None or not fig.axes:
        return
    fig.set_dpi(DPI)
    engine.execute(fig)
    with rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)


def title(fig: Figure, text: str | None, default: str) -> None:
    fig.suptitle(default if text is None else text)


def failure_note(ax, note: str, y: float = 0.5) -> None:
    """A failed ride's note on a panel, where its statistics (or beside its trace) would be:
    boxed and centred, in the failure's colour. Its gid, "failure_note", lets tests find it."""
    ax.text(0.5, y, note, transform=ax.transAxes, ha="center", va="center", fontsize="small",
            color=FAILED, fontweight="bold", zorder=10, gid="failure_note",
            bbox=dict(facecolor="white", edgecolor=FAILED, alpha=0.92, pad=4))


def optimizer_colours(names: Sequence[str]) -> dict[str, str]:
    """One colour per optimizer (or tuning), in the order given."""
    return {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(names)}


def same_values(a, b) -> bool:
    """Whether two curves (or rows of values) are the same to IDENTICAL_TOLERANCE: same
    length, NaN where the other is NaN, equal infinities."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return False
    return bool(np.allclose(a, b, rtol=IDENTICAL_TOLERANCE, atol=0.0, equal_nan=True))


def identical_groups(curves) -> list[list]:
    """The keys of a mapping of curves, grouped by identical values, in the order of each
    group's first key."""
    groups: list[list] = []
    for key, values in curves.items():
        for group in groups:
            if same_values(curves[group[0]], values):
                group.append(key)
                break
        else:
            groups.append([key])
    return groups


def boxes_overlap(texts, renderer) -> list[tuple]:
    """The pairs of texts whose drawn extents overlap."""
    boxes = [(t, t.get_window_extent(renderer)) for t in texts if t.get_visible() and t.get_text()]
    return [(a, b) for i, (a, box_a) in enumerate(boxes) for b, box_b in boxes[i + 1:]
            if box_a.overlaps(box_b)]
