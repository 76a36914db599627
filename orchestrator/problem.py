"""The tuning problem: what a design point is scored on and judged by (design brief section 3).

A study poses one `TuningProblem`, built once from its resolved config (study/config.py,
`problem_of`), and every command given a study scores through it, so that a number means
the same thing wherever it is printed:

- `settings`: how a point is simulated (terrain seeds, the ride conditions: one terrain, at
  several speeds or a weighted mix of terrains; run length, model constants, solver) and judged (the damping-ratio constraints, the [constraints] limits
  that add to its penalty, the plausibility rules that never change a score);
- `weightings`: the [w_gf, w_rc] pairs the study scores under;
- `start` and `space`: where its searches start and the space they search.

A point's score under a weighting is `weighted_score`: the one place the formula lives.
Nothing here simulates; this module loads without fmpy.
"""
from __future__ import annotations

import dataclasses
import functools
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


def ride_name(seed: int, condition: "RideCondition | None" = None) -> str:
    """One simulated ride: 'seed 3', 'seed 3 at 8 m/s' (speeds) or 'seed 3 on iso-C' (a mix)."""
    where = condition.label if condition is not None else ""
    return f"seed {seed} {where}" if where else f"seed {seed}"


# ---- How a point is simulated and judged -----------------------------------------------------

@dataclass(frozen=True)
class ModelConstants:
    """The model's fixed parameters (SI), passed to the FMU under these names. The defaults
    are variables.def's start values: tests/test_physics_mirror.py ties them together."""
    m1: float = 50.0
    m2: float = 5.0
    g: float = 9.81
    travel: float = 0.2
    tire_thickness: float = 0.0635
    spring_length: float = 0.5
    ramp_rate: float = 10.0
    contact_steepness: float = 100.0
    damping_steepness: float = 100.0


SOLVER_VERSIONS = (1, 2)
# Each solver version's relative tolerance, chosen by its convergence study (docs/tolerance.md).
DEFAULT_RTOL = {1: 1e-5, 2: 3e-5}


@dataclass(frozen=True)
class SolverSettings:
    """How a ride is integrated. version is the FMU's solver_version: 2 locates the ride
    events inside each step and integrates the objectives from its dense output, 1 is the
    ride of the studies saved before versions existed (README, "Solver versions")."""
    version: int = 2
    rtol: float | None = None    # None: DEFAULT_RTOL of the version
    abs_tol: float = 1e-6
    max_steps: int = 1_000_000   # per ride: bounds a pathological point's cost
    run_time_limit: float = 30.0  # s of wall time per ride before the worker is stopped

    def __post_init__(self):
        if self.version not in SOLVER_VERSIONS:
            raise ValueError(f"solver version {self.version!r} is not one of {', '.join(map(str, SOLVER_VERSIONS))}")
        if self.rtol is None:
            object.__setattr__(self, "rtol", DEFAULT_RTOL[self.version])


@dataclass(frozen=True)
class MixedTerrain:
    """One entry of [evaluation] terrains: a terrain (at its own speed) and its share of the mix."""
    name: str                    # names its columns: ground_following_<name>, ride_comfort_<name>
    terrain: terrain.TerrainSpec
    weight: float = 1.0


