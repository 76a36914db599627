"""The study configuration: a TOML file over the paper's study as defaults.

Every key is checked before anything runs: an unknown key, a value of the wrong type or
out of range is a ConfigError that names the key and says what is allowed. The resolved
configuration (every default filled in) is saved with the results as config.toml, so a
study can be resumed or repeated from its folder alone.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Callable

from .. import design, limits, terrain
from ..optimizers import PRESETS, check_hyperparameters, default_hyperparameters, preset_hyperparameters
from ..problem import (DEFAULT_RTOL, PAPER_WEIGHTINGS, SOLVER_VERSIONS, START_MODES, EvaluationSettings,
                       MixedTerrain, ModelConstants, SolverSettings, TuningProblem, format_seed_list,
                       parse_seed_list)
from . import results
from .planning import PAPER_ORDER, PRESET_KEY, RunSpec, runs_of, search_of, search_space  # noqa: F401 (re-exported)


class ConfigError(ValueError):
    pass


# ---- Value checks: each returns the cleaned value or raises ConfigError ---------------------

def _number(key, value, low=None, high=None, strict_low=False, integer=False):
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        raise ConfigError(f"{key} must be {kind}, got {value!r} ({type(value).__name__})")
    if not integer and not math.isfinite(value):
        raise ConfigError(f"{key} must be finite, got {value!r}")
    if low is not None and (value <= low if strict_low else value < low):
        raise ConfigError(f"{key} must be {'>' if strict_low else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        raise ConfigError(f"{key} must be <= {high}, got {value!r}")
    return value if integer else float(value)


def positive(key, value):
    return _number(key, value, 0, strict_low=True)


def nonnegative(key, value):
    return _number(key, value, 0)


def any_number(key, value):
    return _number(key, value)


def count(minimum):
    return lambda key, value: _number(key, value, minimum, integer=True)


def fraction(key, value):
    return _number(key, value, 0, 1, strict_low=True)


def text(key, value):
    if not isinstance(value, str):
        raise ConfigError(f"{key} must be a string, got {value!r}")
    return value


def boolean(key, value):
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {value!r}")
    return value


def choice(options):
    def check(key, value):
        if value not in options:
            raise ConfigError(f"{key} = {value!r} is not allowed; choose one of {', '.join(map(str, options))}")
        return value
    return check


def iso_class(key, value):
    """An ISO 8608 class letter, or '' for none (then gd_n0 gives the roughness)."""
    return value if value == "" else choice(tuple(terrain.ISO_CLASSES))(key, value)


def profile_file(key, value):
    """A readable, well-formed profile CSV, stored as an absolute path so that the saved
    config of a study finds it from any folder; '' for none."""
    text(key, value)
    if not value:
        return value
    path = str(Path(value).expanduser().resolve())     # relative to the current folder, like output_dir
    try:
        terrain.read_profile(path)
    except ValueError as error:
        raise ConfigError(f"{key}: {error}") from None
    return path


def scheduler(key, value):
    """'' (the local pool), 'local:N' (a Dask LocalCluster) or a Dask scheduler address."""
    text(key, value)
    if value:
        from ..sim.cluster import parse_scheduler
        try:
            parse_scheduler(value)
        except ValueError as error:
            raise ConfigError(f"{key}: {error}") from None
    return value


def holdout_seeds(key, value):
    """Seeds as `seeds` takes them, or [] for none."""
    return [] if value == [] else seeds(key, value)


def seeds(key, value):
    """A list of seed integers, or a string range '1-20' / '1,4,9-12'."""
    if isinstance(value, str):
        try:
            return list(parse_seed_list(value))
        except ValueError as error:
            raise ConfigError(f"{key}: {error}") from None
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{key} must be a non-empty list of integers or a range like '1-20', got {value!r}")
    return [_number(f"{key}[{i}]", v, 0, integer=True) for i, v in enumerate(value)]


MAX_SPEEDS = 10     # each speed multiplies the cost of a point


def speed_list(key, value):
    """Riding speeds in m/s, distinct and > 0; [] for the terrain's own speed alone."""
    if not isinstance(value, list):
        raise ConfigError(f"{key} must be a list of speeds in m/s, e.g. [3.0, 5.0, 8.0], or [] for "
                          f"[terrain] speed alone; got {value!r}")
    if len(value) > MAX_SPEEDS:
        raise ConfigError(f"{key} has {len(value)} speeds; at most {MAX_SPEEDS} are allowed")
    cleaned = [positive(f"{key}[{i}]", v) for i, v in enumerate(value)]
    columns = [results.speed_columns([v]) for v in cleaned]     # speeds the CSV cannot tell apart repeat
    for i, name in enumerate(columns):
        if name in columns[:i]:
            j = columns.index(name)
            raise ConfigError(f"{key}[{i}] = {value[i]!r} repeats {key}[{j}] ({cleaned[j]:g} m/s to 6 digits)")
    return cleaned


