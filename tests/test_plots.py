"""Figures of a run and of a study: files are written, are real PNGs, and the damping
curve drawn in Fig. 4 is the resolved Eq. 3a."""
from __future__ import annotations

import math

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from matplotlib import _pylab_helpers

from orchestrator import physics
from orchestrator.reports import figures, run_figures

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_BYTES = 5_000

TRAVEL = 0.2
TIRE = 0.0635
SPRING_LENGTH = 0.5
RAMP = 10.0
CONTACT = 100.0

# Distinct coefficients so each regime is identifiable.
PARAMS = {
    "k1": 6000.0, "k2": 20000.0,
    "b_RH": 4000.0, "b_RL": 2000.0, "b_CL": 3000.0, "b_CH": 1500.0,
    "v_cross_R": 1.0, "v_cross_C": -1.2,
}


def synthetic_trace(params=PARAMS, duration=2.0, dt=1e-3) -> pd.DataFrame:
    """Sinusoids in the ranges of a real run: a terrain sloping down ~1 m/s, a suspension
    working through most of its stroke, a tire that leaves the ground at the crests."""
    t = np.arange(0.0, duration + dt / 2, dt)
    yg = -1.0 * t + 0.02 * np.sin(2 * np.pi * 1.5 * t)
    x1 = -0.5 + 0.45 * np.sin(2 * np.pi * 2.0 * t)
    x2 = 0.8 + 0.35 * np.sin(2 * np.pi * 3.0 * t + 0.4)
    y2 = yg + x2 * TIRE
    y1 = y2 + SPRING_LENGTH + x1 * TRAVEL
    v1, v2 = np.gradient(y1, t), np.gradient(y2, t)
    v_net = 1.6 * np.sin(2 * np.pi * 2.5 * t)
    k1_mod = params["k1"] * (np.exp(-RAMP * (x1 + 1)) + np.exp(RAMP * x1) + 1)
    k2_mod = params["k2"] * (0.5 * (np.tanh(CONTACT * (1 - x2)) + 1) + np.exp(-RAMP * x2))
    a1 = np.gradient(v1, t)
    gap = np.maximum(0.0, x2 - 1)
    return pd.DataFrame({
        "time": t, "y1": y1, "v1": v1, "a1": a1, "y2": y2, "v2": v2, "a2": np.gradient(v2, t),
        "yg": yg, "x1": x1, "x2": x2, "v_net": v_net, "b1": physics.damping_curve(params, v_net),
        "k1_mod": k1_mod, "k2_mod": k2_mod, "gap": gap,
        "int_gap": np.cumsum(gap) * dt, "int_a1_sq": np.cumsum(a1 ** 2) * dt,
    })


def assert_png(path) -> None:
    assert path.is_file(), path
    assert path.stat().st_size > MIN_BYTES, (path, path.stat().st_size)
    with open(path, "rb") as handle:
        assert handle.read(8) == PNG_SIGNATURE
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    assert image.shape[0] >= 400 and image.shape[1] >= 600
    assert float(image[..., :3].std()) > 0.01, "image is blank"


@pytest.fixture(scope="module")
def trace() -> pd.DataFrame:
    return synthetic_trace()


# ----------------------------------------------------------------- the damping curve

@pytest.mark.parametrize("vn, key", [(-5.0, "b_CH"), (-1.0, "b_CL"), (0.5, "b_RL"), (5.0, "b_RH")])
def test_damping_curve_gives_each_regime_its_coefficient(vn, key):
    value = physics.damping_curve(PARAMS, vn)
    assert isinstance(value, float)
    assert value == pytest.approx(PARAMS[key], rel=1e-6)


def test_damping_curve_regimes_with_default_crossovers():
    params = dict(PARAMS, v_cross_R=2.0, v_cross_C=-2.0)
    got = physics.damping_curve(params, np.array([-5.0, -1.0, 1.0, 5.0]))
    want = [params["b_CH"], params["b_CL"], params["b_RL"], params["b_RH"]]
    np.testing.assert_allclose(got, want, rtol=1e-6)


