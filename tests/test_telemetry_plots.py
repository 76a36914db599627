"""The telemetry sheet and its overlay, drawn from hand-made Telemetry objects: files are
real, deterministic PNGs and the panels say what the data say."""
from __future__ import annotations

import re

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from orchestrator.analysis import telemetry
from orchestrator.reports import telemetry_sheet
from orchestrator import design
from orchestrator.problem import ModelConstants
from orchestrator.analysis.telemetry import SUMMARY_COLUMNS, ZONE_COLUMNS, ZONES, Histogram, Telemetry

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ZONE_SHARES = (6.5, 41.0, 37.25, 15.25)           # HSC LSC LSR HSR, % of time


def _bell(centres: np.ndarray, mean: float, spread: float) -> np.ndarray:
    shape = np.exp(-0.5 * ((centres - mean) / spread) ** 2)
    return 100.0 * shape / shape.sum()


def travel_histogram(mean: float, step: float) -> Histogram:
    """A bell over the stroke spilling past both ends, and a far tail in one wide last bin
    (as the analysis bins a run that left the stroke far behind)."""
    edges = np.arange(-10.0, 115.0 + step / 2, step)
    percent = _bell(0.5 * (edges[1:] + edges[:-1]), mean, 22.0)
    percent[-1] += 0.5
    return Histogram(np.append(edges, 400.0), 100.0 * np.append(percent, 0.5) / (percent.sum() + 0.5))


def synthetic_telemetry(label="soft", travel_mean=35.0, velocity_spread=0.5, shares=ZONE_SHARES,
                        crossovers=(-1.0, 0.8), airtimes=(0.05, 0.12, 0.31), bottom_outs=2,
                        sag=28.0, travel_step=2.5, has_airtime=True) -> Telemetry:
    """A design's telemetry as the analysis would give it, built by hand: a travel bell that
    spills past both ends of the stroke, a velocity bell, two resonance peaks."""
    velocity_edges = np.linspace(-3.0, 3.0, 61)
    velocity_centres = 0.5 * (velocity_edges[1:] + velocity_edges[:-1])
    frequency = np.linspace(0.0, 50.0, 501)
    amplitude = 1.0 / (1.0 + ((frequency - 1.7) / 0.6) ** 2) + 0.2 / (1.0 + ((frequency - 12.0) / 2.0) ** 2)
    zones = pd.DataFrame({"zone": list(ZONES), "time_percent": list(shares),
                          "mean_abs_velocity": [1.6, 0.42, 0.35, 1.1]}, columns=list(ZONE_COLUMNS))
    summary = pd.DataFrame([("bottom_outs", bottom_outs, "count")], columns=list(SUMMARY_COLUMNS))
    return Telemetry(label=label,
                     travel=travel_histogram(travel_mean, travel_step),
                     velocity=Histogram(velocity_edges, _bell(velocity_centres, 0.0, velocity_spread)),
                     zones=zones, crossovers=crossovers, sag_percent=sag,
                     airtimes=np.asarray(airtimes, dtype=float), bottom_outs=bottom_outs,
                     spectrum=(frequency, amplitude), natural_frequencies=(1.7, 12.0), summary=summary,
                     has_airtime=has_airtime)


def assert_png(path) -> None:
    assert path.is_file(), path
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = mpimg.imread(path)
    assert image.shape[0] >= 800 and image.shape[1] >= 1200
    assert float(image[..., :3].std()) > 0.01, "image is blank"