@dataclass(frozen=True)
class RideCondition:
    """A terrain at a speed that every terrain seed is ridden on; a point's GF and RC are
    over its conditions (EvaluationSettings.conditions)."""
    tag: str                     # the suffix of its columns ('3mps', 'iso-C'); '' when alone
    terrain: terrain.TerrainSpec
    weight: float = 1.0
    label: str = ""              # how a ride names it: 'at 3 m/s', 'on iso-C'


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
    terrains: tuple[MixedTerrain, ...] = ()   # a mix; then `terrain` is its first (traces ride it)

    def __post_init__(self):
        self._tables_follow_the_solver()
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
        self._check_mix()

    def _tables_follow_the_solver(self) -> None:
        """Every terrain's tables are of the solver version's format (terrain.TerrainSpec.table_version)."""
        def of_version(spec: terrain.TerrainSpec) -> terrain.TerrainSpec:
            return dataclasses.replace(spec, table_version=self.solver.version)
        object.__setattr__(self, "terrain", of_version(self.terrain))
        object.__setattr__(self, "terrains", tuple(dataclasses.replace(t, terrain=of_version(t.terrain))
                                                   for t in self.terrains))

    def _check_mix(self) -> None:
        if not self.terrains:
            return
        if self.speeds:
            raise ValueError("speeds and terrains exclude each other: give each terrain of the mix its own speed")
        names = [t.name for t in self.terrains]
        if len(set(names)) != len(names):
            raise ValueError(f"the terrains of a mix need distinct names, got {names}")
        if not all(t.weight > 0 and math.isfinite(t.weight) for t in self.terrains):
            raise ValueError(f"the weights of a mix must be > 0, got {[t.weight for t in self.terrains]}")
        if self.terrain != self.terrains[0].terrain:
            raise ValueError("with terrains, terrain must be the first of them (the one traces ride)")
        for t in self.terrains:
            if t.terrain.duration < self.duration:
                raise ValueError(f"terrain '{t.name}' covers {t.terrain.duration} s but rides last {self.duration} s")

    @functools.cached_property      # built once: the evaluator asks for it at every point
    def conditions(self) -> tuple[RideCondition, ...]:
        """What every terrain seed is ridden on: the terrain at each of `speeds` (each with its
        own columns), each terrain of a mix (weighted), or the terrain alone at its speed."""
        if self.terrains:
            return tuple(RideCondition(t.name, t.terrain, t.weight, f"on {t.name}") for t in self.terrains)
        if self.speeds:
            return tuple(RideCondition(f"{v:g}mps", self.terrain_at(v), 1.0, f"at {v:g} m/s") for v in self.speeds)
        return (RideCondition("", self.terrain),)

    @property
    def condition_tags(self) -> tuple[str, ...]:
        """The conditions that get columns of their own: none for the terrain alone at its speed,
        so such a study keeps the paper's columns."""
        return tuple(c.tag for c in self.conditions if c.tag)

    def condition(self, tag: str) -> RideCondition | None:
        return next((c for c in self.conditions if c.tag == tag), None)

    @property
    def conditions_text(self) -> str:
        """'at 3, 5, 8 m/s' or 'on paper, iso-C and trail': where the rides of a point were, when
        not on one terrain at its speed; '' then."""
        if self.terrains:
            names = [t.name for t in self.terrains]
            return "on " + (", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else names[0])
        return f"at {format_speeds(self.speeds)}" if self.speeds else ""

    @property
    def ridden_speeds(self) -> tuple[float, ...]:
        """The speeds the terrain seeds are ridden at (in a mix, each terrain's own)."""
        return tuple(dict.fromkeys(c.terrain.speed for c in self.conditions))

    @property
    def rides_per_point(self) -> int:
        return len(self.seeds) * len(self.conditions)

    def mixed(self, means: dict[str, tuple[float, float]]) -> tuple[float, float]:
        """A mix's GF and RC: the weighted means of each terrain's means (tag -> GF, RC)."""
        total = sum(t.weight for t in self.terrains)
        return tuple(sum(t.weight * means[t.name][i] for t in self.terrains) / total for i in (0, 1))

    def with_duration(self, duration: float) -> "EvaluationSettings":
        """The settings with rides of another length, every terrain made as long."""
        def longer(spec: terrain.TerrainSpec) -> terrain.TerrainSpec:
            return dataclasses.replace(spec, duration=duration)
        return dataclasses.replace(self, duration=duration, terrain=longer(self.terrain),
                                   terrains=tuple(dataclasses.replace(t, terrain=longer(t.terrain))
                                                  for t in self.terrains))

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
    holdout_seeds: tuple[int, ...] = ()  # seeds no run rides: each weighting's best is scored on them at the end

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
        parts = [f"terrain seeds {format_seed_list(s.seeds)}", describe_terrain(s), f"{s.duration:g} s rides",
                 f"solver {s.solver.version}, rtol {s.solver.rtol:g}",
                 f"limits: {limits.describe(s.constraint_limits) or 'damping ratios only'}"]
        return ", ".join(parts)


def describe_terrain(settings: EvaluationSettings) -> str:
    """'the paper's terrain at 5 m/s', or a mix: 'a mix of paper (weight 1, the paper's
    terrain at 5 m/s) and iso-C (weight 1, ISO 8608 class C road ... at 5 m/s)'."""
    if not settings.terrains:
        return f"{terrain.describe(settings.terrain)}, at {format_speeds(settings.ridden_speeds)}"
    parts = [f"{t.name} (weight {t.weight:g}, {terrain.describe(t.terrain)} at {t.terrain.speed:g} m/s)"
             for t in settings.terrains]
    return "a mix of " + (", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0])