MAX_TERRAINS = 10   # each terrain of a mix multiplies the cost of a point
MIX_KEYS = ("name", "weight")
NAME_CHARACTERS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-")


def default_terrain_name(entry: dict) -> str:
    """A mix terrain's name when none is given: 'paper', 'iso-C' (or 'iso-gd'), or the profile's file stem."""
    if entry["source"] == "iso8608":
        return f"iso-{entry['iso_class']}" if entry["iso_class"] and not entry["gd_n0"] else "iso-gd"
    if entry["source"] == "profile":
        return Path(entry["profile_file"]).stem or "profile"
    return entry["source"]


def terrain_name(key, value):
    """A name that can end a CSV column: letters, digits, '_', '.', '-'."""
    text(key, value)
    if not value or not set(value) <= NAME_CHARACTERS:
        raise ConfigError(f"{key} = {value!r}: a terrain's name is its columns' suffix; use letters, digits, "
                          f"'_', '.' and '-', e.g. \"iso-C\"")
    return value


def terrain_list(key, value):
    """[evaluation] terrains: a mix of terrains, each a table of [terrain] keys (their defaults
    are the paper's terrain's) with an optional name and weight; [] for [terrain] alone."""
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"{key} must be a list of terrain tables, e.g. [{{source = \"paper\"}}, "
                          f"{{source = \"iso8608\", iso_class = \"C\", weight = 2.0}}], or [] for [terrain] alone")
    if len(value) > MAX_TERRAINS:
        raise ConfigError(f"{key} has {len(value)} terrains; at most {MAX_TERRAINS} are allowed")
    mix = [_mix_entry(f"{key}[{i}]", entry) for i, entry in enumerate(value)]
    names = [entry["name"] for entry in mix]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise ConfigError(f"{key}[{i}] is named {name!r} like {key}[{names.index(name)}]: give each "
                              f"terrain of the mix its own name, e.g. name = \"{name}-2\"")
    return mix


def _mix_entry(key, entry: dict) -> dict:
    unknown = set(entry) - set(TERRAIN_KEYS) - set(MIX_KEYS)
    if unknown:
        raise ConfigError(f"unknown key '{key}.{sorted(unknown)[0]}'; a terrain of the mix takes "
                          f"{', '.join([*MIX_KEYS, *TERRAIN_KEYS])}")
    spec = {k: check(f"{key}.{k}", entry.get(k, default)) for k, (default, check) in TERRAIN_KEYS.items()}
    name = terrain_name(f"{key}.name", entry["name"]) if "name" in entry else default_terrain_name(spec)
    return {"name": name, "weight": positive(f"{key}.weight", entry.get("weight", 1.0)), **spec}


def weightings(key, value):
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{key} must be a list of [w_gf, w_rc] pairs, e.g. [[1.0, 0.0], [0.5, 0.5]]")
    cleaned = []
    for i, pair in enumerate(value):
        where = f"{key}[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise ConfigError(f"{where} must be a pair [w_gf, w_rc] of weights >= 0, got {pair!r}")
        w = [nonnegative(f"{where}[{j}]", v) for j, v in enumerate(pair)]
        if w[0] == w[1] == 0:
            raise ConfigError(f"{where} = {pair!r}: at least one weight must be > 0")
        cleaned.append(w)
    return cleaned


def optimizer_list(key, value):
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{key} must be a non-empty list of optimizer names")
    for name in value:
        choice(PAPER_ORDER)(key, name)
    return list(value)