def test_damping_curve_steps_are_centred_on_the_crossovers():
    # Each tanh step is half way at its centre: b1 is the mean of the two neighbours.
    at_cross_r = physics.damping_curve(PARAMS, PARAMS["v_cross_R"])
    at_zero = physics.damping_curve(PARAMS, 0.0)
    assert at_cross_r == pytest.approx(0.5 * (PARAMS["b_RL"] + PARAMS["b_RH"]), rel=1e-6)
    assert at_zero == pytest.approx(0.5 * (PARAMS["b_CL"] + PARAMS["b_RL"]), rel=1e-6)


def eq3a(p, q, vn):
    """Design brief section 2, written out term by term."""
    return ((p["b_CL"] - p["b_CH"]) / 2 * (math.tanh(q * (vn - p["v_cross_C"])) + 1)
            + (p["b_RL"] - p["b_CL"]) / 2 * (math.tanh(q * vn) + 1)
            + (p["b_RH"] - p["b_RL"]) / 2 * (math.tanh(q * (vn - p["v_cross_R"])) + 1)
            + p["b_CH"])


@pytest.mark.parametrize("vn", [-1.25, -0.3, 0.01, 0.97, 2.0])
def test_damping_curve_honours_the_steepness(vn):
    default = physics.damping_curve(PARAMS, vn)
    assert default == pytest.approx(eq3a(PARAMS, 100.0, vn), rel=1e-9)
    soft = physics.damping_curve(dict(PARAMS, damping_steepness=1.0), vn)
    assert soft == pytest.approx(eq3a(PARAMS, 1.0, vn), rel=1e-9)
    assert abs(soft - default) > 1.0            # the parameter is really used


# ----------------------------------------------------------------- run figures

def test_plot_positions(trace, tmp_path):
    out = run_figures.plot_positions(trace, tmp_path / "positions.png", title="Synthetic run")
    assert out == tmp_path / "positions.png"
    assert_png(out)


def test_plot_travel(trace, tmp_path):
    out = run_figures.plot_travel(trace, PARAMS["k1"], PARAMS["k2"], tmp_path / "travel.png")
    assert_png(out)


def rim_riding_trace() -> pd.DataFrame:
    """The synthetic run with a tire that also bottoms out: x2 from -0.2 to 1.1."""
    trace = synthetic_trace()
    trace["x2"] = 0.45 + 0.65 * np.sin(2 * np.pi * 3.0 * trace["time"] + 0.4)
    trace["y2"] = trace["yg"] + trace["x2"] * TIRE
    trace["y1"] = trace["y2"] + SPRING_LENGTH + trace["x1"] * TRAVEL
    return trace


def legend_labels(fig) -> list[str]:
    return [text.get_text() for ax in fig.axes if ax.get_legend() is not None
            for text in ax.get_legend().get_texts()]


def shaded_spans(ax, gid: str) -> list[tuple[float, float]]:
    """The time intervals [s] of the areas shaded as ``gid`` on ax."""
    spans = []
    for collection in ax.collections:
        if collection.get_gid() == gid:
            for path in collection.get_paths():
                times = path.vertices[:, 0]
                spans.append((float(times.min()), float(times.max())))
    return sorted(spans)


def shaded_time(trace: pd.DataFrame, mask: np.ndarray) -> float:
    """The time shaded for mask: each interval spans its samples' midpoints, (n - 1) dt."""
    dt = float(np.median(np.diff(trace["time"])))
    starts = np.count_nonzero(np.diff(mask.astype(int)) == 1) + int(mask[0])
    return float(mask.sum() - starts) * dt


def test_travel_figure_shades_rim_contact_apart_from_airtime():
    trace = rim_riding_trace()
    x2 = trace["x2"].to_numpy()
    fig = run_figures.travel_figure(trace, PARAMS["k1"], PARAMS["k2"])
    labels = legend_labels(fig)
    assert "rim on the ground (x2 <= 0)" in labels and "tire airborne (x2 > 1)" in labels
    panel = fig.axes[1]                                    # under the travel curves
    rim, air = shaded_spans(panel, "rim_contact"), shaded_spans(panel, "airborne")
    # Six rim contacts and six airtimes in 2 s at 3 Hz, each shaded where x2 says so.
    assert len(rim) == 6 and len(air) == 6
    dt = 1e-3
    for start, stop in rim:
        inside = trace["time"].between(start + dt, stop - dt)
        assert (x2[inside.to_numpy()] <= 0.0).all()
    assert sum(b - a for a, b in rim) == pytest.approx(shaded_time(trace, x2 <= 0.0), abs=dt / 2)
    assert sum(b - a for a, b in air) == pytest.approx(shaded_time(trace, x2 > 1.0), abs=dt / 2)
    # Their own colours: the rim is not drawn as an airtime.
    colours = {c.get_gid(): tuple(c.get_facecolor()[0][:3]) for c in panel.collections if c.get_gid()}
    assert colours["rim_contact"] != colours["airborne"]


