"""The algorithms by name, and their hyper-parameters read from the signatures."""

from __future__ import annotations

import inspect
from typing import Callable

from .asa import asa
from .ccd import ccd
from .cma import cma
from .firefly import firefly
from .gps import gps
from .nms import nms
from .pso import pso

#: Name -> generator function ``algo(x0, rng, **hyper)``.
ALGORITHMS: dict[str, Callable] = {
    "ccd": ccd,
    "gps": gps,
    "nms": nms,
    "asa": asa,
    "cma": cma,
    "pso": pso,
    "firefly": firefly,
}


def resolve(algorithm) -> tuple[str, Callable]:
    """(name, generator function) for a registered name or a generator function."""
    if isinstance(algorithm, str):
        if algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {algorithm!r}; known: {', '.join(ALGORITHMS)}")
        return algorithm, ALGORITHMS[algorithm]
    if callable(algorithm):
        return getattr(algorithm, "__name__", repr(algorithm)), algorithm
    raise TypeError(f"algorithm must be a name or a generator function, got {algorithm!r}")


def _defaults(fn: Callable) -> dict:
    return {
        name: p.default
        for name, p in inspect.signature(fn).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }


def default_hyperparameters(name) -> dict:
    """The keyword hyper-parameters of an algorithm and their defaults (the paper's values)."""
    return _defaults(resolve(name)[1])


def check_hyperparameters(name, hyper: dict) -> dict:
    """Raise ValueError naming any unknown key; return the defaults updated with ``hyper``."""
    label, fn = resolve(name)
    allowed = _defaults(fn)
    unknown = [key for key in hyper if key not in allowed]
    if unknown:
        raise ValueError(
            f"unknown hyper-parameter{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(k) for k in unknown)} for {label!r}; allowed: {', '.join(allowed) or '(none)'}"
        )
    return {**allowed, **hyper}