def design_vector(key, value):
    if not isinstance(value, list) or len(value) != design.DIMENSION:
        raise ConfigError(f"{key} must be a list of {design.DIMENSION} numbers ({', '.join(design.NAMES)})")
    x = [any_number(f"{key}[{i}]", v) for i, v in enumerate(value)]
    if design.unphysical_reason(x):
        raise ConfigError(f"{key}: {design.unphysical_reason(x)}")
    return x


def maximum(key, value):
    """A limit >= 0; inf (the default) sets none."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value == math.inf:
        return math.inf
    return _number(key, value, 0)


def percent_range(key, value):
    """[lo, hi] with 0 <= lo < hi <= 100, or [] for none."""
    if value == []:
        return []
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{key} must be a range [lo, hi] in percent, or [] for none; got {value!r}")
    lo, hi = (_number(f"{key}[{i}]", v, 0, 100) for i, v in enumerate(value))
    if lo >= hi:
        raise ConfigError(f"{key} = {value!r}: lo must be below hi")
    return [lo, hi]


def parameter_bounds(defaults: dict):
    """A check of {parameter = [lo, hi], ...} (design units, lo < hi) given over defaults:
    a parameter given replaces its default bounds, the others keep theirs."""
    return lambda key, value: {**defaults, **_parameter_bounds(key, value)}


def _parameter_bounds(key, value):
    if not isinstance(value, dict):
        raise ConfigError(f"{key} must be a table of parameter = [lo, hi], e.g. {key}.k2 = [40.0, 150.0]")
    cleaned = {}
    for name, pair in value.items():
        where = f"{key}.{name}"
        if name not in design.NAMES:
            raise ConfigError(f"{where}: unknown parameter '{name}'; the parameters are {', '.join(design.NAMES)}")
        if not isinstance(pair, list) or len(pair) != 2:
            raise ConfigError(f"{where} must be a pair [lo, hi] in {design.PARAMETERS[design.NAMES.index(name)].unit}, "
                              f"got {pair!r}")
        lo, hi = (any_number(f"{where}[{i}]", v) for i, v in enumerate(pair))
        if lo >= hi:
            raise ConfigError(f"{where} = {pair!r}: lo must be below hi")
        cleaned[name] = [lo, hi]
    return cleaned


def _limits_schema(defaults: limits.Limits) -> dict[str, tuple[Any, Callable]]:
    """The keys of a [constraints] or [plausibility] section that set ride limits."""
    bounds = {name: [lo, hi] for name, lo, hi in defaults.bounds}
    return {"bounds": (bounds, parameter_bounds(bounds)),
            "sag_percent": (list(defaults.sag_percent), percent_range),
            **{f.name: (getattr(defaults, f.name), maximum)
               for f in dataclasses.fields(defaults) if f.name.startswith("max_")}}


def _limits_of(section: dict) -> limits.Limits:
    return limits.Limits(bounds=tuple((name, lo, hi) for name, (lo, hi) in section["bounds"].items()),
                         sag_percent=tuple(section["sag_percent"]),
                         **{k: v for k, v in section.items() if k.startswith("max_")})


# ---- The schema: section -> key -> (default, check) -------------------------------------

def _from_dataclass(instance, checks: dict[str, Callable]) -> dict[str, tuple[Any, Callable]]:
    return {f.name: (getattr(instance, f.name), checks.get(f.name, positive))
            for f in dataclasses.fields(instance)}


_solver, _terrain, _constraints = SolverSettings(), terrain.TerrainSpec(), design.Constraints()
TERRAIN_KEYS: dict[str, tuple[Any, Callable]] = {name: (getattr(_terrain, name), check) for name, check in (
    ("source", choice(tuple(terrain.SOURCES))), ("iso_class", iso_class), ("gd_n0", nonnegative),
    ("waviness", positive), ("profile_file", profile_file),
    ("slope_mean", any_number), ("slope_variance", nonnegative), ("wheel_diameter", positive),
    ("speed", positive), ("dt", positive), ("table_step", positive))}
SCHEMA: dict[str, dict[str, tuple[Any, Callable]]] = {
    "study": {
        "name": ("paper", text),
        "output_dir": ("results", text),
        "budget": (640, count(1)),
        "trials": (1, count(1)),
        "seed": (0, count(0)),
        "workers": (0, count(0)),          # 0: one per core
        "scheduler": ("", scheduler),
        "fmu": ("", text),
        "weightings": ([list(w) for w in PAPER_WEIGHTINGS], weightings),
        "optimizers": (list(PAPER_ORDER), optimizer_list),
        "start": (design.DEFAULT.tolist(), design_vector),
        "trace_seed": (1, count(0)),
        "sensitivity": (True, boolean),    # sweep each weighting's best when the study ends
        "holdout_seeds": (None, holdout_seeds),   # None: default_holdout (DERIVED_DEFAULTS); []: none
    },
    "evaluation": {
        "seeds": (list(range(1, 21)), seeds),
        "duration": (10.0, positive),
        "start_mode": ("equilibrium", choice(tuple(START_MODES))),
        "solver": (_solver.version, choice(SOLVER_VERSIONS)),
        "rtol": (None, fraction),          # None: the solver version's (DERIVED_DEFAULTS)
        "abs_tol": (_solver.abs_tol, positive),
        "max_steps": (_solver.max_steps, count(1)),
        "run_time_limit": (_solver.run_time_limit, positive),
        "speeds": ([], speed_list),
        "terrains": ([], terrain_list),
    },
    "model": _from_dataclass(ModelConstants(), {"g": nonnegative}),
    "terrain": TERRAIN_KEYS,
    "constraints": {"zeta_min": (_constraints.zeta_min, nonnegative),
                    "zeta_max": (_constraints.zeta_max, positive),
                    "penalty_weight": (_constraints.penalty_weight, nonnegative),
                    **_limits_schema(limits.Limits())},
    "plausibility": _limits_schema(limits.PLAUSIBLE),
}
ZETA_KEYS = ("zeta_min", "zeta_max", "penalty_weight")

def default_holdout(seeds) -> list[int]:
    """As many seeds as the study rides, right after the last of them: a range no run saw."""
    last = max(seeds)
    return list(range(last + 1, last + 1 + len(seeds)))


# Keys whose default depends on other keys: section -> key -> default of the resolved config.
DERIVED_DEFAULTS: dict[str, dict[str, Callable[[dict], Any]]] = {
    "study": {"holdout_seeds": lambda c: default_holdout(c["evaluation"]["seeds"])},
    "evaluation": {"rtol": lambda c: DEFAULT_RTOL[c["evaluation"]["solver"]]},
}
# What a study saved before a key existed had in effect (its config.toml lacks the key).
SAVED_BEFORE: dict[str, dict[str, Any]] = {
    "study": {"holdout_seeds": []},     # no study scored its bests on holdout seeds before
    "evaluation": {"solver": 1},        # every study before solver versions rode version 1
}


def _numbers(key, value):
    """A number, or a list (of lists) of numbers: a vector or matrix hyper-parameter."""
    if isinstance(value, list):
        return [_numbers(f"{key}[{i}]", v) for i, v in enumerate(value)]
    return value if isinstance(value, int) and not isinstance(value, bool) else any_number(key, value)


def _check_hyperparameter(key, value, default):
    """The TOML type check of one hyper-parameter; its range is the algorithm's to check."""
    if isinstance(value, str):                   # a named rule (ASA's t0 = "spread", GPS's order)
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        return value
    if isinstance(default, int) and not isinstance(value, list):
        return _number(key, value, integer=True)
    return _numbers(key, value)                  # a number, or one per coordinate (step, c, ...)