def test_travel_figure_without_rim_contact_shades_none(trace):
    assert (trace["x2"] > 0.0).all() and (trace["x2"] > 1.0).any()
    fig = run_figures.travel_figure(trace, PARAMS["k1"], PARAMS["k2"])
    assert "rim on the ground (x2 <= 0)" not in legend_labels(fig)
    assert "tire airborne (x2 > 1)" in legend_labels(fig)
    assert all(not shaded_spans(ax, "rim_contact") for ax in fig.axes)
    assert shaded_spans(fig.axes[1], "airborne")


def test_travel_figure_of_a_grounded_run_has_no_shading(trace):
    grounded = trace.assign(x2=0.7 + 0.2 * np.sin(2 * np.pi * trace["time"]))
    fig = run_figures.travel_figure(grounded, PARAMS["k1"], PARAMS["k2"])
    assert not any(label.startswith(("tire airborne", "rim on")) for label in legend_labels(fig))
    assert all(c.get_gid() is None for ax in fig.axes for c in ax.collections)


def test_positions_figure_shades_rim_contact_in_every_panel(trace):
    fig = run_figures.positions_figure(rim_riding_trace())
    assert all(len(shaded_spans(ax, "rim_contact")) == 6 for ax in fig.axes)
    assert "rim on the ground (x2 <= 0)" in legend_labels(fig)
    plain = run_figures.positions_figure(trace)
    assert all(not shaded_spans(ax, "rim_contact") for ax in plain.axes)
    assert "rim on the ground (x2 <= 0)" not in legend_labels(plain)


def test_plot_travel_of_a_rim_riding_run(tmp_path):
    assert_png(run_figures.plot_travel(rim_riding_trace(), PARAMS["k1"], PARAMS["k2"], tmp_path / "rim.png"))


def test_plot_travel_rejects_non_positive_rates(trace, tmp_path):
    with pytest.raises(ValueError):
        run_figures.plot_travel(trace, 0.0, PARAMS["k2"], tmp_path / "travel.png")


def test_plot_damping(trace, tmp_path):
    out = run_figures.plot_damping(trace, PARAMS, tmp_path / "damping.png")
    assert_png(out)


@pytest.mark.parametrize("changes", [
    {"v_cross_R": 40.0, "v_cross_C": -50.0},                        # crossovers far off scale
    {"b_RH": 1000.0, "b_RL": 1000.0, "b_CL": 1000.0, "b_CH": 1000.0},  # flat curve
])
def test_plot_damping_unusual_designs(tmp_path, changes):
    params = dict(PARAMS, **changes)
    out = run_figures.plot_damping(synthetic_trace(params), params, tmp_path / "damping.png")
    assert_png(out)


@pytest.mark.slow
def test_plot_run_writes_the_three_figures(trace, tmp_path):
    directory = tmp_path / "nested" / "plots"
    open_figures = _pylab_helpers.Gcf.get_num_fig_managers()
    paths = run_figures.plot_run(trace, PARAMS, directory, "seed01")
    # Built off pyplot: nothing is registered with a GUI manager or left open.
    assert _pylab_helpers.Gcf.get_num_fig_managers() == open_figures
    assert [p.name for p in paths] == ["seed01_positions.png", "seed01_travel.png",
                                      "seed01_damping.png"]
    for path in paths:
        assert path.parent == directory
        assert_png(path)


def test_missing_column_is_reported(trace, tmp_path):
    with pytest.raises(KeyError, match="v_net"):
        run_figures.plot_damping(trace.drop(columns=["v_net"]), PARAMS, tmp_path / "d.png")


# ----------------------------------------------------------------- study figures

