"""The telemetry analysis on hand-built traces with known answers, its files, the measured
travel parser, and `simulate --telemetry-file` from the command line."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from helpers import cli
from orchestrator.analysis import telemetry
from orchestrator import design
from orchestrator.problem import ModelConstants

MODEL = ModelConstants()           # m1 50 kg, m2 5 kg, stroke 0.2 m
X = design.DEFAULT                 # k1 6 kN/m, k2 20 kN/m, crossovers -2 and 2 m/s


def trace(v_net=None, x1=None, gap=None, dt=0.1, time=None):
    """A trace with the columns the analysis reads; unspecified ones are quiet."""
    n = len(next(c for c in (v_net, x1, gap, time) if c is not None))
    time = np.arange(n) * dt if time is None else np.asarray(time, dtype=float)
    return pd.DataFrame({"time": time,
                         "x1": np.full(n, -0.3) if x1 is None else np.asarray(x1, dtype=float),
                         "v_net": np.zeros(n) if v_net is None else np.asarray(v_net, dtype=float),
                         "gap": np.zeros(n) if gap is None else np.asarray(gap, dtype=float)})


def summary_value(sheet, quantity):
    return sheet.summary.set_index("quantity").loc[quantity, "value"]


# --------------------------------------------------------------------------- zones

def test_zones_share_the_time_by_the_designs_crossovers():
    # 1 s at -3 m/s, 2 s at -1, 3 s at 0.5, 4 s at 3, sampled every 0.1 s.
    v = np.repeat([-3.0, -1.0, 0.5, 3.0], [10, 20, 30, 40])
    sheet = telemetry.analyse([trace(v)], X, MODEL, "hand")
    assert sheet.zones["zone"].tolist() == list(telemetry.ZONES)
    assert sheet.zones["time_percent"].to_numpy() == pytest.approx([10, 20, 30, 40], rel=1e-12)
    assert sheet.zones["mean_abs_velocity"].to_numpy() == pytest.approx([3, 1, 0.5, 3], rel=1e-12)
    assert sheet.crossovers == (-2.0, 2.0)


def test_a_velocity_on_a_zone_boundary_belongs_to_the_zone_above_it():
    v = np.array([-2.0 - 1e-9, -2.0, -1e-9, 0.0, 2.0 - 1e-9, 2.0])
    assert telemetry.zone_of(v, (-2.0, 2.0)).tolist() == [0, 1, 1, 2, 2, 3]


def test_zones_use_this_designs_crossovers():
    v = np.repeat([-1.0, 1.0], [10, 10])
    sheet = telemetry.analyse([trace(v)], design.parse("v_cross_C=-0.5,v_cross_R=1.5"), MODEL, "hand")
    assert sheet.zones["time_percent"].tolist() == pytest.approx([50, 0, 50, 0])
    assert sheet.zones["mean_abs_velocity"].tolist() == pytest.approx([1, 0, 1, 0])  # empty zones: 0


def test_seeds_sampled_at_different_intervals_are_weighted_by_time():
    one_second = trace(np.full(2, -3.0), dt=0.5)          # 2 samples standing for 1 s
    three_seconds = trace(np.full(300, 0.5), dt=0.01)     # 300 samples standing for 3 s
    sheet = telemetry.analyse([one_second, three_seconds], X, MODEL, "hand")
    assert sheet.zones["time_percent"].tolist() == pytest.approx([25, 0, 75, 0], rel=1e-12)


# --------------------------------------------------------------------------- histograms

def test_travel_histogram_bins_the_stroke_in_percent():
    x1 = np.repeat([-0.12, -0.52], [4, 6])                 # 40 % of the time at 12 %, 60 % at 52 %
    sheet = telemetry.analyse([trace(x1=x1)], X, MODEL, "hand")
    assert sheet.travel.edges.tolist() == pytest.approx(np.arange(0, 101, 5))
    expected = np.zeros(20)
    expected[2], expected[10] = 40, 60
    assert sheet.travel.percent == pytest.approx(expected)


def test_travel_past_either_end_of_the_stroke_gets_its_own_bins():
    x1 = np.array([0.02, -0.5, -0.5, -1.03])               # travel -2 %, 50 %, 50 %, 103 %
    histogram = telemetry.analyse([trace(x1=x1)], X, MODEL, "hand").travel
    assert histogram.edges[0] == -5 and histogram.edges[-1] == 105
    assert histogram.percent.sum() == pytest.approx(100)
    assert histogram.percent[0] == pytest.approx(25) and histogram.percent[-1] == pytest.approx(25)


def test_velocity_histogram_has_zero_as_an_edge_and_covers_every_sample():
    v = np.array([-0.35, -0.05, 0.05, 0.05, 1.23])
    histogram = telemetry.analyse([trace(v)], X, MODEL, "hand").velocity
    assert histogram.edges[0] <= -0.35 and histogram.edges[-1] >= 1.23
    assert np.any(np.isclose(histogram.edges, 0.0))
    assert histogram.percent.sum() == pytest.approx(100)
    assert histogram.percent[np.searchsorted(histogram.edges, 0.05) - 1] == pytest.approx(40)


def test_travel_percentiles_are_time_weighted():
    x1 = -np.arange(1, 101) / 100.0                          # travel 1 %, 2 %, ..., 100 %
    sheet = telemetry.analyse([trace(x1=x1)], X, MODEL, "hand")
    assert [summary_value(sheet, f"travel_p{q}") for q in (50, 95, 99)] == pytest.approx([50, 95, 99])


# --------------------------------------------------------------------------- airtime and bottom-outs

def test_airtimes_are_spells_off_the_ground_never_joined_across_seeds():
    first = trace(gap=[0, 0.1, 0.2, 0, 0, 0.1, 0, 0.3, 0.3])       # ends airborne
    second = trace(gap=[0.2, 0.2, 0.2, 0, 0])                       # starts airborne
    sheet = telemetry.analyse([first, second], X, MODEL, "hand")
    assert sheet.airtimes == pytest.approx([0.2, 0.1, 0.2, 0.3])
    assert summary_value(sheet, "airtime_count") == 4
    assert summary_value(sheet, "airtime_mean") == pytest.approx(0.2)
    assert summary_value(sheet, "airtime_longest") == pytest.approx(0.3)


def test_no_airtime_reads_zero():
    sheet = telemetry.analyse([trace(gap=np.zeros(5))], X, MODEL, "hand")
    assert sheet.airtimes.size == 0 and sheet.has_airtime
    assert [summary_value(sheet, q) for q in ("airtime_count", "airtime_mean", "airtime_longest")] == [0, 0, 0]


def test_bottom_outs_count_entries_into_full_compression():
    first = trace(x1=[-0.5, -1.0, -1.1, -0.9, -1.0, -0.5, -1.2])    # 3 entries, x1 = -1 counts
    second = trace(x1=[-1.05, -0.8])                                 # 1 more: seeds are not joined
    sheet = telemetry.analyse([first, second], X, MODEL, "hand")
    assert sheet.bottom_outs == 4 and summary_value(sheet, "bottom_outs") == 4


# --------------------------------------------------------------------------- frequencies and spectrum

def test_natural_frequencies_of_the_quarter_car():
    # k_ride = 6000 * 20000 / 26000 = 4615.38 N/m; sqrt(4615.38 / 50) / 2 pi = 1.52911 Hz.
    # sqrt((6000 + 20000) / 5) / 2 pi = sqrt(5200) / 2 pi = 11.4768 Hz.
    sheet = telemetry.analyse([trace(np.zeros(4))], X, MODEL, "hand")
    assert sheet.natural_frequencies == pytest.approx((1.52911, 11.4768), rel=1e-5)
    assert summary_value(sheet, "sprung_natural_frequency") == pytest.approx(1.52911, rel=1e-5)
    assert summary_value(sheet, "unsprung_natural_frequency") == pytest.approx(11.4768, rel=1e-5)


def test_spectrum_finds_a_sine_of_travel_and_averages_the_seeds():
    time = np.arange(1000) * 0.01                              # 10 s: 20 periods of 2 Hz
    sines = [trace(x1=-(30 + a * np.sin(2 * np.pi * 2.0 * time)) / 100, time=time) for a in (10, 20)]
    frequency, amplitude = telemetry.analyse(sines, X, MODEL, "hand").spectrum
    peak = int(np.argmax(amplitude))
    assert frequency[peak] == pytest.approx(2.0)
    assert amplitude[peak] == pytest.approx(15.0, rel=1e-9)     # mean of 10 % and 20 %
    assert amplitude[0] < 1e-6                                   # the 30 % mean is removed
    assert amplitude[np.abs(frequency - 2.0) > 0.3].max() < 0.01 * amplitude[peak]


def test_sag_defaults_to_the_first_sample_and_can_be_given():
    sheet = telemetry.analyse([trace(x1=[-0.25, -0.4, -0.3])], X, MODEL, "hand")
    assert sheet.sag_percent == pytest.approx(25) and summary_value(sheet, "sag") == pytest.approx(25)
    assert telemetry.analyse([trace(x1=[-0.25, -0.4])], X, MODEL, "hand", sag_percent=31.0).sag_percent == 31


def test_same_traces_give_the_same_files(tmp_path):
    rng = np.random.default_rng(3)
    traces = [trace(rng.normal(0, 1, 500), -rng.uniform(0, 1.05, 500), rng.uniform(-0.1, 0.1, 500))]
    for name in ("a", "b"):
        telemetry.write_tables(telemetry.analyse(traces, X, MODEL, "hand"), tmp_path / name)
    for name in ("telemetry.csv", "telemetry_summary.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


# --------------------------------------------------------------------------- files

def test_tables_have_exactly_the_agreed_columns_and_rows(tmp_path):
    v = np.repeat([-3.0, -1.0, 0.5, 3.0], [10, 20, 30, 40])
    telemetry.write_tables(telemetry.analyse([trace(v)], X, MODEL, "hand"), tmp_path)
    zones = pd.read_csv(tmp_path / "telemetry.csv")
    assert list(zones.columns) == ["zone", "time_percent", "mean_abs_velocity"]
    assert zones["zone"].tolist() == ["HSC", "LSC", "LSR", "HSR"]
    assert zones["time_percent"].tolist() == pytest.approx([10, 20, 30, 40])
    summary = pd.read_csv(tmp_path / "telemetry_summary.csv")
    assert list(summary.columns) == ["quantity", "value", "unit"]
    assert summary["quantity"].tolist() == [
        "travel_p50", "travel_p95", "travel_p99", "airtime_count", "airtime_mean", "airtime_longest", "rim_time",
        "rim_strikes",
        "bottom_outs", "sprung_natural_frequency", "unsprung_natural_frequency", "sag"]
    assert summary["value"].notna().all()


# --------------------------------------------------------------------------- measured records

def measured_file(tmp_path, text, name="ride.csv"):
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def ramp_text(rows=10, header="time,travel\n"):
    return header + "".join(f"{0.01 * i:.2f},{5.0 * i:.1f}\n" for i in range(rows))


def test_a_measured_file_is_read_with_or_without_header(tmp_path):
    with_header = telemetry.read_measured(measured_file(tmp_path, ramp_text()))
    without = telemetry.read_measured(measured_file(tmp_path, ramp_text(header=""), "bare.csv"))
    windows = telemetry.read_measured(measured_file(tmp_path, "\ufeff" + ramp_text().replace("\n", "\r\n"),
                                                    "bom.csv"))
    assert list(with_header.columns) == ["time", "travel"] and len(with_header) == 10
    assert with_header.equals(without) and with_header.equals(windows)
    assert with_header["travel"].iloc[-1] == 45.0


@pytest.mark.parametrize("text, message", [
    (ramp_text().replace("0.03,15.0", "0.03;15.0"), "line 5: expected two numbers"),
    (ramp_text().replace("0.03,15.0", "0.03,15.0,1"), "line 5: expected two numbers"),
    (ramp_text().replace("0.03,15.0", "0.03,deep"), "line 5: expected two numbers"),
    (ramp_text().replace("0.03,15.0", "0.03,nan"), "line 5: travel 'nan' is not a finite number"),
    (ramp_text().replace("0.03,15.0", "inf,15.0"), "line 5: time 'inf' is not a finite number"),
    (ramp_text().replace("0.03,15.0", "0.02,15.0"), "line 5: time 0.02 s does not increase"),
    (ramp_text().replace("0.03,15.0", "0.03,150.0"), "line 5: travel 150 % is outside [-10, 110] %"),
    (ramp_text(rows=3), "line 4: the file ends after 3 data rows"),
    (b"time,travel\n0,1\n\xff\xfe,2\n", "line 3: not UTF-8 text"),
    ("time,travel\n", "line 1: the file ends after 0 data rows"),
])
def test_measured_file_errors_name_the_file_and_line(tmp_path, text, message):
    path = measured_file(tmp_path, text)
    with pytest.raises(ValueError) as raised:
        telemetry.read_measured(path)
    assert str(raised.value).startswith(f"{path}, ") and message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_a_second_header_line_is_a_malformed_row(tmp_path):
    with pytest.raises(ValueError, match="line 2: expected two numbers"):
        telemetry.read_measured(measured_file(tmp_path, "time,travel\ntime,travel\n" + ramp_text(header="")))


def test_measured_velocity_is_minus_the_derivative_of_travel_in_metres():
    # Travel rising 50 % of a 0.2 m stroke per second: compression at 0.1 m/s, all LSC.
    frame = pd.DataFrame({"time": np.arange(11) * 0.1, "travel": np.arange(11) * 5.0})
    sheet = telemetry.analyse_measured(frame, 0.2, (-2.0, 2.0), "ride")
    assert sheet.zones["time_percent"].tolist() == pytest.approx([0, 100, 0, 0])
    assert sheet.zones["mean_abs_velocity"].iloc[1] == pytest.approx(0.1)


def test_measured_record_has_bottom_outs_but_no_airtime():
    travel = [50, 100, 101, 95, 99, 100, 90, 80]
    frame = pd.DataFrame({"time": np.arange(8) * 0.01, "travel": travel})
    sheet = telemetry.analyse_measured(frame, 0.2, (-2.0, 2.0), "ride")
    assert sheet.bottom_outs == 2
    assert not sheet.has_airtime and sheet.airtimes.size == 0
    rows = sheet.summary.set_index("quantity")
    for quantity in ("airtime_count", "airtime_mean", "airtime_longest"):
        assert math.isnan(rows.loc[quantity, "value"]) and rows.loc[quantity, "unit"] == telemetry.NOT_MEASURED
    assert rows.loc["bottom_outs", "value"] == 2


# --------------------------------------------------------------------------- command line

@pytest.mark.slow
def test_simulate_writes_the_telemetry_sheet_against_a_measured_ride(fmu_path, tmp_path):
    time = np.arange(0, 2.0, 0.005)
    ride = pd.DataFrame({"time": time, "travel": 30 + 20 * np.sin(2 * np.pi * 1.5 * time)})
    ride.to_csv(tmp_path / "ride.csv", index=False)
    out = tmp_path / "sim"
    result = cli("simulate", "--seeds", "1-2", "--trace-seeds", "1-2", "--duration", "1",
                 "--trace-interval", "0.01", "--telemetry-file", tmp_path / "ride.csv",
                 "--out", out, "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    assert "telemetry.png" in result.stdout and "measured, ride.csv" in result.stdout
    zones = pd.read_csv(out / "telemetry.csv")
    assert zones["zone"].tolist() == list(telemetry.ZONES)
    assert zones["time_percent"].sum() == pytest.approx(100)
    summary = pd.read_csv(out / "telemetry_summary.csv").set_index("quantity")
    simulate_summary = dict(pd.read_csv(out / "summary.csv").values)
    assert summary.loc["sag", "value"] == pytest.approx(float(simulate_summary["sag_percent"]))
    assert (out / "telemetry.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    measured = pd.read_csv(out / "telemetry_measured.csv")
    assert measured["time_percent"].sum() == pytest.approx(100)


@pytest.mark.slow
def test_simulate_refuses_a_bad_measured_file_before_simulating(tmp_path):
    (tmp_path / "ride.csv").write_text("time,travel\n0,10\n0,11\n")
    result = cli("simulate", "--seeds", "1", "--telemetry-file", tmp_path / "ride.csv", "--out", tmp_path / "sim")
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and "ride.csv, line 3: time 0 s does not increase" in result.stderr
    assert not (tmp_path / "sim").exists()


# --------------------------------------------------------------------------- failed rides

FMU_DISCARD = ("integration stopped at t = 0.00101503568 s of 10 s: max_steps integrator steps taken "
               "before the communication point (999981 steps accepted, 19 rejected)")


def test_a_failure_is_named_by_its_time_and_its_reason_without_the_fmu_repeats():
    from orchestrator.analysis.failed_ride import TITLE_REASON_LENGTH, RideFailure
    failure = RideFailure(0.00101503568, FMU_DISCARD, seed=1)
    assert failure.short_reason == "max_steps integrator steps taken before the communication point"
    assert failure.note() == ("the ride on seed 1 failed at t = 0.00102 s:\n"
                              "max_steps integrator steps taken before the communication point")
    title = failure.title()
    assert title.startswith("FAILED at t = 0.00102 s on seed 1: max_steps integrator")
    assert title.endswith("...") and len(title.split(": ", 1)[1]) <= TITLE_REASON_LENGTH + 3
    assert failure.titled("Telemetry: soft").splitlines() == [title, "Telemetry: soft"]


def test_a_trace_that_ends_before_its_ride_is_a_failure_and_a_complete_one_is_not():
    from orchestrator.analysis import failed_ride
    complete = trace(time=np.linspace(0.0, 10.0, 11))
    assert failed_ride.of_trace(complete, 10.0) is None
    cut = failed_ride.of_trace(complete.iloc[:4], 10.0, seed=3)
    assert (cut.time, cut.seed) == (3.0, 3)
    assert cut.short_reason == failed_ride.UNRECORDED          # a study records no reason
    assert failed_ride.of_trace(complete.iloc[:0], 10.0).time == 0.0


def test_the_telemetry_of_a_failed_ride_keeps_its_numbers_and_its_failure():
    """The tables are written as computed; the failure goes with them to the sheet."""
    from orchestrator.analysis.failed_ride import RideFailure
    failure = RideFailure(0.3, FMU_DISCARD)
    short = trace(v_net=[0.1, 0.2, 0.3, 0.4])
    failed = telemetry.analyse([short], X, MODEL, "failed", failure=failure)
    calm = telemetry.analyse([short], X, MODEL, "failed")
    assert failed.failure is failure and calm.failure is None
    pd.testing.assert_frame_equal(failed.zones, calm.zones)
    pd.testing.assert_frame_equal(failed.summary, calm.summary)