def _optimizers_section(c: dict, given: dict) -> dict:
    """[optimizers]: the preset, and per optimizer every hyper-parameter, the preset's values
    over the algorithm's defaults and the config's tables over both."""
    if not isinstance(given, dict):
        raise ConfigError("[optimizers] must be a table of [optimizers.<name>] tables")
    given = dict(given)
    preset = given.pop(PRESET_KEY, "paper")
    if preset not in PRESETS:
        raise ConfigError(f"optimizers.{PRESET_KEY} = {preset!r} is not a preset; choose one of "
                          f"{', '.join(PRESETS)} (--hyperparameters {' or '.join(PRESETS)})")
    unknown = set(given) - set(PAPER_ORDER)
    if unknown:
        raise ConfigError(f"unknown optimizer section [optimizers.{sorted(unknown)[0]}]; "
                          f"the optimizers are {', '.join(PAPER_ORDER)} (and the key {PRESET_KEY})")
    resolved = {PRESET_KEY: preset}
    space = search_space({**c, "optimizers": resolved})
    for name in PAPER_ORDER:
        defaults = default_hyperparameters(name)
        tables = given.get(name, {})
        if not isinstance(tables, dict):
            raise ConfigError(f"[optimizers.{name}] must be a table of hyper-parameters")
        try:
            check_hyperparameters(name, tables)
        except ValueError as error:
            raise ConfigError(f"[optimizers.{name}]: {error}") from None
        # Every default that TOML can hold (None means "derived", e.g. CMA's population).
        values = {**{k: v for k, v in defaults.items() if v is not None},
                  **preset_hyperparameters(preset, name, design.PAPER_STEP, space), **tables}
        resolved[name] = {k: _check_hyperparameter(f"optimizers.{name}.{k}", v, defaults[k])
                          for k, v in values.items()}
    return resolved


