"""What a tuning means on the bike: the numbers a rider or a suspension tuner reads.

Each number has one source:

- at rest: sag, static tire compression and the damping ratios, from the static
  equilibrium and the design (:func:`static_summary`);
- ride events: rim strikes, time on the rim, bottom-outs, top-outs, airborne time and the
  deepest travel and tire compression, from the FMU's accumulators, which follow every
  step the integrator accepts; means per run over every scored seed (:func:`event_summary`);
- the peak frame acceleration, which has no accumulator, from the traces
  (:func:`traced_summary`).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .. import design, limits
from ..problem import format_seed_list
from ..sim.outcomes import RideOutcome

EVENT_SEEDS = "event_seeds"       # the summary's count of seeds behind the ride events


def static_summary(x, static_outputs: dict[str, float], m1: float) -> dict[str, float]:
    """Sag, static tire compression and the four damping ratios of design x.

    static_outputs are the FMU's outputs at static equilibrium (x1, x2)."""
    summary = {"sag_percent": limits.sag_percent(static_outputs),
               "tire_compression_percent": limits.tire_compression_percent(static_outputs)}
    for name, zeta in design.damping_ratios(x, m1).items():
        summary[f"zeta_{name[2:]}"] = zeta
    return summary


def event_summary(runs: Sequence[RideOutcome]) -> dict[str, float]:
    """The ride events of the runs that completed, as means per run, with their count
    under EVENT_SEEDS: rim strikes (entries into x2 <= 0) and time on the rim, bottom-outs
    (entries into x1 <= -1), top-outs (entries into x1 >= 0) and time airborne (x2 > 1);
    shares of time are of the time run. The deepest travel and tire compression are those
    of the deepest run. Empty when no run completed."""
    done = [r for r in runs if not r.failed]
    if not done:
        return {}

    def mean(name: str) -> float:
        return float(np.mean([getattr(r, name) for r in done]))

    run_time = mean("time_reached")
    return {
        EVENT_SEEDS: len(done),
        "rim_strikes": mean("rim_strikes"),
        "rim_time": mean("rim_time"),
        "rim_time_percent": 100.0 * mean("rim_time") / run_time,
        "bottom_outs": mean("bottom_outs"),
        "top_outs": mean("top_outs"),
        "airborne_time": mean("airborne_time"),
        "airborne_percent": 100.0 * mean("airborne_time") / run_time,
        "max_travel_used_percent": -100.0 * min(r.min_x1 for r in done),
        "max_tire_compression_percent": 100.0 * (1.0 - min(r.min_x2 for r in done)),
    }


def traced_summary(traces: list[pd.DataFrame]) -> dict[str, float]:
    """The peak frame acceleration over the traced runs."""
    if not traces:
        return {}
    return {"peak_frame_acceleration": max(float(t["a1"].abs().max()) for t in traces)}


LABELS = {
    "sag_percent": ("sag", "% of travel"),
    "tire_compression_percent": ("static tire compression", "% of tire height"),
    "zeta_RH": ("damping ratio, high-speed rebound", ""),
    "zeta_RL": ("damping ratio, low-speed rebound", ""),
    "zeta_CL": ("damping ratio, low-speed compression", ""),
    "zeta_CH": ("damping ratio, high-speed compression", ""),
    "rim_strikes": ("rim strikes (tire fully compressed)", "per run"),
    "rim_time": ("time on the rim", "s per run"),
    "rim_time_percent": ("time on the rim", "% of the run"),
    "bottom_outs": ("bottom-outs (past full compression)", "per run"),
    "top_outs": ("top-outs (past full extension)", "per run"),
    "airborne_time": ("time airborne", "s per run"),
    "airborne_percent": ("time airborne", "% of the run"),
    "max_travel_used_percent": ("most travel used (deepest run)", "% of travel"),
    "max_tire_compression_percent": ("deepest tire compression (deepest run)", "% of tire height"),
    "peak_frame_acceleration": ("peak frame acceleration", "m/s^2"),
}

_STATIC = ("sag_percent", "tire_compression_percent", "zeta_RH", "zeta_RL", "zeta_CL", "zeta_CH")
_TRACED = ("peak_frame_acceleration",)


def format_summary(summary: dict[str, float], traced_seeds: Sequence[int] = (),
                   events_note: str = "", conditions: str = "", traced_failure: str = "") -> str:
    """The summary as indented lines under a heading per source; traced_seeds are the
    seeds the traced numbers come from, events_note is added to the ride events' heading,
    conditions (if given, 'at 3, 5 m/s' or 'on paper and iso-C') says where the scored runs rode.
    traced_failure, if given, says that a traced ride failed: it is printed in place of the
    traced numbers, which would be of a ride that did not happen."""
    static = {k: v for k, v in summary.items() if k in _STATIC}
    traced = {k: v for k, v in summary.items() if k in _TRACED}
    events = {k: v for k, v in summary.items()
              if k not in static and k not in traced and k != EVENT_SEEDS}
    lines = []
    if static:
        lines += ["  at rest:", *_lines(static)]
    if events:
        count = int(summary.get(EVENT_SEEDS, 0))
        note = f"; {events_note}" if events_note else ""
        runs = f"{count} run{_plural(count)} {conditions}" if conditions \
            else f"{count} seed{_plural(count)}"
        lines += [f"  ride events, mean per run over {runs} (FMU, every integrator step{note}):",
                  *_lines(events)]
    if traced:
        seeds = list(traced_seeds)
        lines += [f"  over the traced seed{_plural(len(seeds))} {format_seed_list(seeds)}:",
                  *([f"    none: {traced_failure}"] if traced_failure else _lines(traced))]
    return "\n".join(lines)


def _plural(count: int) -> str:
    return "" if count == 1 else "s"


def _lines(rows: dict[str, float]) -> list[str]:
    lines = []
    for key, value in rows.items():
        label, unit = LABELS.get(key, (key, ""))
        text = f"{value:10d}" if isinstance(value, int) else f"{value:10.3f}"
        lines.append(f"    {label:<40} {text} {unit}".rstrip())
    return lines
