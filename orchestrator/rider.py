"""What a tuning means on the bike: the numbers a rider or a suspension tuner reads."""
from __future__ import annotations

import numpy as np
import pandas as pd

from . import design
from .telemetry import count_entries


def static_summary(x, static_outputs: dict[str, float], m1: float) -> dict[str, float]:
    """Sag, static tire compression and the four damping ratios of design x.

    static_outputs are the FMU's outputs at static equilibrium (x1, x2)."""
    summary = {"sag_percent": -100.0 * static_outputs["x1"],
               "tire_compression_percent": 100.0 * (1.0 - static_outputs["x2"])}
    for name, zeta in design.damping_ratios(x, m1).items():
        summary[f"zeta_{name[2:]}"] = zeta
    return summary


def dynamic_summary(traces: list[pd.DataFrame]) -> dict[str, float]:
    """Time airborne, bottom-outs (past full compression, x1 <= -1, as in the telemetry),
    top-outs (x1 > 0) and the travel used, over the traced runs."""
    if not traces:
        return {}
    airborne = np.concatenate([t["gap"].to_numpy() > 0 for t in traces])
    return {
        "airborne_percent": 100.0 * airborne.mean(),
        "bottom_outs": sum(count_entries(t["x1"].to_numpy() <= -1.0) for t in traces),
        "top_outs": sum(count_entries(t["x1"].to_numpy() > 0.0) for t in traces),
        "max_travel_used_percent": 100.0 * max(-t["x1"].min() for t in traces),
        "peak_frame_acceleration": max(t["a1"].abs().max() for t in traces),
    }


LABELS = {
    "sag_percent": ("sag", "% of travel"),
    "tire_compression_percent": ("static tire compression", "% of tire height"),
    "zeta_RH": ("damping ratio, high-speed rebound", ""),
    "zeta_RL": ("damping ratio, low-speed rebound", ""),
    "zeta_CL": ("damping ratio, low-speed compression", ""),
    "zeta_CH": ("damping ratio, high-speed compression", ""),
    "airborne_percent": ("time airborne", "%"),
    "bottom_outs": ("bottom-outs (past full compression)", "count"),
    "top_outs": ("top-outs (past full extension)", "count"),
    "max_travel_used_percent": ("most travel used", "% of travel"),
    "peak_frame_acceleration": ("peak frame acceleration", "m/s^2"),
}


def format_summary(summary: dict[str, float]) -> str:
    lines = []
    for key, value in summary.items():
        label, unit = LABELS.get(key, (key, ""))
        text = f"{value:10d}" if isinstance(value, int) else f"{value:10.3f}"
        lines.append(f"  {label:<40} {text} {unit}".rstrip())
    return "\n".join(lines)