def _histories(scale_ccd=1.0):
    rng = np.random.default_rng(3)
    out = {}
    for name in ("CCD", "GPS", "CMA"):
        calls = np.arange(1, 201)
        best = np.minimum.accumulate(5.0 + 3.0 * rng.random(calls.size))
        best[:7] = np.inf                                  # unstable first designs
        out[name] = (calls, best * (scale_ccd if name == "CCD" else 1.0))
    out["NMS"] = (np.arange(1, 21), np.full(20, np.inf))  # never found a stable design
    return out


@pytest.mark.parametrize("scale_ccd", [1.0, 1e-4])     # linear and logarithmic score axis
def test_plot_convergence_with_infinite_scores(tmp_path, scale_ccd):
    out = figures.plot_convergence(_histories(scale_ccd), tmp_path / "convergence.png",
                                 title="Convergence")
    assert_png(out)


def test_plot_convergence_rejects_mismatched_lengths(tmp_path):
    with pytest.raises(ValueError, match="CCD"):
        figures.plot_convergence({"CCD": (np.arange(5), np.ones(4))}, tmp_path / "c.png")


def test_plot_final_scores_with_unstable_and_missing(tmp_path):
    names = ["CCD", "GPS", "NMS", "ASA", "CMA", "PSO", "Firefly"]
    table = pd.DataFrame({
        "[1.0, 0.0]": [0.0003, 0.0378, 0.0433, 0.4126, 0.2389, 0.1137, 0.1137],
        "[0.5, 0.5]": [3.773, 3.495, 3.975, 3.675, 3.221, 3.301, 3.277],
        "[0.0, 1.0]": [6.057, 5.781, np.inf, 6.344, 6.215, 5.896, np.nan],
    }, index=names)
    out = figures.plot_final_scores(table, tmp_path / "final.png")
    assert_png(out)


def test_plot_final_scores_all_unstable(tmp_path):
    table = pd.DataFrame({"[0.0, 1.0]": [np.inf, np.inf]}, index=["CCD", "GPS"])
    out = figures.plot_final_scores(table, tmp_path / "final.png", title="All unstable")
    assert out.is_file()
    with open(out, "rb") as handle:
        assert handle.read(8) == PNG_SIGNATURE


# ----------------------------------------------------------------- figures a reader can trust

def overlapping(texts, fig) -> list:
    from orchestrator.reports import style
    return style.boxes_overlap(list(texts), fig.canvas.get_renderer())


def test_travel_is_drawn_in_percent_of_stroke(trace):
    fig = run_figures.travel_figure(trace, PARAMS["k1"], PARAMS["k2"])
    travel = fig.axes[0]
    low, high = travel.get_ylim()
    assert low <= 0.0 and high >= 100.0 and high - low <= 115.0
    assert "% of stroke" in travel.get_ylabel()
    line = travel.get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), -100.0 * trace["x1"].to_numpy())
    # one y axis per panel: the tire and the multipliers have panels of their own
    assert len(fig.axes) == 3
    assert all(ax.get_position().x0 == fig.axes[0].get_position().x0 for ax in fig.axes)
    assert "Tire height" in fig.axes[1].get_ylabel() and fig.axes[2].get_yscale() == "log"


def test_travel_legends_are_outside_the_data(trace):
    fig = run_figures.travel_figure(rim_riding_trace(), PARAMS["k1"], PARAMS["k2"])
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        legend = ax.get_legend().get_window_extent(renderer)
        assert legend.x0 >= ax.get_window_extent(renderer).x1


def test_convergence_names_identical_curves_and_keeps_its_legend_off_the_axes(tmp_path):
    histories = _histories()
    histories["PSO"] = histories["GPS"]
    fig = figures.convergence_figure(histories)
    [legend] = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert any(label.startswith("GPS = PSO (best") and "identical" in label for label in labels)
    assert not any(label.startswith("PSO") for label in labels)
    assert all(ax.get_legend() is None for ax in fig.axes)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert legend.get_window_extent(renderer).x0 >= fig.axes[0].get_window_extent(renderer).x1
    assert [line.get_gid() for line in fig.axes[0].get_lines() if line.get_gid()].count("GPS = PSO") == 1


def test_convergence_keeps_different_curves_apart():
    histories = _histories()
    labels = [t.get_text() for t in figures.convergence_figure(histories).legends[0].get_texts()]
    assert not any(" = " in label for label in labels) and len(labels) == len(histories)


