"""Time to score one design point (20 seeds x 10 s), three ways, side by side:

  1. a C-only loop of the same model and integrator code, without the FMI layer;
  2. the orchestrator's fast FMU driver (one doStep per run, objectives from the accumulators);
  3. fmpy's simulate_fmu driving the y_ground input from the table at 1 ms steps
     (one seed, scaled to 20);

the fast driver on an ISO 8608 road of the same seeds beside the paper's terrain, and the
C loop and the driver under solver version 1 beside version 2 (the default).

    python bench/evaluate.py [--points 20] [--rounds 3] [--iso-class C]

Rounds alternate the measurements so that machine noise hits all of them alike; the
median of the rounds is reported. Everything runs on one core.
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import build_fmu  # noqa: E402
from orchestrator import design, terrain  # noqa: E402
from orchestrator.problem import EvaluationSettings, SolverSettings  # noqa: E402
from orchestrator.sim.evaluator import Evaluator  # noqa: E402
from orchestrator.sim.fmu import locate_fmu  # noqa: E402


def compile_c_loop(directory: Path) -> Path:
    sources = [build_fmu.SOURCE_DIR / s for s in build_fmu.SIMULATION_SOURCES]
    return build_fmu.compile_c(sources + [ROOT / "bench" / "c_loop.c"], directory / "c_loop",
                               [build_fmu.SOURCE_DIR], shared=False)


def time_c_loop(binary, settings, tables, points):
    result = subprocess.run([str(binary), repr(settings.solver.rtol), str(settings.solver.version), str(points),
                             repr(settings.duration), *map(str, tables)], capture_output=True, text=True, check=True)
    seconds, gf, rc, steps = result.stdout.split()
    return float(seconds), float(gf), float(rc), int(steps)


def time_driver(evaluator, points):
    started = time.perf_counter()
    for _ in range(points):
        point = evaluator.evaluate(design.DEFAULT)
    return (time.perf_counter() - started) / points, point.ground_following, point.ride_comfort, \
        sum(s.steps + s.rejected for s in point.rides)


def time_simulate_fmu(fmu, table_path, settings):
    """fmpy's own master loop over one seed, the input from the table; scaled to 20 seeds."""
    import numpy as np
    from fmpy import simulate_fmu
    data = np.genfromtxt(table_path, delimiter=",", names=True)
    signals = np.array(list(zip(data["time"], data["y_ground"])),
                       dtype=[("time", float), ("y_ground", float)])
    started = time.perf_counter()
    simulate_fmu(str(fmu), stop_time=settings.duration, output_interval=1e-3, input=signals,
                 relative_tolerance=settings.solver.rtol, output=["int_gap", "int_a1_sq"])
    return (time.perf_counter() - started) * len(settings.seeds)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=20, help="design points per measurement")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--iso-class", default="C", choices=tuple(terrain.ISO_CLASSES),
                        help="the ISO 8608 class whose road the driver also scores (default: C)")
    args = parser.parse_args()

    settings = EvaluationSettings()
    v1_settings = dataclasses.replace(settings, solver=SolverSettings(version=1))
    iso_settings = dataclasses.replace(settings, terrain=terrain.TerrainSpec(source="iso8608",
                                                                             iso_class=args.iso_class))
    fmu = locate_fmu()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        tables = terrain.ensure_tables(settings.seeds, settings.terrain, scratch / "terrain")
        binary = compile_c_loop(scratch)
        evaluator = Evaluator(settings, scratch / "terrain", fmu)
        iso_evaluator = Evaluator(iso_settings, scratch / "terrain", fmu)
        for warm_up in (evaluator, iso_evaluator):
            warm_up.evaluate(design.DEFAULT)                     # instances made, tables parsed
        v1_tables = terrain.ensure_tables(v1_settings.seeds, v1_settings.terrain, scratch / "terrain")
        v1_evaluator = Evaluator(v1_settings, scratch / "terrain", fmu)
        v1_evaluator.evaluate(design.DEFAULT)
        c_times, fmu_times, iso_times, slow_times, v1_c_times, v1_fmu_times = [], [], [], [], [], []
        for _ in range(args.rounds):
            c_seconds, c_gf, c_rc, c_steps = time_c_loop(binary, settings, tables.values(), args.points)
            f_seconds, f_gf, f_rc, f_steps = time_driver(evaluator, args.points)
            i_seconds, _, _, i_steps = time_driver(iso_evaluator, args.points)
            v1_c_seconds, _, _, v1_c_steps = time_c_loop(binary, v1_settings, v1_tables.values(), args.points)
            v1_f_seconds, _, _, v1_f_steps = time_driver(v1_evaluator, args.points)
            c_times.append(c_seconds)
            fmu_times.append(f_seconds)
            iso_times.append(i_seconds)
            v1_c_times.append(v1_c_seconds)
            v1_fmu_times.append(v1_f_seconds)
        v1_evaluator.close()
        slow_times.append(time_simulate_fmu(fmu, tables[1], settings))
        evaluator.close()
        iso_evaluator.close()

    c_time, fmu_time, iso_time, slow_time, v1_c_time, v1_fmu_time = map(
        statistics.median, (c_times, fmu_times, iso_times, slow_times, v1_c_times, v1_fmu_times))
    print(f"one design point = {len(settings.seeds)} seeds x {settings.duration:g} s, rtol {settings.solver.rtol:g}")
    print(f"  C-only loop            {1e3 * c_time:8.2f} ms   (steps+rejections {c_steps})")
    print(f"  fast FMU driver        {1e3 * fmu_time:8.2f} ms   (steps+rejections {f_steps})")
    print(f"  fmpy simulate_fmu      {1e3 * slow_time:8.1f} ms   (1 ms input steps, one seed x {len(settings.seeds)})")
    print(f"  fast driver, ISO {args.iso_class}     {1e3 * iso_time:8.2f} ms   (steps+rejections {i_steps}; "
          f"{terrain.describe(iso_settings.terrain)})")
    print(f"ratio fast driver / C-only loop:   {fmu_time / c_time:.3f}  (target <= 1.3)")
    print(f"ratio ISO class {args.iso_class} / paper terrain: {iso_time / fmu_time:.3f}  (target <= 1.3; "
          f"steps+rejections {i_steps / f_steps:.3f})")
    print(f"ratio simulate_fmu / fast driver:  {slow_time / fmu_time:.1f}")
    print(f"solver version 1 at rtol {v1_settings.solver.rtol:g}: C-only loop {1e3 * v1_c_time:.2f} ms "
          f"(steps+rejections {v1_c_steps}), fast driver {1e3 * v1_fmu_time:.2f} ms (steps+rejections {v1_f_steps})")
    print(f"ratio solver 1 / solver 2: C-only loop {v1_c_time / c_time:.3f}, fast driver {v1_fmu_time / fmu_time:.3f}, "
          f"steps+rejections {v1_c_steps / c_steps:.3f}")
    difference = max(abs(c_gf - f_gf) / f_gf, abs(c_rc - f_rc) / f_rc)
    print(f"objectives: C loop GF {c_gf:.12g} RC {c_rc:.12g}; driver GF {f_gf:.12g} RC {f_rc:.12g} "
          f"(relative difference {difference:.1e}: the same runs, means summed in another order)")


if __name__ == "__main__":
    main()
