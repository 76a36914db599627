"""The tuning problem: what a design point is scored on and judged by (design brief section 3).

A study poses one `TuningProblem`, built once from its resolved config (study/config.py,
`problem_of`), and every command given a study scores through it, so that a number means
the same thing wherever it is printed:

- `settings`: how a point is simulated (terrain seeds, terrain, speeds, run length, model
  constants, solver) and judged (the damping-ratio constraints, the [constraints] limits
  that add to its penalty, the plausibility rules that never change a score);
- `weightings`: the [w_gf, w_rc] pairs the study scores under;
- `start` and `space`: where its searches start and the space they search.

A point's score under a weighting is `weighted_score`: the one place the formula lives.
Nothing here simulates; this module loads without fmpy.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import asdict, dataclass

from . import design, limits, terrain
from .optimizers import SearchSpace

START_MODES = {"equilibrium": 0, "unloaded": 1}
PAPER_WEIGHTINGS = ((1.0, 0.0), (0.5, 0.5), (0.0, 1.0))


def weighted_score(ground_following: float, ride_comfort: float, penalty: float, failed: bool,
                   weights) -> float:
    """score = w_gf * GF + w_rc * RC + penalty; +inf for a point that failed or is unphysical."""
    if failed:
        return math.inf
    w_gf, w_rc = weights
    return w_gf * ground_following + w_rc * ride_comfort + penalty


# ---- Terrain seeds and speeds as people write them ------------------------------------------

def parse_seed_list(text: str) -> tuple[int, ...]:
    """'1-20', '3', '1,4,9-12' -> the terrain seed numbers."""
    seeds = []
    for part in (p.strip() for p in text.split(",")):
        try:
            if "-" in part:
                first, last = (int(v) for v in part.split("-", 1))
                if last < first:
                    raise ValueError
                seeds.extend(range(first, last + 1))
            elif part:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(f"'{text}' is not a seed list such as 1-20 or 1,4,9-12") from None
    if not seeds:
        raise ValueError("no seeds given")
    return tuple(seeds)


def format_seed_list(seeds) -> str:
    """The inverse of parse_seed_list for display: '1-20' for consecutive seeds, else '1, 4, 9'."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        return "none"
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def format_speeds(speeds) -> str:
    """(3.0, 5.0, 8.0) -> '3, 5, 8 m/s'."""
    return ", ".join(f"{v:g}" for v in speeds) + " m/s"


def weighting_label(w_gf: float, w_rc: float) -> str:
    """'w0.5-0.5': the weighting's tag in file and column names."""
    return f"w{w_gf:g}-{w_rc:g}"


def _one_decimal(value: float) -> str:
    return f"{value:.1f}" if round(value, 1) == value else f"{value:g}"


def weighting_text(w_gf: float, w_rc: float) -> str:
    """'[0.5, 0.5]': the weighting as the paper writes it."""
    return f"[{_one_decimal(w_gf)}, {_one_decimal(w_rc)}]"


def numbered_repeats(names, mark: str = " #") -> list[str]:
    """Names made unique in order: a repeat gets its count ('gps', 'gps #2', 'gps #3')."""
    seen: dict[str, int] = {}
    unique = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        unique.append(name if seen[name] == 1 else f"{name}{mark}{seen[name]}")
    return unique


def ride_name(seed: int, speed: float, speeds) -> str:
    """One simulated ride: 'seed 3', or 'seed 3 at 8 m/s' when speeds are set."""
    return f"seed {seed} at {speed:g} m/s" if speeds else f"seed {seed}"


# ---- How a point is simulated and judged -----------------------------------------------------

@dataclass(frozen=True)
class ModelConstants:
    """The model's fixed parameters (SI), passed to the FMU under these names. The defaults
    are variables.def's start values: tests/test_model_constants.py ties them together."""
    m1: float = 50.0
    m2: float = 5.0
    g: float = 9.81
    travel: float = 0.2
    tire_thickness: float = 0.0635
    spring_length: float = 0.5
    ramp_rate: float = 10.0
    contact_steepness: float = 100.0
    damping_steepness: float = 100.0