def _check_searches(c: dict) -> None:
    """Every optimizer of the study starts with its hyper-parameters (their ranges, lengths and
    named rules are the algorithms' own checks), so a bad value fails before anything runs."""
    for name in c["study"]["optimizers"]:
        spec = RunSpec(name, (1.0, 0.0), 0, 0, c["optimizers"][name])
        try:
            search_of({**c, "study": {**c["study"], "budget": 1}}, spec)
        except (ValueError, TypeError) as error:
            raise ConfigError(f"[optimizers.{name}]: {error}") from None


def resolve(given: dict) -> dict:
    """Defaults overlaid by given, every value checked."""
    unknown = set(given) - set(SCHEMA) - {"optimizers"}
    if unknown:
        raise ConfigError(f"unknown section [{sorted(unknown)[0]}]; the sections are "
                          f"{', '.join([*SCHEMA, 'optimizers'])}")
    resolved, derived = {}, []
    for section, keys in SCHEMA.items():
        values = given.get(section, {})
        if not isinstance(values, dict):
            raise ConfigError(f"[{section}] must be a table of settings")
        extra = set(values) - set(keys)
        if extra:
            raise ConfigError(f"unknown key '{section}.{sorted(extra)[0]}'; the keys of [{section}] "
                              f"are {', '.join(keys)}")
        resolved[section] = {}
        for key, (default, check) in keys.items():
            if key not in values and key in DERIVED_DEFAULTS.get(section, {}):
                resolved[section][key] = None         # derived below, once every section is read
                derived.append((section, key, check))
            else:
                resolved[section][key] = check(f"{section}.{key}", values.get(key, default))
    for section, key, check in derived:
        resolved[section][key] = check(f"{section}.{key}", DERIVED_DEFAULTS[section][key](resolved))
    resolved["terrain"] = _terrain_of_mix(resolved, given.get("terrain", {}))
    resolved["optimizers"] = _optimizers_section(resolved, given.get("optimizers", {}))
    _check_consistency(resolved)
    _check_searches(resolved)
    return resolved


def _terrain_of_mix(c: dict, given_terrain: dict) -> dict:
    """[terrain], which with a mix is its first terrain (the one traces ride): a key given in
    [terrain] must then say what the first terrain says."""
    mix = c["evaluation"]["terrains"]
    if not mix:
        return c["terrain"]
    first = {k: mix[0][k] for k in TERRAIN_KEYS}
    conflict = next((k for k in given_terrain if c["terrain"][k] != first[k]), None)
    if conflict:
        raise ConfigError(f"terrain.{conflict} = {c['terrain'][conflict]!r} conflicts with [evaluation] terrains: "
                          f"with a mix, each terrain gives its own keys and [terrain] is the first of them "
                          f"({conflict} = {first[conflict]!r}); remove [terrain]")
    if c["evaluation"]["speeds"]:
        raise ConfigError("evaluation.speeds and evaluation.terrains exclude each other: give each terrain of "
                          "the mix its own speed (e.g. {source = \"paper\", speed = 3.0}), or drop one of them")
    return first


