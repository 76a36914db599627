"""The rider's summary: one source per number, ride events as means per run over the
runs that completed."""
from __future__ import annotations

import pandas as pd
import pytest

from orchestrator.analysis import rider
from orchestrator.sim.outcomes import RideOutcome


def outcome(failed=False, time_reached=10.0, **events) -> RideOutcome:
    return RideOutcome(0.1, 8.0, failed, "max_steps" if failed else "", 2000, 500, 0.01, time_reached,
                      **events)


RUNS = [
    outcome(rim_strikes=4, rim_time=6.0, bottom_outs=1, top_outs=0, airborne_time=0.5,
            bottom_time=0.02, min_x1=-1.02, min_x2=-0.4),
    outcome(rim_strikes=2, rim_time=8.0, bottom_outs=0, top_outs=3, airborne_time=1.5,
            bottom_time=0.0, min_x1=-0.8, min_x2=-0.6),
]


def test_ride_events_are_means_per_run():
    summary = rider.event_summary(RUNS)
    assert summary[rider.EVENT_SEEDS] == 2
    assert summary["rim_strikes"] == 3.0 and summary["rim_time"] == 7.0
    assert summary["rim_time_percent"] == pytest.approx(70.0)
    assert summary["bottom_outs"] == 0.5 and summary["top_outs"] == 1.5
    assert summary["airborne_time"] == 1.0 and summary["airborne_percent"] == pytest.approx(10.0)
    # The deepest of the runs, not a mean.
    assert summary["max_travel_used_percent"] == pytest.approx(102.0)
    assert summary["max_tire_compression_percent"] == pytest.approx(160.0)


def test_a_failed_run_is_left_out_of_the_ride_events():
    broken = outcome(failed=True, time_reached=3.0, rim_strikes=50, rim_time=3.0, airborne_time=0.0,
                     min_x1=-3.0, min_x2=-2.0)
    assert rider.event_summary([*RUNS, broken]) == rider.event_summary(RUNS)
    assert rider.event_summary([broken]) == {}
    assert rider.event_summary([]) == {}


def test_the_traces_give_only_the_peak_acceleration():
    traces = [pd.DataFrame({"a1": [1.0, -12.5, 3.0]}), pd.DataFrame({"a1": [7.0]})]
    assert rider.traced_summary(traces) == {"peak_frame_acceleration": 12.5}
    assert rider.traced_summary([]) == {}


def test_every_quantity_has_one_label_and_one_line():
    summary = {"sag_percent": 30.0, **rider.event_summary(RUNS), "peak_frame_acceleration": 20.0}
    keys = [k for k in summary if k != rider.EVENT_SEEDS]
    assert set(keys) <= set(rider.LABELS)
    labels = [rider.LABELS[k] for k in keys]
    assert len(set(labels)) == len(labels)
    text = rider.format_summary(summary, [1, 2], "seed 3 failed and is left out")
    lines = text.splitlines()
    assert lines[0] == "  at rest:"
    assert ("  ride events, mean per run over 2 seeds (FMU, every integrator step; "
            "seed 3 failed and is left out):") in lines
    assert "  over the traced seeds 1, 2:" in lines
    values = [line for line in lines if line.startswith("    ")]
    assert len(values) == len(keys)
    assert any(line.split() == ["time", "on", "the", "rim", "70.000", "%", "of", "the", "run"]
               for line in values)
    assert any(line.split() == ["rim", "strikes", "(tire", "fully", "compressed)", "3.000", "per", "run"]
               for line in values)

