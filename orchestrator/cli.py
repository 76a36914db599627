"""Command line: python -m orchestrator {simulate, terrain} ..."""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from . import design, terrain
from .evaluation import EvaluationSettings, SolverSettings


def parse_seeds(text: str) -> tuple[int, ...]:
    """'1-20', '3', '1,4,9-12' -> a tuple of seed numbers."""
    seeds = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                first, last = (int(v) for v in part.split("-", 1))
                if last < first:
                    raise ValueError
                seeds.extend(range(first, last + 1))
            elif part:
                seeds.append(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a seed list such as 1-20 or 1,4,9-12") from None
    if not seeds:
        raise argparse.ArgumentTypeError("no seeds given")
    return tuple(seeds)


def design_from_csv(path: str, row: str | None) -> np.ndarray:
    """A design from a results CSV: a row number, or 'best' (the lowest score column value)."""
    try:
        table = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise ValueError(f"cannot read results file '{path}': {error}") from None
    missing = [n for n in design.NAMES if n not in table.columns]
    if missing:
        raise ValueError(f"'{path}' has no design columns {', '.join(missing)}; "
                         f"a results CSV names the parameters {', '.join(design.NAMES)}")
    if row is None:
        if len(table) != 1:
            raise ValueError(f"'{path}' has {len(table)} rows: choose one with --row N or --row best")
        index = 0
    elif row == "best":
        if "score" not in table.columns:
            raise ValueError(f"'{path}' has no score column to find the best row by")
        index = int(np.argmin(table["score"].to_numpy(dtype=float)))
    else:
        try:
            index = int(row)
            table.iloc[index]
        except (ValueError, IndexError):
            raise ValueError(f"--row {row}: not a row of '{path}' (0 to {len(table) - 1}, or best)") from None
    return design.as_vector(table.iloc[index][list(design.NAMES)].to_numpy(dtype=float))


def _settings(args) -> EvaluationSettings:
    solver = SolverSettings(**{k: v for k, v in (("rtol", args.rtol), ("max_steps", args.max_steps))
                               if v is not None})
    return EvaluationSettings(seeds=args.seeds, duration=args.duration, start_mode=args.start_mode,
                              solver=solver,
                              terrain=dataclasses.replace(terrain.TerrainSpec(), duration=args.duration))


def command_simulate(args) -> int:
    from . import simulate
    x = design_from_csv(args.from_csv, args.row) if args.from_csv else design.parse(args.design)
    trace_seeds = args.trace_seeds if args.trace_seeds is not None else args.seeds[:1]
    report = simulate.run(x, _settings(args), args.out, trace_seeds, args.trace_interval, args.fmu)
    print(simulate.format_report(report, Path(args.out)))
    return 0


def command_terrain(args) -> int:
    spec = dataclasses.replace(terrain.TerrainSpec(), duration=args.duration, speed=args.speed)
    time, height = terrain.profile(args.seed, spec) if args.full_resolution else terrain.table(args.seed, spec)
    path = terrain.write_table(args.out, time, height)
    slopes = np.diff(height) / (np.diff(time) * spec.speed)
    print(f"seed {args.seed}: {len(time)} rows over {time[-1]:g} s to {path}; height {height[-1]:+.3f} m "
          f"at the end, slope mean {slopes.mean():+.3f}, std {slopes.std():.3f} m/m")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m orchestrator",
                                     description="Tune a quarter-bike suspension by simulation.")
    commands = parser.add_subparsers(dest="command", required=True)

    sim = commands.add_parser("simulate", help="score one design and write its traces and figures")
    source = sim.add_mutually_exclusive_group()
    source.add_argument("--design", help="'k1=4.4,b_RL=0.24' (others default) or 8 comma-separated "
                                         "values in kN/m, kN.s/m, m/s (default: the paper's default)")
    source.add_argument("--from-csv", metavar="FILE", help="take the design from a results CSV row")
    sim.add_argument("--row", help="with --from-csv: the row number, or 'best' (lowest score)")
    sim.add_argument("--seeds", type=parse_seeds, default=tuple(range(1, 21)),
                     help="terrain seeds to score on (default: 1-20)")
    sim.add_argument("--trace-seeds", type=parse_seeds,
                     help="seeds to record traces and figures for (default: the first scored seed)")
    sim.add_argument("--trace-interval", type=float, default=1e-3, help="trace sample interval, s")
    sim.add_argument("--duration", type=float, default=10.0, help="run length, s (default: 10)")
    sim.add_argument("--start-mode", choices=("equilibrium", "unloaded"), default="equilibrium")
    sim.add_argument("--rtol", type=float, help="integrator relative tolerance")
    sim.add_argument("--max-steps", type=int, help="integrator steps allowed per run")
    sim.add_argument("--out", default="results/simulate", help="output folder (default: %(default)s)")
    sim.add_argument("--fmu", help="FMU to use (default: build/QuarterBike.fmu, built if missing)")
    sim.set_defaults(run=command_simulate)

    ter = commands.add_parser("terrain", help="export a seed's terrain table as CSV for any FMI tool")
    ter.add_argument("--seed", type=int, required=True)
    ter.add_argument("--out", required=True, help="CSV to write (time,y_ground)")
    ter.add_argument("--duration", type=float, default=10.0)
    ter.add_argument("--speed", type=float, default=5.0, help="horizontal speed, m/s")
    ter.add_argument("--full-resolution", action="store_true",
                     help="every 0.1 ms sample instead of the 1 ms table the FMU is given")
    ter.set_defaults(run=command_terrain)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError, RuntimeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