def _check_consistency(c: dict):
    if c["constraints"]["zeta_min"] >= c["constraints"]["zeta_max"]:
        raise ConfigError("constraints.zeta_min must be below constraints.zeta_max")
    try:
        _ = settings_of(c).terrain.decimation     # builds (and so checks) the evaluation settings
    except ValueError as error:
        raise ConfigError(str(error)) from None


def resolve_saved(given: dict) -> dict:
    """resolve() of a study's saved config: a key added since the study was saved takes the
    value the study had in effect (SAVED_BEFORE), not the new default."""
    given = {section: dict(values) if isinstance(values, dict) else values for section, values in given.items()}
    for section, keys in SAVED_BEFORE.items():
        values = given.setdefault(section, {})
        if isinstance(values, dict):
            for key, value in keys.items():
                values.setdefault(key, value)
    return resolve(given)


def load_saved(path: str | Path) -> dict:
    """The resolved config of a study's config.toml (study/folder.py reads every study so)."""
    return load(path, saved=True)


def load(path: str | Path | None, overrides: dict | None = None, saved: bool = False) -> dict:
    """The resolved config of a TOML file (None: the paper's study), with overrides on top;
    saved: the file is a study's own config.toml (resolve_saved)."""
    given = {}
    if path is not None:
        try:
            with open(path, "rb") as f:
                given = tomllib.load(f)
        except FileNotFoundError:
            raise ConfigError(f"config file '{path}' does not exist") from None
        except OSError as error:
            raise ConfigError(f"cannot read config file '{path}': {error.strerror}; "
                              "give a readable TOML file") from None
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"config file '{path}' is not valid TOML: {error}") from None
    for dotted, value in (overrides or {}).items():
        section, key = dotted.split(".")
        given.setdefault(section, {})[key] = value
    if saved:
        return resolve_saved(given)
    resolved = resolve(given)
    _check_rules_of_new_studies(resolved)
    return resolved


def _check_rules_of_new_studies(c: dict) -> None:
    """Rules made after studies were saved with values they refuse: a new config keeps them,
    a saved study (load_saved) opens as it ran."""
    _check_weightings_sum_to_one(c["study"]["weightings"])
    _check_holdout_is_held_out(c)
    for section in ("constraints", "plausibility"):
        for name, (lo, hi) in c[section]["bounds"].items():
            _check_sign(f"{section}.bounds.{name}", name, lo, hi)


def _check_holdout_is_held_out(c: dict) -> None:
    """No holdout seed is a seed the study rides. (A saved study's seeds cannot change: its
    resume refuses an edited config, naming the change.)"""
    ridden = set(c["study"]["holdout_seeds"]) & set(c["evaluation"]["seeds"])
    if ridden:
        raise ConfigError(f"study.holdout_seeds {format_seed_list(sorted(ridden))} are seeds the study rides "
                          f"(evaluation.seeds): holdout seeds must be seeds no run sees; leave the key out for "
                          f"{format_seed_list(default_holdout(c['evaluation']['seeds']))}, or [] for none")


def _check_sign(where: str, name: str, lo: float, hi: float) -> None:
    """Bounds lie on the side of zero the parameter's sign constraint allows (design.PARAMETERS)."""
    sign = design.PARAMETERS[design.NAMES.index(name)].sign
    pair = f"[{lo:g}, {hi:g}]"
    if sign > 0 and lo <= 0:
        raise ConfigError(f"{where} = {pair}: {name} must be > 0 (a design with {name} <= 0 is unphysical), "
                          f"so lo must be > 0")
    if sign < 0 and hi >= 0:
        raise ConfigError(f"{where} = {pair}: {name} must be < 0 (a design with {name} >= 0 is unphysical), "
                          f"so hi must be < 0")


def _check_weightings_sum_to_one(pairs) -> None:
    """A new study's weightings are shares: w_gf + w_rc = 1, so that a score of one weighting is
    on the scale of GF and RC and its label says what it weighs."""
    for i, (w_gf, w_rc) in enumerate(pairs):
        if not math.isclose(w_gf + w_rc, 1.0, rel_tol=0.0, abs_tol=1e-12):
            total = w_gf + w_rc
            raise ConfigError(f"study.weightings[{i}] = [{w_gf:g}, {w_rc:g}] sums to {total:g}; the weights "
                              f"of a weighting are shares and sum to 1: write [{w_gf / total:g}, {w_rc / total:g}]")


