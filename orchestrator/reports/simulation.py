"""What `simulate` writes and prints: scores.csv (one row per ride), summary.csv (the design,
its scores, its plausibility verdict and the rider's numbers), each traced seed's trace and
figures (the paper's Figs. 2-4), and the telemetry sheet."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from .. import design
from ..analysis import rider
from ..analysis.simulate import SimulationReport
from ..files import naming
from ..problem import ride_name
from ..study.results import per_condition_columns
from . import run_figures, telemetry_sheet

RIDE_COLUMNS = ("seed", "ground_following", "ride_comfort", "failed", "reason", "steps", "rejected",
                "wall_time", "time_reached", "rim_strikes", "rim_time", "bottom_outs", "bottom_time",
                "top_outs", "airborne_time", "min_x1", "min_x2")
SHOWN_COLUMNS = ("seed", "terrain", "speed", "ground_following", "ride_comfort", "steps", "wall_time", "failed")


def ride_table(report: SimulationReport) -> pd.DataFrame:
    """One row per ride; with speeds set, a speed column (m/s) follows the seed, and in a mix
    the terrain's name and its speed."""
    where = ("terrain", "speed") if report.problem.settings.terrains else ("speed",) if report.tags else ()
    columns = ("seed", *where, *RIDE_COLUMNS[1:])
    rows = [{**{c: getattr(r, c) for c in columns if c != "terrain"}, "terrain": r.condition}
            for r in report.point.rides]
    return pd.DataFrame(rows, columns=list(columns))


def verdict(report: SimulationReport) -> dict[str, object]:
    """The plausibility verdict and the active limits, as summary.csv and compare name them."""
    point = report.point
    return {"plausible": point.plausible, "implausible_reasons": point.implausible_reasons,
            "active_limits": report.active_limits}


def summary_rows(report: SimulationReport) -> list[tuple[str, object]]:
    point = report.point
    rows = [(name, value) for name, value in zip(design.NAMES, point.x)]
    rows += [("ground_following", point.ground_following), ("ride_comfort", point.ride_comfort),
             *per_condition_columns(point, report.tags).items(),
             ("penalty", point.penalty), ("failed", point.failed), ("reason", point.reason)]
    rows += [(f"score_{w_gf:g}_{w_rc:g}", point.score((w_gf, w_rc))) for w_gf, w_rc in report.problem.weightings]
    rows += list(verdict(report).items())
    return rows + list(report.summary.items())


def short_design(x) -> str:
    """The design in short form for a figure's title, on two lines: 'design k1=6, k2=20,
    b_RH=..., b_RL=...,' and the rest (3 digits, the units of design.PARAMETERS)."""
    parts = [f"{p.name}={v:.3g}" for p, v in zip(design.PARAMETERS, design.as_vector(x))]
    return "design " + ", ".join(parts[:4]) + ",\n" + ", ".join(parts[4:])


def write(report: SimulationReport, out_dir: str | Path) -> None:
    out_dir = Path(out_dir)
    with naming(out_dir):    # pandas' and matplotlib's failed writes name no file
        _write_files(report, out_dir)