@dataclass(frozen=True)
class SolverSettings:
    rtol: float = 1e-5           # chosen by the convergence study, docs/tolerance.md
    abs_tol: float = 1e-6
    max_steps: int = 1_000_000   # per ride: bounds a pathological point's cost
    run_time_limit: float = 30.0  # s of wall time per ride before the worker is stopped


@dataclass(frozen=True)
class EvaluationSettings:
    seeds: tuple[int, ...] = tuple(range(1, 21))     # terrain seeds
    duration: float = 10.0
    start_mode: str = "equilibrium"
    model: ModelConstants = ModelConstants()
    solver: SolverSettings = SolverSettings()
    terrain: terrain.TerrainSpec = terrain.TerrainSpec()
    constraints: design.Constraints = design.Constraints()
    constraint_limits: limits.Limits = limits.Limits()     # [constraints]: they add to the penalty
    plausibility: limits.Limits = limits.PLAUSIBLE          # [plausibility]: they judge, never score
    speeds: tuple[float, ...] = ()      # m/s; empty: the terrain's own speed only

    def __post_init__(self):
        if self.start_mode not in START_MODES:
            raise ValueError(f"start_mode '{self.start_mode}' is not one of {', '.join(START_MODES)}")
        if not self.seeds:
            raise ValueError("at least one terrain seed is needed")
        if self.terrain.duration < self.duration:
            raise ValueError(f"the terrain covers {self.terrain.duration} s but rides last {self.duration} s")
        if not all(v > 0 for v in self.speeds) or len(set(self.speeds)) != len(self.speeds):
            raise ValueError(f"speeds must be distinct and > 0, got {list(self.speeds)}")
        for speed in self.speeds:
            self.terrain_at(speed)      # a terrain spec refuses a speed it cannot give (a profile too short)

    @property
    def ridden_speeds(self) -> tuple[float, ...]:
        """The speeds every terrain seed is ridden at."""
        return self.speeds or (self.terrain.speed,)

    @property
    def rides_per_point(self) -> int:
        return len(self.seeds) * len(self.ridden_speeds)

    def terrain_at(self, speed: float) -> terrain.TerrainSpec:
        """Each seed's terrain ridden at speed: the terrain spec with its speed replaced."""
        return dataclasses.replace(self.terrain, speed=speed)

    def fingerprint(self) -> str:
        """Changes with every setting that changes a score (the wall-time limit excepted)."""
        settings = asdict(self)
        settings["solver"].pop("run_time_limit")
        return hashlib.sha256(repr(sorted(settings.items())).encode()).hexdigest()[:16]


# ---- The problem -----------------------------------------------------------------------------

@dataclass(frozen=True)
class TuningProblem:
    """What a study minimizes: its settings, weightings, start design and search space."""
    settings: EvaluationSettings = EvaluationSettings()
    weightings: tuple[tuple[float, float], ...] = PAPER_WEIGHTINGS
    start: tuple[float, ...] = tuple(design.DEFAULT)
    space: SearchSpace | None = None     # None: the paper's design units
    trace_seed: int = 1                  # the terrain seed the study traces its bests on

    @property
    def constrained(self) -> bool:
        """Whether [constraints] limits add to the penalty (beyond the damping ratios)."""
        return self.settings.constraint_limits.any

    def active_limits(self, x, facts: limits.RideFacts) -> str:
        """The [constraints] limits design x sits on (within 1 %) or beyond: 'sag <= 35 %; ...'."""
        return limits.active_limits(limits.checks(self.settings.constraint_limits, x, facts))

    def describe(self) -> str:
        """One line: the terrain seeds, terrain, speeds, solver and the limits in force."""
        s = self.settings
        speeds = format_speeds(s.ridden_speeds)
        parts = [f"terrain seeds {format_seed_list(s.seeds)}", terrain.describe(s.terrain), f"at {speeds}",
                 f"{s.duration:g} s rides", f"rtol {s.solver.rtol:g}",
                 f"limits: {limits.describe(s.constraint_limits) or 'damping ratios only'}"]
        return ", ".join(parts)