def test_final_score_labels_never_overlap():
    names = ["CCD", "GPS", "NMS", "ASA", "CMA", "PSO", "Firefly"]
    table = pd.DataFrame({"[1.0, 0.0]": [0.0004353, 0.0004343, 0.02062, 0.08589, 0.0527, 0.04761, 0.04761],
                          "[0.5, 0.5]": [3.987, 3.421, 3.144, 4.12, 3.646, 3.742, 3.742]}, index=names)
    fig = figures.final_scores_drawing(table)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        labels = [t for t in ax.texts if t.get_gid() == "score_label"]
        assert len(labels) == len(names)
        assert not overlapping(labels, fig)
        inside = ax.get_window_extent(renderer)
        assert all(inside.y1 >= t.get_window_extent(renderer).y1 for t in labels)


def _pareto_inputs():
    rng = np.random.default_rng(5)
    gf = 10 ** rng.uniform(-1.6, -0.3, 200)
    points = pd.DataFrame({"ground_following": gf, "ride_comfort": 7 + 5 * gf + rng.random(200),
                           "plausible": True, "penalty": 0.0})
    front = pd.DataFrame({"ground_following": [0.03, 0.03, 0.05], "ride_comfort": [7.4, 7.4, 7.2],
                          "plausible": True, "penalty": 0.0})
    bests = pd.DataFrame({"ground_following": [0.03], "ride_comfort": [7.4], "plausible": [True],
                          "label": ["[0.5, 0.5] NMS"]})
    return points, front, bests


def test_pareto_counts_a_repeated_front_point_once():
    fig = figures.pareto_drawing(*_pareto_inputs())
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "trade-off front (2 points)" in labels


def test_pareto_log_tick_labels_do_not_crowd():
    fig = figures.pareto_drawing(*_pareto_inputs())
    overview = fig.axes[0]
    assert overview.get_xscale() == "log"
    fig.canvas.draw()
    ticks = [t for t in overview.get_xticklabels() + overview.get_xticklabels(minor=True)
             if t.get_text() and overview.get_xlim()[0] <= t.get_position()[0] <= overview.get_xlim()[1]]
    assert len(ticks) >= 2
    assert not overlapping(ticks, fig)


def test_simulate_titles_its_figures_with_the_design_and_the_seed(trace, tmp_path, monkeypatch):
    from types import SimpleNamespace

    from orchestrator import design
    from orchestrator.problem import ModelConstants
    from orchestrator.reports import simulation
    titles = []
    real = run_figures.plot_run

    def plot_run(trace, params, directory, stem, title=None, failure=None):
        titles.append(title)
        return real(trace, params, directory, stem, title, failure=failure)

    monkeypatch.setattr(run_figures, "plot_run", plot_run)
    monkeypatch.setattr(simulation, "ride_table", lambda report: pd.DataFrame())
    monkeypatch.setattr(simulation, "summary_rows", lambda report: [])
    x = design.DEFAULT
    report = SimpleNamespace(problem=SimpleNamespace(settings=SimpleNamespace(model=ModelConstants())),
                             point=SimpleNamespace(x=x), traces={3: trace}, telemetry=None, trace_failures={})
    simulation._write_files(report, tmp_path)
    [title] = titles
    assert "seed 3" in title and f"k1={x[0]:.3g}" in title and f"v_cross_C={x[-1]:.3g}" in title
    assert (tmp_path / "figures" / "seed_0003_travel.png").is_file()
    fig = run_figures.travel_figure(trace, PARAMS["k1"], PARAMS["k2"], f"{title}: travel")
    assert "seed 3" in fig._suptitle.get_text()


# ----------------------------------------------------------------- a failed ride

FAILURE_REASON = ("integration stopped at t = 0.016 s of 10 s: max_steps integrator steps taken before "
                  "the communication point (999 steps accepted, 1 rejected)")


def run_figure_objects(trace, failure=None) -> dict:
    """The three run figures (Figs. 2-4) of a trace, unsaved, by kind."""
    return {"positions": run_figures.positions_figure(trace, "seed 1: positions", failure),
            "travel": run_figures.travel_figure(trace, PARAMS["k1"], PARAMS["k2"], "seed 1: travel", failure),
            "damping": run_figures.damping_figure(trace, PARAMS, "seed 1: damping", failure)}