def texts_of(fig) -> list[str]:
    """Every text drawn on the figure: titles, labels, annotations, legend entries."""
    return [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text") and a.get_text())]


def airtime_table(fig) -> dict[str, list[str]]:
    """The airtime panel's numbers: row name -> its values (simulated, measured)."""
    [text] = [t for t in texts_of(fig) if "bottom-outs " in t]
    rows = [re.split(r"\s{2,}", line.strip()) for line in text.splitlines()]
    return {row[0]: row[1:] for row in rows}


@pytest.fixture
def simulated() -> Telemetry:
    return synthetic_telemetry()


@pytest.fixture
def measured() -> Telemetry:
    return synthetic_telemetry(label="measured: run.csv", travel_mean=45.0, velocity_spread=0.7,
                               shares=(10.0, 35.0, 40.0, 15.0), airtimes=(0.2,), bottom_outs=0,
                               sag=float("nan"), travel_step=5.0, has_airtime=False)


# --------------------------------------------------------------------------- the sheet

@pytest.mark.slow
def test_the_sheet_is_a_deterministic_png(simulated, tmp_path):
    first = telemetry_sheet.plot_telemetry(simulated, tmp_path / "a" / "telemetry.png")
    second = telemetry_sheet.plot_telemetry(simulated, tmp_path / "telemetry_again.png")
    assert first == tmp_path / "a" / "telemetry.png"
    assert_png(first)
    assert first.read_bytes() == second.read_bytes()


def test_each_zone_is_labelled_with_its_share_of_time(simulated):
    fig = telemetry_sheet.telemetry_figure(simulated)
    texts = texts_of(fig)
    for zone, share in zip(ZONES, ZONE_SHARES):
        assert any(t.startswith(f"{zone} {share:.1f} %") for t in texts), (zone, texts)


def test_the_travel_panel_marks_sag_stroke_limits_and_overflow(simulated):
    fig = telemetry_sheet.telemetry_figure(simulated)
    travel = fig.axes[0]
    vertical = {round(line.get_xdata()[0], 6) for line in travel.get_lines()}
    assert {0.0, 100.0, 28.0} <= vertical
    # Time past either end of the stroke is on the axis and stated in numbers; the far
    # tail's wide bin is drawn one bin wide, so it neither stretches the axis nor vanishes.
    low, high = travel.get_xlim()
    assert low < -9.0 and 117.5 < high < 125.0
    edges, percent = simulated.travel.edges, simulated.travel.percent
    past = percent[edges[:-1] >= 100.0].sum()
    extended = percent[edges[1:] <= 0.0].sum()
    assert past > 1.0 and extended > 1.0
    assert any(f"{past:.1f} % past 100 %, {extended:.1f} % below 0 %" in t for t in texts_of(fig))
    drawn = [p.get_data() for p in travel.patches if hasattr(p, "get_data")][0]
    assert drawn.edges[-1] == pytest.approx(117.5)
    assert drawn.values[-1] == pytest.approx(percent[-1])


def test_the_velocity_panel_draws_the_crossovers(simulated):
    fig = telemetry_sheet.telemetry_figure(simulated)
    vertical = {round(line.get_xdata()[0], 6) for line in fig.axes[1].get_lines()}
    assert {-1.0, 0.0, 0.8} <= vertical


def test_a_crossover_far_off_scale_still_labels_its_zone(simulated):
    far = synthetic_telemetry(crossovers=(-5.3, 0.8), shares=(0.0, 47.5, 37.25, 15.25))
    fig = telemetry_sheet.telemetry_figure(far)
    low, _ = fig.axes[1].get_xlim()
    assert low > -5.3
    assert any(t.startswith("HSC 0.0 %") and "off scale" in t for t in texts_of(fig))


def test_airtimes_and_bottom_outs_are_stated(simulated):
    table = airtime_table(telemetry_sheet.telemetry_figure(simulated))
    assert table == {"airtimes": ["3"], "mean duration": ["0.160 s"], "longest": ["0.310 s"],
                     "time on rim": ["0.000 s"], "rim strikes": ["0"], "bottom-outs": ["2"]}


def test_a_design_that_never_leaves_the_ground(tmp_path):
    grounded = synthetic_telemetry(airtimes=(), bottom_outs=0)
    fig = telemetry_sheet.telemetry_figure(grounded)
    assert "the tire never left the ground" in texts_of(fig)
    assert airtime_table(fig)["airtimes"] == ["0"] and airtime_table(fig)["longest"] == ["-"]
    assert_png(telemetry_sheet.plot_telemetry(grounded, tmp_path / "grounded.png"))


def test_the_spectrum_marks_the_natural_frequencies(simulated):
    spectrum = telemetry_sheet.telemetry_figure(simulated).axes[3]
    vertical = {round(line.get_xdata()[0], 6) for line in spectrum.get_lines()[1:]}
    assert vertical == {1.7, 12.0}
    assert spectrum.get_xscale() == "log"


def test_a_measured_ride_is_overlaid_with_the_model_caveat(simulated, measured, tmp_path):
    fig = telemetry_sheet.telemetry_figure(simulated, measured)
    texts = texts_of(fig)
    assert any(telemetry_sheet.MODEL_CAVEAT in t for t in texts)
    for panel in (fig.axes[0], fig.axes[1], fig.axes[3]):
        labels = [t.get_text() for t in panel.get_legend().get_texts()]
        assert labels == ["soft", "measured: run.csv"]
    assert any("(measured 35.0 %)" in t for t in texts)
    # A travel record knows nothing of airtime: n/a, not a count of zero.
    table = airtime_table(fig)
    assert table["airtimes"] == ["3", "n/a"] and table["bottom-outs"] == ["2", "0"]
    # Its bins are twice as wide: drawn per the simulated bin width, and the axis says so.
    assert fig.axes[0].get_ylabel() == "Time [% per 2.5 %]"
    assert_png(telemetry_sheet.plot_telemetry(simulated, tmp_path / "vs.png", measured, "Soft vs ride"))


def test_without_a_measured_ride_there_is_no_caveat(simulated):
    fig = telemetry_sheet.telemetry_figure(simulated, title="My tuning")
    texts = texts_of(fig)
    assert not any(telemetry_sheet.MODEL_CAVEAT in t for t in texts)
    assert "My tuning" in texts
    assert fig.axes[0].get_ylabel() == "Time [%] (bins of 2.5 %)"


def test_a_malformed_histogram_is_refused(simulated):
    simulated.travel = Histogram(np.arange(5.0), np.ones(5))
    with pytest.raises(ValueError, match="5 edges for 5 bins"):
        telemetry_sheet.telemetry_figure(simulated)


def test_the_analysis_of_a_trace_draws(tmp_path):
    """The sheet takes what telemetry.analyse gives, far tails and all."""
    t = np.arange(0.0, 4.0 + 5e-4, 1e-3)
    x1 = -0.5 + 0.6 * np.sin(2 * np.pi * 1.5 * t)          # past both ends of the stroke
    trace = pd.DataFrame({"time": t, "x1": x1, "v_net": np.gradient(0.2 * x1, t),
                          "gap": np.maximum(0.0, np.sin(2 * np.pi * 0.5 * t) - 0.9)})
    analysed = telemetry.analyse([trace], design.DEFAULT, ModelConstants(), "sine", sag_percent=30.0)
    fig = telemetry_sheet.telemetry_figure(analysed)
    shares = analysed.zones.set_index("zone")["time_percent"]
    for zone in ZONES:
        assert any(t.startswith(f"{zone} {shares[zone]:.1f} %") for t in texts_of(fig))
    assert analysed.airtimes.size == 2 and airtime_table(fig)["airtimes"] == ["2"]
    assert_png(telemetry_sheet.plot_telemetry(analysed, tmp_path / "sine.png"))


# --------------------------------------------------------------------------- the overlay

def tunings() -> dict[str, Telemetry]:
    return {"soft": synthetic_telemetry("soft"),
            "firm": synthetic_telemetry("firm", travel_mean=25.0, velocity_spread=0.35,
                                        shares=(2.0, 50.0, 44.0, 4.0), crossovers=(-1.5, 1.2), sag=20.0)}


def test_the_overlay_is_a_deterministic_png(tmp_path):
    first = telemetry_sheet.plot_telemetry_overlay(tunings(), tmp_path / "overlay.png")
    second = telemetry_sheet.plot_telemetry_overlay(tunings(), tmp_path / "overlay_again.png")
    assert_png(first)
    assert first.read_bytes() == second.read_bytes()


def test_the_overlay_groups_the_zone_shares_per_tuning():
    fig = telemetry_sheet.telemetry_overlay_figure(tunings(), title="Two tunings")
    zones = fig.axes[2]
    heights = [round(bar.get_height(), 6) for bar in zones.patches if bar.get_width() < 0.5]
    assert heights == [*ZONE_SHARES, 2.0, 50.0, 44.0, 4.0]
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["soft", "firm"]
    assert [t.get_text().split("\n")[0] for t in zones.get_xticklabels()] == list(ZONES)
    # Each tuning's sag (dotted) and crossovers (dashed) are drawn on its histograms.
    travel_lines = {round(line.get_xdata()[0], 6) for line in fig.axes[0].get_lines()}
    velocity_lines = {round(line.get_xdata()[0], 6) for line in fig.axes[1].get_lines()}
    assert {28.0, 20.0} <= travel_lines and {-1.0, 0.8, -1.5, 1.2} <= velocity_lines


def test_nothing_to_overlay_is_an_error():
    with pytest.raises(ValueError, match="no telemetry to overlay"):
        telemetry_sheet.telemetry_overlay_figure({})


# --------------------------------------------------------------------------- rim contact

def _rim_riding_trace():
    t = np.arange(0.0, 2.0 + 5e-4, 1e-3)
    x2 = 0.05 + 0.3 * np.sin(2 * np.pi * 2.0 * t)           # on the rim 45 % of the time, 4 entries
    x1 = -0.5 + 0.3 * np.sin(2 * np.pi * 1.0 * t)
    return pd.DataFrame({"time": t, "x1": x1, "x2": x2, "v_net": np.gradient(0.2 * x1, t),
                         "gap": np.zeros_like(t)})


def test_rim_time_and_strikes_are_counted_like_the_airtimes():
    trace = _rim_riding_trace()
    analysed = telemetry.analyse([trace, trace], design.DEFAULT, ModelConstants(), "rim")
    on_rim = trace["x2"].to_numpy() <= 0.0
    weight = telemetry.sample_durations(trace["time"].to_numpy())
    assert analysed.rim_strikes == 2 * telemetry.count_entries(on_rim) == 8
    assert analysed.rim_time == pytest.approx(2 * weight[on_rim].sum())
    summary = analysed.summary.set_index("quantity")
    assert summary.loc["rim_strikes", "value"] == 8 and summary.loc["rim_time", "unit"] == "s"
    assert summary.loc["rim_time", "value"] == pytest.approx(analysed.rim_time)


def test_the_sheet_shows_time_on_the_rim():
    analysed = telemetry.analyse([_rim_riding_trace()], design.DEFAULT, ModelConstants(), "rim")
    fig = telemetry_sheet.telemetry_figure(analysed)
    table = airtime_table(fig)
    share = 100.0 * analysed.rim_time / analysed.traced_time
    assert 40.0 < share < 50.0
    assert table["time on rim"] == [f"{analysed.rim_time:.3f} s ({share:.1f} %)"]
    assert table["rim strikes"] == ["4"]
    [note] = [t for t in fig.axes[2].texts if t.get_gid() == "rim_note"]
    assert f"{share:.1f} % of the time" in note.get_text() and "4 rim strikes" in note.get_text()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    [table_text] = [t for t in fig.axes[2].texts if "bottom-outs " in t.get_text()]
    box = table_text.get_bbox_patch().get_window_extent(renderer)
    assert not note.get_window_extent(renderer).overlaps(box)
    assert fig.axes[2].get_window_extent(renderer).contains(*note.get_window_extent(renderer).p0)


def test_a_measured_record_knows_no_rim_time(simulated, measured):
    table = airtime_table(telemetry_sheet.telemetry_figure(simulated, measured))
    assert table["time on rim"][1] == "n/a" and table["rim strikes"][1] == "n/a"


# --------------------------------------------------------------------------- a failed ride

def failed_telemetry() -> Telemetry:
    """A grounded design's numbers (they would say the tire never left the ground) of a ride
    that failed after 16 ms."""
    from orchestrator.analysis.failed_ride import RideFailure
    sheet = synthetic_telemetry(airtimes=(), bottom_outs=0)
    sheet.failure = RideFailure(0.016, "integration stopped at t = 0.016 s of 10 s: max_steps integrator "
                                       "steps taken before the communication point (999 steps accepted, "
                                       "1 rejected)", seed=1)
    return sheet


def failure_notes(ax) -> list[str]:
    return [t.get_text() for t in ax.texts if t.get_gid() == "failure_note"]


def test_the_sheet_of_a_failed_ride_says_failed_and_shows_no_statistic(tmp_path):
    failed = failed_telemetry()
    fig = telemetry_sheet.telemetry_figure(failed, title="Telemetry: grounded")
    title = fig.get_suptitle()
    assert title.startswith("FAILED at t = 0.016 s on seed 1: max_steps") and "Telemetry: grounded" in title
    for ax in fig.axes:
        assert failure_notes(ax) == [failed.failure.note()], ax.get_title(loc="left")
        assert not ax.patches and not ax.lines, "a failed ride's panel draws no data"
    texts = texts_of(fig)
    assert not any(t.startswith(zone) for t in texts for zone in ZONES), "no damper-zone share"
    assert "the tire never left the ground" not in texts and not any("bottom-outs " in t for t in texts)
    assert_png(telemetry_sheet.plot_telemetry(failed, tmp_path / "failed.png"))


def test_the_sheet_of_a_calm_ride_says_nothing_of_failure(simulated):
    fig = telemetry_sheet.telemetry_figure(simulated, title="Telemetry: soft")
    assert fig.get_suptitle() == "Telemetry: soft"
    assert "FAILED" not in " ".join(texts_of(fig))
    assert not any(failure_notes(ax) for ax in fig.axes)