def _write_files(report: SimulationReport, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    ride_table(report).to_csv(out_dir / "scores.csv", index=False)
    pd.DataFrame(summary_rows(report), columns=["quantity", "value"]).to_csv(out_dir / "summary.csv", index=False)
    params = {**dataclasses.asdict(report.problem.settings.model), **design.to_fmu_parameters(report.point.x)}
    for seed, trace in report.traces.items():
        (out_dir / "traces").mkdir(exist_ok=True)
        trace.to_csv(out_dir / "traces" / f"seed_{seed:04d}.csv", index=False)
        run_figures.plot_run(trace, params, out_dir / "figures", f"seed_{seed:04d}",
                             f"{short_design(report.point.x)}\nseed {seed}",
                             failure=report.trace_failures.get(seed))
    if report.telemetry is not None:
        seeds = ", ".join(str(seed) for seed in report.traces)
        telemetry_sheet.write_sheet(report.telemetry, out_dir, measured=report.measured,
                                    title=f"Telemetry: {short_design(report.point.x)}\n"
                                          f"{report.telemetry.label}" + (f" (seed {seeds})" if seeds and "seed" not in report.telemetry.label else ""))


def format_report(report: SimulationReport, out_dir: Path) -> str:
    point = report.point
    lines = [f"problem: {report.problem.describe()}", f"design: {design.describe(point.x)}"]
    if point.rides:
        table = ride_table(report)
        table = table[[c for c in table.columns if c in SHOWN_COLUMNS]]
        lines.append(table.to_string(index=False, float_format=lambda v: f"{v:.5g}"))
    if point.failed:
        lines.append(f"FAILED: {point.reason}  (score +inf)")
    else:
        settings = report.problem.settings
        rides = f"{len(point.rides)} {'rides' if report.tags else 'seeds'}"
        mean = "weighted mean" if settings.terrains else "mean"
        lines.append(f"{mean} over {rides}: ground following {point.ground_following:.5g}, "
                     f"ride comfort {point.ride_comfort:.5g} m/s^2, penalty {point.penalty:.5g}")
        lines += [f"  {settings.condition(tag).label}: ground following {gf:.5g}, ride comfort {rc:.5g} m/s^2"
                  for tag, (gf, rc) in point.by_condition.items()]
    lines.append("scores: " + ", ".join(f"[{w_gf:g}, {w_rc:g}] {point.score((w_gf, w_rc)):.5g}"
                                        for w_gf, w_rc in report.problem.weightings))
    lines.append(_verdict_line(report))
    if report.summary:
        # A point's evaluation stops at its first failed ride: the events are of those before.
        note = ""
        if point.failed and point.rides:
            last = point.rides[-1]
            note = f"{ride_name(last.seed, report.problem.settings.condition(last.condition))} failed and is left out"
        lines.append("on the bike:")
        lines.append(rider.format_summary(report.summary, list(report.traces), note,
                                          report.problem.settings.conditions_text,
                                          traced_failure=_failure_text(report)))
    if report.telemetry is not None:
        lines.append(format_zones(report))
    written = "scores.csv, summary.csv" + (", traces/, figures/" if report.traces else "")
    if report.telemetry is not None:
        written += ", telemetry.png, telemetry.csv, telemetry_summary.csv"
        if report.measured is not None:
            written += ", telemetry_measured.csv, telemetry_measured_summary.csv"
    lines.append(f"written to {out_dir}/ ({written})")
    return "\n".join(lines)


def _verdict_line(report: SimulationReport) -> str:
    point = report.point
    text = "plausible: yes" if point.plausible else f"plausible: no ({point.implausible_reasons})"
    if report.problem.constrained:
        text += f"; active limits: {report.active_limits or 'none'}"
    return text


def _failure_text(report: SimulationReport) -> str:
    """The traced ride's failure on one line, as the printed summary gives it; '' if none."""
    failure = report.trace_failure
    return "" if failure is None else _one_line(failure.note())


def _one_line(text: str) -> str:
    return " ".join(text.split())


def format_zones(report: SimulationReport) -> str:
    """Time in each damper zone, simulated and (if given) measured; of a failed traced ride,
    its failure instead of the shares (they would be of a ride that did not happen)."""
    lines = ["time in the damper zones (% of the traced time; telemetry.png):"]
    for sheet in (report.telemetry, report.measured):
        if sheet is None:
            continue
        if sheet.failure is not None:
            lines.append(f"  {sheet.label}: none, {_one_line(sheet.failure.note())}")
            continue
        shares = ", ".join(f"{zone} {share:.1f}" for zone, share in
                           zip(sheet.zones["zone"], sheet.zones["time_percent"]))
        lines.append(f"  {sheet.label}: {shares}")
    return "\n".join(lines)