def settings_of(c: dict) -> EvaluationSettings:
    """The evaluation settings a resolved config describes."""
    e = c["evaluation"]
    return EvaluationSettings(
        seeds=tuple(e["seeds"]), speeds=tuple(e["speeds"]), duration=e["duration"], start_mode=e["start_mode"],
        model=ModelConstants(**c["model"]),
        solver=SolverSettings(version=e["solver"], rtol=e["rtol"], abs_tol=e["abs_tol"], max_steps=e["max_steps"],
                              run_time_limit=e["run_time_limit"]),
        terrain=terrain.TerrainSpec(**c["terrain"], duration=e["duration"]),
        constraints=design.Constraints(**{k: c["constraints"][k] for k in ZETA_KEYS}),
        constraint_limits=_limits_of(c["constraints"]), plausibility=_limits_of(c["plausibility"]),
        terrains=tuple(MixedTerrain(t["name"], terrain.TerrainSpec(**{k: t[k] for k in TERRAIN_KEYS},
                                                                   duration=e["duration"]), t["weight"])
                       for t in e["terrains"]))


def problem_of(c: dict) -> TuningProblem:
    """The study's problem, as its resolved config poses it: built once, used by every command."""
    s = c["study"]
    return TuningProblem(settings=settings_of(c), weightings=tuple(tuple(w) for w in s["weightings"]),
                         start=tuple(s["start"]), space=search_space(c), trace_seed=s["trace_seed"],
                         holdout_seeds=tuple(s["holdout_seeds"]))


# ---- Saving ----------------------------------------------------------------------------

def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return str(value)


def _toml_line(key: str, value) -> str:
    """key = value; a list of tables (a terrain mix) one table a line."""
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        return f"{key} = [\n" + "".join(f"    {_toml_value(v)},\n" for v in value) + "]"
    return f"{key} = {_toml_value(value)}"


def to_toml(c: dict) -> str:
    lines = ["# The resolved study configuration: every setting, defaults included."]
    for section, values in c.items():
        if section == "optimizers":
            lines += ["\n[optimizers]", f"{PRESET_KEY} = {_toml_value(values[PRESET_KEY])}"]
            for name, hyper in values.items():
                if name != PRESET_KEY:
                    lines.append(f"\n[optimizers.{name}]")
                    lines += [f"{k} = {_toml_value(v)}" for k, v in hyper.items()]
        else:
            lines.append(f"\n[{section}]")
            lines += [_toml_line(k, v) for k, v in values.items()]
    return "\n".join(lines) + "\n"


def save(c: dict, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(to_toml(c))
    return path


# ---- Fingerprint: what a resumed study must keep ---------------------------------------------

# Keys that say where and how a study runs, not what it computes: a resumed study may change them.
RUN_ONLY_KEYS = frozenset({"study.name", "study.output_dir", "study.workers", "study.scheduler",
                           "study.fmu", "study.trace_seed", "study.sensitivity", "study.holdout_seeds",
                           "evaluation.run_time_limit"})


def flatten(c: dict, prefix: str = "") -> dict[str, Any]:
    """{'study.budget': 640, 'optimizers.gps.step': [...], ...}"""
    flat = {}
    for key, value in c.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def result_settings(c: dict) -> dict[str, Any]:
    """The settings that decide a study's rows."""
    return {k: v for k, v in flatten(c).items() if k not in RUN_ONLY_KEYS}


def fingerprint(c: dict) -> str:
    """Changes with every setting that can change a row of the study."""
    return hashlib.sha256(json.dumps(result_settings(c), sort_keys=True).encode()).hexdigest()[:16]


def differences(old: dict, new: dict) -> list[str]:
    """'key old -> new' for every result setting that differs (JSON and TOML lists compare equal)."""
    before, after = result_settings(old), result_settings(new)

    def shown(values, key):
        return _toml_value(values[key]) if key in values else "(absent)"

    return [f"{key} {shown(before, key)} -> {shown(after, key)}" for key in sorted(set(before) | set(after))
            if key not in before or key not in after or json.dumps(before[key]) != json.dumps(after[key])]
