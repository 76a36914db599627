"""Command line: python -m orchestrator {run, report, compare, simulate, terrain, ssp, build-fmu} ..."""
from __future__ import annotations

import argparse
import dataclasses
import errno
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from . import design, terrain
from .problem import EvaluationSettings, TuningProblem, format_speeds, parse_seed_list


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def parse_seeds(text: str) -> tuple[int, ...]:
    try:
        return parse_seed_list(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def parse_speeds(text: str) -> tuple[float, ...]:
    """'3,5,8' -> (3.0, 5.0, 8.0), checked as [evaluation] speeds is."""
    from .study.config import speed_list
    try:
        speeds = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a list of speeds in m/s such as 3,5,8") from None
    try:
        return tuple(speed_list("--speeds", speeds))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _problem(args) -> TuningProblem:
    """The problem simulate scores on: --config's, else the study's (--study, or the one a
    --from-csv file lies in), else the paper's; the flags given on top."""
    from .study import config
    from .study.folder import StudyFolder, find_study
    if args.config:
        base = config.problem_of(config.load(args.config))
    elif getattr(args, "study", None):
        base = StudyFolder(args.study).require().problem
    elif getattr(args, "from_csv", None) and find_study(args.from_csv):
        base = find_study(args.from_csv).problem
    else:
        base = config.problem_of(config.load(None))
    return dataclasses.replace(base, settings=_settings_with_flags(base.settings, args))


def _settings_with_flags(base: EvaluationSettings, args) -> EvaluationSettings:
    given = {k: v for k, v in (("rtol", args.rtol), ("max_steps", args.max_steps)) if v is not None}
    duration = base.duration if args.duration is None else args.duration
    return dataclasses.replace(
        base.with_duration(duration), seeds=args.seeds or base.seeds,
        speeds=base.speeds if args.speeds is None else args.speeds,
        start_mode=args.start_mode or base.start_mode, solver=dataclasses.replace(base.solver, **given))


def _design(args) -> np.ndarray:
    """The design to simulate: --design, a row of --from-csv, or a weighting's best of --study."""
    from .analysis import tunings
    weighting = tunings.parse_weighting(args.weighting) if args.weighting else None
    if args.study:
        from .reports import load_study, table2
        table = table2(load_study(args.study)).rename(columns={"score": "saved_score"})
        return tunings.tuning_design(tunings.pick_tuning(table, f"study {args.study}", args.row or "best", weighting))
    if args.from_csv:
        table = tunings.read_design_csv(Path(args.from_csv))
        return tunings.tuning_design(tunings.pick_tuning(table, f"'{args.from_csv}'", args.row, weighting))
    if args.row or (args.weighting and not args.sensitivity):
        raise ValueError("--row and --weighting choose a row of --from-csv or --study: add one of them "
                         "(--weighting also chooses the weighting of --sensitivity)")
    return design.parse(args.design)


def command_simulate(args) -> int:
    from .analysis import simulate
    from .reports import simulation
    x = _design(args)
    problem = _problem(args)
    trace_seeds = args.trace_seeds if args.trace_seeds is not None else problem.settings.seeds[:1]
    measured = _measured_telemetry(args.telemetry_file, x, problem.settings) if args.telemetry_file else None
    report = simulate.simulate_design(x, problem, Path(args.out) / "terrain", trace_seeds, args.trace_interval,
                                      args.fmu, measured, progress=_progress(args))
    simulation.write(report, args.out)
    print(simulation.format_report(report, Path(args.out)))
    if args.sensitivity:
        _simulate_sweeps(args, problem, report)
    return 0


def _progress(args) -> bool | None:
    """None: progress as fits stderr (a bar on a terminal, lines off it); False: none."""
    return False if args.no_progress else None


def _simulate_sweeps(args, problem: TuningProblem, report) -> None:
    """--sensitivity: the design's sweeps for each of the problem's weightings (or --weighting's)."""
    from .analysis import sensitivity, tunings
    from .reports import sensitivity as sensitivity_report
    weightings = [tunings.parse_weighting(args.weighting)] if args.weighting else list(problem.weightings)
    tables = sensitivity.sweep_design(report.point.x, problem, weightings, Path(args.out) / "terrain", args.fmu,
                                      scored=report.point)
    print("sensitivity, each parameter swept alone (the others held):")
    for _, table, png in sensitivity_report.write_sweeps(tables, args.out):
        print("\n".join(sensitivity_report.summary_lines(table, str(png), str(png.with_suffix(".csv")))))


def _measured_telemetry(path: str, x, settings: EvaluationSettings):
    """The user's measured record, read before anything is simulated and zoned with the
    design's own crossovers so that both sheets split velocity alike."""
    from .analysis import telemetry
    frame = telemetry.read_measured(path)
    return telemetry.analyse_measured(frame, settings.model.travel, telemetry.crossovers_of(x),
                                      f"measured, {Path(path).name}")


def command_terrain(args) -> int:
    if args.terrain and not args.study:
        raise ValueError("--terrain names a terrain of a study's mix: give the study with --study DIR")
    spec = _study_terrain(args) if args.study else terrain.TerrainSpec(
        source=_terrain_source(args), iso_class=args.iso_class or "", gd_n0=args.gd_n0 or 0.0,
        waviness=args.waviness, profile_file=args.profile_file or "", duration=args.duration or 10.0,
        speed=args.speed or 5.0)
    time, height = terrain.profile(args.seed, spec) if args.full_resolution else terrain.table(args.seed, spec)
    path = terrain.write_table(args.out, time, height)
    slopes = np.diff(height) / (np.diff(time) * spec.speed)
    print(f"seed {args.seed}, {terrain.describe(spec, args.seed)}: {len(time)} rows over {time[-1]:g} s "
          f"to {path}; height {height[-1]:+.3f} m at the end, slope mean {slopes.mean():+.3f}, "
          f"std {slopes.std():.3f} m/m")
    return 0


def _study_terrain(args) -> terrain.TerrainSpec:
    """The terrain a study rode (at --speed, one of its speeds; by default its terrain's own):
    the table written is the very one its points were scored on."""
    from .study.folder import StudyFolder
    given = [flag for flag, value in (("--source", args.source), ("--class", args.iso_class), ("--gd-n0", args.gd_n0),
                                      ("--profile-file", args.profile_file), ("--duration", args.duration))
             if value is not None]
    if given:
        raise ValueError(f"--study takes the terrain from the study's config.toml: drop {', '.join(given)}")
    settings = StudyFolder(args.study).require().problem.settings
    if settings.terrains or args.terrain:
        return _mixed_terrain(settings, args)
    speed = settings.terrain.speed if args.speed is None else args.speed
    if speed not in settings.ridden_speeds:
        raise ValueError(f"--speed {speed:g}: the study rode at {format_speeds(settings.ridden_speeds)}; "
                         f"choose one of them")
    return settings.terrain_at(speed)


def _mixed_terrain(settings: EvaluationSettings, args) -> terrain.TerrainSpec:
    """The terrain of a study's mix named by --terrain (by default its first), at its own speed."""
    names = [t.name for t in settings.terrains]
    if not names:
        raise ValueError(f"--terrain {args.terrain}: the study rode one terrain, not a mix; drop --terrain")
    chosen = next((t for t in settings.terrains if t.name == (args.terrain or names[0])), None)
    if chosen is None:
        raise ValueError(f"--terrain {args.terrain}: the study's mix has {', '.join(names)}; choose one of them")
    if args.speed is not None and args.speed != chosen.terrain.speed:
        raise ValueError(f"--speed {args.speed:g}: terrain {chosen.name} of the mix is ridden at "
                         f"{chosen.terrain.speed:g} m/s; drop --speed")
    return chosen.terrain


def _terrain_source(args) -> str:
    """--source, or the source whose settings are given (the paper's without any)."""
    if args.source:
        return args.source
    if args.profile_file:
        return "profile"
    return "iso8608" if args.iso_class or args.gd_n0 else "paper"


QUICK = {"study.budget": 60, "evaluation.seeds": [1, 2, 3, 4, 5]}
QUICK_NAME = "quick"          # --quick without --config; with one, <study.name>-quick


def command_run(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: a study needs at least 1 worker process; "
                         f"leave --workers out for one per core")
    study = None
    try:
        study = _open_study(args)
        return _run_study(study, args)
    except KeyboardInterrupt:               # Ctrl-C: the pool is stopped, the saved rows are kept
        hint = f"; continue with `run --resume {study.directory}`" if study else ""
        print(f"interrupted{hint}", file=sys.stderr)
        return 130
    finally:
        if study is not None:
            study.close()


def _open_study(args):
    """The study to resume (checked and locked), or a new one from the config and flags."""
    from .study import config
    from .study.runner import Study
    if args.resume:
        if args.config or args.quick or args.budget or args.name or args.trials or args.hyperparameters:
            raise ValueError("--resume continues a study with its saved config.toml; "
                             "drop --config, --quick, --budget, --trials, --hyperparameters and --name")
        return Study.open(args.resume)
    overrides = {**QUICK, "study.name": _quick_name(args)} if args.quick else {}
    for key, value in (("study.budget", args.budget), ("study.trials", args.trials),
                       ("study.name", args.name), ("study.output_dir", args.out), ("study.fmu", args.fmu),
                       ("optimizers.hyperparameters", args.hyperparameters)):
        if value is not None:
            overrides[key] = value
    resolved = config.load(args.config, overrides)
    return Study.create(resolved, Path(resolved["study"]["output_dir"]) / resolved["study"]["name"])


def _quick_name(args) -> str:
    """`quick`, or `<study.name>-quick` for a config's quick study (so each config has its own)."""
    from .study import config
    return f"{config.load(args.config)['study']['name']}-{QUICK_NAME}" if args.config else QUICK_NAME


def _run_study(study, args) -> int:
    s = study.config["study"]
    workers = args.workers if args.workers is not None else (s["workers"] or None)
    scheduler = args.scheduler if args.scheduler is not None else s["scheduler"]
    where = f"on Dask ({scheduler})" if scheduler else f"on {workers or 'all'} local worker(s)"
    conditions = study.settings.conditions_text
    print(f"study {study.directory}: {len(study.specs)} runs x {s['budget']} calls, "
          f"{len(study.settings.seeds)} terrain seeds{' ' + conditions if conditions else ''}, {where}",
          file=sys.stderr)
    started = time.perf_counter()
    fmu = args.fmu or s["fmu"] or None
    with _executor(study, scheduler, workers, fmu) as executor:
        study.execute(executor, progress=_progress(args), run_bars=args.run_bars)
    print(f"finished in {time.perf_counter() - started:.1f} s; results in {study.directory}/", file=sys.stderr)
    if args.no_report:
        print(f"reports not written (--no-report): python -m orchestrator report {study.directory}", file=sys.stderr)
        return 0
    return _report(study.directory, quiet=args.no_progress)


def _executor(study, scheduler: str, workers, fmu: str | None):
    """The local guarded pool, or a Dask cluster: the study cannot tell them apart."""
    from .sim import tasks
    if scheduler:
        from .sim.cluster import dask_executor, parse_scheduler
        parse_scheduler(scheduler)
        return dask_executor(scheduler, study.settings, study.terrain_dir, fmu)
    return tasks.make_pool(study.settings, study.terrain_dir, fmu, workers)


def _report(directory: Path, quiet: bool = False, workers: int | None = None, banner: bool = True) -> int:
    """Write the reports, their figures counted as they are drawn (study/progress.py); quiet
    silences the count, banner the lines before and after it."""
    from . import reports
    started = time.perf_counter()
    if banner and not quiet:
        print(f"writing the reports of {directory} ...", file=sys.stderr, flush=True)
    paths = reports.write_reports(directory, workers=workers, progress=False if quiet else None)
    if banner and not quiet:
        print(f"reports written in {time.perf_counter() - started:.1f} s", file=sys.stderr)
    table = Path(directory) / "reports" / "table1.md"
    if table.exists():
        print(table.read_text())
    print(f"reports: {', '.join(str(p) for p in paths[:3])}{' ...' if len(paths) > 3 else ''}")
    return 0


def command_report(args) -> int:
    # The command is the writing: no line about it, only the count of its figures.
    return _report(Path(args.study), quiet=args.no_progress, workers=args.workers, banner=False)


def report_workers(text: str) -> int:
    """report --workers: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def command_compare(args) -> int:
    from .analysis import compare
    from .reports import comparison
    from .study import config
    if args.seeds and not args.rescore:
        raise ValueError("--seeds chooses the terrain for --rescore: add --rescore")
    problem = config.problem_of(config.load(args.config)) if args.config else None
    default_seeds = problem.settings.seeds if problem else tuple(range(101, 121))
    seeds = (args.seeds or default_seeds) if args.rescore else None
    result = compare.compare_tunings(args.inputs, Path(args.out), rescore_seeds=seeds, fmu_path=args.fmu,
                                     workers=args.workers, all_runs=args.all_runs, problem=problem,
                                     progress=_progress(args))
    comparison.write_comparison(result)
    print(comparison.format_comparison(result))
    return 0


def command_ssp(args) -> int:
    from .reports import ssp
    if args.study is None and args.designs is None:
        raise ValueError("give a study folder (its Table 2's bests and start design) or --designs F.csv")
    export = ssp.csv_export(args.designs, args.study) if args.designs else ssp.study_export(args.study)
    ssp.bound_tuning(export, args.bind)       # an unknown name stops here, before the FMU is built
    fmu = _ssp_fmu(args.fmu, args.fmi_version)
    out = ssp.write_ssp(export, fmu, args.out, args.bind)
    print(ssp.summary(export, out, fmu, args.bind))
    return 0


def _ssp_fmu(path: str | None, fmi_version: int | None) -> Path:
    """The FMU to pack: --fmu, else the one the commands use (FMI 2.0), else for
    --fmi-version 3 build/QuarterBike-fmi3.fmu, built when missing; its version checked."""
    from .reports import ssp
    from .sim.fmu import locate_fmu
    if path is None and fmi_version == 3:
        fmu = _fmi3_fmu()
    else:
        fmu = locate_fmu(path)
    found = ssp.read_interface(fmu).fmi_version
    if fmi_version is not None and not found.startswith(f"{fmi_version}."):
        raise ValueError(f"--fmi-version {fmi_version}: the FMU '{fmu}' is FMI {found}")
    return fmu


def _fmi3_fmu() -> Path:
    from .sim import fmu_build
    return fmu_build.build_on_first_use(fmu_build.default_fmu(3), fmi_version=3)


def command_build_fmu(args) -> int:
    from .sim import fmu_build
    path = fmu_build.build(args.out, fmi_version=args.fmi_version)
    print(f"built and validated {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(prog="python -m orchestrator",
                                description="Tune a quarter-bike suspension by simulation.")
    commands = parser.add_subparsers(dest="command", required=True)

    sim = commands.add_parser("simulate", help="score one design and write its traces and figures")
    source = sim.add_mutually_exclusive_group()
    source.add_argument("--design", help="'k1=4.4,b_RL=0.24' (others default) or 8 comma-separated "
                                         "values in kN/m, kN.s/m, m/s (default: the paper's default)")
    source.add_argument("--from-csv", metavar="FILE",
                        help="take the design from a results CSV row; a CSV inside a study folder is "
                             "scored on that study's problem")
    source.add_argument("--study", metavar="DIR", help="a weighting's best design of the study in DIR, "
                                                       "scored on the study's problem")
    sim.add_argument("--row", help="with --from-csv: the row number, counted from 0 (the first row under "
                                   "the header), or 'best' (lowest score)")
    sim.add_argument("--weighting", metavar="W_GF,W_RC",
                     help="with --study or --from-csv: that weighting's best row, e.g. 0.5,0.5")
    sim.add_argument("--config", help="a study's TOML config: its model, terrain, solver, seeds, speeds "
                                      "and limits (default: the study's of --study or --from-csv, else the "
                                      "paper's); the flags below override it")
    sim.add_argument("--seeds", type=parse_seeds, help="terrain seeds to score on (default: 1-20)")
    sim.add_argument("--speeds", type=parse_speeds,
                     help="riding speeds to score every seed at, m/s, e.g. 3,5,8 (default: the terrain's "
                          "5 m/s; traces ride that)")
    sim.add_argument("--trace-seeds", type=parse_seeds,
                     help="seeds to record traces and figures for (default: the first scored seed)")
    sim.add_argument("--trace-interval", type=positive, default=1e-3, help="trace sample interval, s")
    sim.add_argument("--duration", type=positive, help="run length, s (default: 10)")
    sim.add_argument("--start-mode", choices=("equilibrium", "unloaded"), help="default: equilibrium")
    sim.add_argument("--rtol", type=float, help="integrator relative tolerance")
    sim.add_argument("--max-steps", type=int, help="integrator steps allowed per run")
    sim.add_argument("--telemetry-file", metavar="FILE",
                     help="a measured travel record, CSV time,travel (s, %% of stroke), to draw over "
                          "the simulated telemetry")
    sim.add_argument("--sensitivity", action="store_true",
                     help="also sweep each parameter alone around the design (the others held) and write "
                          "sensitivity_w<w_gf>-<w_rc>.csv and .png for each weighting (or --weighting's)")
    sim.add_argument("--out", default="results/simulate", help="output folder (default: %(default)s)")
    sim.add_argument("--fmu", help="FMU to use (default: build/QuarterBike.fmu, built if missing)")
    add_no_progress(sim, "rides")
    sim.set_defaults(handler=command_simulate)

    run = commands.add_parser("run", help="run the study (default: the paper's 7 optimizers x 3 weightings)")
    run.add_argument("--config", help="TOML file overriding the paper's study (see docs/configuration.md)")
    run.add_argument("--quick", action="store_true",
                     help="a short taste: 60 calls per run on 5 seeds, into <output_dir>/quick (or "
                          "<study.name>-quick with --config; --name chooses another)")
    run.add_argument("--budget", type=int, help="objective calls per run (study.budget)")
    run.add_argument("--trials", type=int, help="independent runs per optimizer and weighting")
    run.add_argument("--hyperparameters", metavar="PRESET",
                     help="paper (default: the paper's values) or tuned (a normalized search space and "
                          "values tuned for it; optimizers.hyperparameters)")
    run.add_argument("--name", help="study name: results go to <output_dir>/<name>/")
    run.add_argument("--out", help="output folder for studies (study.output_dir, default results)")
    run.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    run.add_argument("--fmu", help="FMU to score with, FMI 2.0 or 3.0 Co-Simulation (study.fmu; default: "
                                   "build/QuarterBike.fmu, built if missing); with --resume, for this run only")
    run.add_argument("--scheduler", help="score on Dask: tcp://HOST:PORT, or local:N for a LocalCluster "
                                         "of N workers (needs `pip install -e '.[dask]'`)")
    run.add_argument("--resume", metavar="DIR", help="continue the killed study in DIR")
    add_no_progress(run, "calls")
    run.add_argument("--no-report", action="store_true",
                     help="leave the tables and figures to a later `report DIR` (a study on a cluster, or one "
                          "whose CSVs are all that is wanted)")
    run.add_argument("--run-bars", action="store_true", help="on a terminal, a bar per run below the study's")
    run.set_defaults(handler=command_run)

    rep = commands.add_parser("report", help="regenerate a study's tables and figures from its CSVs")
    rep.add_argument("study", help="the study folder, e.g. results/paper")
    rep.add_argument("--workers", type=report_workers,
                     help="processes drawing the figures side by side (default: one per core; 1 draws "
                          "them one after another in this process); the files are the same")
    rep.add_argument("--no-progress", action="store_true", help="no count of the figures drawn on stderr")
    rep.set_defaults(handler=command_report)

    cmp_ = commands.add_parser("compare", help="tunings from saved results side by side")
    cmp_.add_argument("inputs", nargs="+", help="study folders or CSV files with design columns")
    cmp_.add_argument("--rescore", action="store_true", help="score every tuning on fresh terrain seeds")
    cmp_.add_argument("--seeds", type=parse_seeds, help="seeds for --rescore (default 101-120, or those of --config)")
    cmp_.add_argument("--config", help="score and judge on this config's problem (terrain, speeds, seeds, "
                                       "limits), as a study of it would; default: the first study's")
    cmp_.add_argument("--all-runs", action="store_true", help="every run of a study, not only each "
                                                               "weighting's best")
    cmp_.add_argument("--out", default="results/compare", help="output folder (default: %(default)s)")
    cmp_.add_argument("--workers", type=int, help="worker processes for scoring")
    cmp_.add_argument("--fmu", help="FMU to use (default: build/QuarterBike.fmu)")
    add_no_progress(cmp_, "rides")
    cmp_.set_defaults(handler=command_compare)

    ter = commands.add_parser("terrain", help="export a seed's terrain table as CSV for any FMI tool")
    ter.add_argument("--seed", type=int, required=True)
    ter.add_argument("--out", required=True, help="CSV to write (time,y_ground)")
    ter.add_argument("--study", metavar="DIR", help="the terrain of a study: exactly the table it scored seed K on")
    ter.add_argument("--terrain", metavar="NAME", help="with --study of a terrain mix: which of its terrains "
                                                       "(default: the first)")
    ter.add_argument("--duration", type=positive, help="ride length, s (default: 10)")
    ter.add_argument("--speed", type=positive, help="horizontal speed, m/s (default: 5; with --study one "
                                                    "of its speeds, by default its terrain's)")
    ter.add_argument("--source", choices=tuple(terrain.SOURCES),
                     help="terrain source (default: the one whose settings are given, else paper)")
    ter.add_argument("--class", dest="iso_class", choices=tuple(terrain.ISO_CLASSES),
                     help="iso8608: the ISO 8608 roughness class")
    ter.add_argument("--gd-n0", type=positive, help="iso8608: Gd(n0) in m^3, instead of a class")
    ter.add_argument("--waviness", type=positive, default=2.0, help="iso8608: waviness w (default: 2)")
    ter.add_argument("--profile-file", metavar="CSV", help="profile: a trail profile, CSV distance,height (m)")
    ter.add_argument("--full-resolution", action="store_true",
                     help="every 0.1 ms sample instead of the 1 ms table the FMU is given")
    ter.set_defaults(handler=command_terrain)

    ssp_ = commands.add_parser("ssp", help="an SSP 1.0 archive of a study's tunings (docs/ssp.md)")
    ssp_.add_argument("study", nargs="?", help="the study folder: a parameter set per weighting's best "
                                               "(Table 2) and one for its start design")
    ssp_.add_argument("--designs", metavar="CSV", help="every row of a design CSV instead, each a parameter "
                                                       "set named from its label or run_id column (on the "
                                                       "study's problem if a study is given or holds the file)")
    ssp_.add_argument("--out", required=True, help="the archive to write, e.g. tunings.ssp")
    ssp_.add_argument("--fmi-version", type=int, choices=(2, 3),
                      help="pack the FMI 3.0 FMU (build/QuarterBike-fmi3.fmu, built if missing); default 2")
    ssp_.add_argument("--fmu", help="FMU to pack (default: build/QuarterBike.fmu, built if missing)")
    ssp_.add_argument("--bind", metavar="NAME", help="the parameter set the SSD binds, by its name in the "
                                                     "archive, e.g. best_w0.5-0.5 (default: start; with "
                                                     "--designs, the first row's)")
    ssp_.set_defaults(handler=command_ssp)

    fmu_ = commands.add_parser("build-fmu", help="build the FMU from the model's C sources (done on first use)")
    fmu_.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    fmu_.add_argument("--out", help="FMU to write (default: build/QuarterBike.fmu in a checkout, or "
                                    "QuarterBike-fmi3.fmu for FMI 3.0; installed: a user cache folder)")
    fmu_.set_defaults(handler=command_build_fmu)
    return parser


def add_no_progress(command: argparse.ArgumentParser, units: str) -> None:
    """The same flag on every long command."""
    command.add_argument("--no-progress", action="store_true",
                         help=f"no progress on stderr: no bar on a terminal, no lines off it (the {units} "
                              f"done at most every 10 %% or 30 s, the time left)")


class OneLineErrorParser(argparse.ArgumentParser):
    """Usage errors as one `error:` line, like every other error of the command line."""

    def error(self, message):
        self.exit(2, f"error: {message} (see `{self.prog} --help`)\n")


# What to do about an OS error, by errno.
OS_ERROR_ADVICE = {
    errno.ENOSPC: "free some disk space and run again",
    errno.EDQUOT: "free some of your disk quota and run again",
    errno.EROFS: "the file system is read-only: make it writable or choose another location",
    errno.EACCES: "check its permissions, or choose another location",
    errno.EPERM: "check its permissions, or choose another location",
    errno.EISDIR: "that is a folder: give a file name",
    errno.ENOTDIR: "part of that path is a file, not a folder: choose another location",
    errno.EEXIST: "a file of that name is in the way: give a folder, or remove the file",
    errno.ENOENT: "check the path",
}
WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS}
RESUME_HINT = "; the rows saved so far are kept: continue with `run --resume <study folder>`"


def os_error_text(error: OSError) -> str:
    """`<what> '<path>': <strerror>; <what to do>`, or our own message when there is no path."""
    if error.filename is None:
        return str(error)
    what = "cannot write" if error.errno in WRITE_ERRNOS else "cannot use"
    text = f"{what} '{error.filename}': {error.strerror}"
    advice = OS_ERROR_ADVICE.get(error.errno)
    return f"{text}; {advice}" if advice else text


SIGPIPE_STATUS = 141       # 128 + SIGPIPE: what a shell reports for a tool whose reader closed the pipe


def _discard_output() -> None:
    """Point stdout and stderr at /dev/null, so that nothing more is written into the closed
    pipe (not even the flush at exit). The saved rows are safe: each was written whole."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError):
            pass
    os.close(devnull)


def main(argv=None) -> int:
    """Run a command; every expected failure is one `error:` line on stderr and exit status 2,
    Ctrl-C is `interrupted` and 130."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:          # the reader went away (`| head`): stop quietly, as Unix tools do
        _discard_output()
        return SIGPIPE_STATUS
    except OSError as error:
        resumable = args.command == "run" and error.errno in WRITE_ERRNOS
        print(f"error: {os_error_text(error)}{RESUME_HINT if resumable else ''}", file=sys.stderr)
        return 2
    except (ValueError, RuntimeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