def test_the_figures_of_a_failed_ride_say_failed_with_its_time_and_reason(trace):
    from orchestrator.analysis.failed_ride import RideFailure
    failure = RideFailure(0.016, FAILURE_REASON, seed=1)
    for kind, fig in run_figure_objects(trace.iloc[:17], failure).items():
        title = fig.get_suptitle()
        assert title.startswith("FAILED at t = 0.016 s on seed 1: max_steps integrator"), kind
        assert title.endswith(f"seed 1: {kind}"), kind
        notes = [t.get_text() for t in fig.axes[0].texts if t.get_gid() == "failure_note"]
        assert notes == [failure.note()], kind


def test_the_figures_of_a_calm_ride_say_nothing_of_failure(trace):
    for kind, fig in run_figure_objects(trace).items():
        assert fig.get_suptitle() == f"seed 1: {kind}"
        assert not [t for ax in fig.axes for t in ax.texts if t.get_gid() == "failure_note"], kind


def test_plot_run_hands_the_failure_to_each_figure(trace, tmp_path, monkeypatch):
    from orchestrator.analysis.failed_ride import RideFailure
    from orchestrator.reports import style
    titles = []
    monkeypatch.setattr(style, "save", lambda fig, path: titles.append(fig.get_suptitle()) or path)
    failure = RideFailure(0.016, FAILURE_REASON, seed=1)
    run_figures.plot_run(trace.iloc[:17], PARAMS, tmp_path, "seed01", "seed 1", failure=failure)
    assert len(titles) == 3 and all(t.startswith("FAILED at t = 0.016 s") for t in titles)


# ----------------------------------------------------------------- curves that hide each other

def _step_curve(calls: int, drops: dict[int, float], start: float = 4.1):
    """A best-so-far curve over calls 1..calls that falls to drops[call] at each call given."""
    best = np.full(calls, start)
    for call, value in sorted(drops.items()):
        best[call - 1:] = value
    return np.arange(1, calls + 1), best


def _pso_firefly_histories():
    """The quick study's [0.5, 0.5]: Firefly reaches PSO's best (PSO's call 9) at its call 17."""
    return {"GPS": _step_curve(60, {3: 4.0, 20: 3.4}), "PSO": _step_curve(60, {4: 3.88, 9: 3.742}),
            "Firefly": _step_curve(60, {7: 3.88, 17: 3.742})}


def test_a_shared_tail_starts_where_the_curves_meet_for_good():
    pso, firefly = _pso_firefly_histories()["PSO"], _pso_firefly_histories()["Firefly"]
    assert figures.shared_tail_start(pso, firefly) == 17
    assert figures.shared_tail_start(firefly, pso) == 17
    # Meeting at the start point's score and parting later hides nothing: no shared tail.
    assert figures.shared_tail_start(_step_curve(60, {5: 3.0}), _step_curve(60, {8: 3.5})) is None
    assert figures.shared_tail_start(_step_curve(10, {}, np.inf), _step_curve(10, {}, np.inf)) is None


def test_the_convergence_figure_names_a_partial_overlap_and_dashes_the_hidden_curve():
    fig = figures.convergence_figure(_pso_firefly_histories())
    ax = fig.axes[0]
    notes = [t.get_text() for t in ax.texts if t.get_gid() == "shared_tail_note"]
    assert notes == ["PSO = Firefly from call 17"]
    styles = {line.get_gid(): line.get_linestyle() for line in ax.get_lines() if line.get_gid()}
    assert styles == {"GPS": "-", "PSO": "-", "Firefly": "--"}
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["GPS (best 3.4)", "PSO (best 3.742)", "Firefly (best 3.742), = PSO from call 17"]


def test_identical_curves_are_one_line_and_no_partial_overlap():
    pso = _step_curve(60, {4: 3.88, 9: 3.742})
    fig = figures.convergence_figure({"GPS": _step_curve(60, {3: 4.0}), "PSO": pso, "Firefly": pso})
    assert not [t for t in fig.axes[0].texts if t.get_gid() == "shared_tail_note"]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["GPS (best 4)", "PSO = Firefly (best 3.742), identical curves"]
