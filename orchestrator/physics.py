"""Python mirrors of the C model's force laws (fmu_src/model.c), for figures and checks.

The FMU is the model; these exist only to draw a curve beside a trace or to read a design
back out of one. tests/test_physics_mirror.py ties each to the FMU's own outputs.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .problem import ModelConstants


def damping_curve(params: Mapping[str, float], vn):
    """Damping coefficient b1 [N.s/m] at net suspension rate ``vn`` [m/s].

    The paper's Eq. 3a with its bracket typo resolved: three smoothed steps, one at each
    crossover rate, so that b1 tends to b_CH for vn < v_cross_C, b_CL for
    v_cross_C < vn < 0, b_RL for 0 < vn < v_cross_R and b_RH for vn > v_cross_R.
    ``params`` may give ``damping_steepness`` [s/m] (default 100).
    """
    q = float(params.get("damping_steepness", ModelConstants.damping_steepness))
    b_rh, b_rl = float(params["b_RH"]), float(params["b_RL"])
    b_cl, b_ch = float(params["b_CL"]), float(params["b_CH"])
    vc_r, vc_c = float(params["v_cross_R"]), float(params["v_cross_C"])
    v = np.asarray(vn, dtype=float)

    def step(centre):                      # 0 well below centre, 1 well above
        return 0.5 * (np.tanh(q * (v - centre)) + 1.0)

    b = b_ch + (b_cl - b_ch) * step(vc_c) + (b_rl - b_cl) * step(0.0) + (b_rh - b_rl) * step(vc_r)
    return float(b) if b.ndim == 0 else b


def spring_multiplier(x1, ramp_rate: float = ModelConstants.ramp_rate):
    """k1_mod / k1 at normalized travel x1: the progressive ends of the stroke (paper Eq. 2b)."""
    x1 = np.asarray(x1, dtype=float)
    return np.exp(-ramp_rate * (x1 + 1.0)) + np.exp(ramp_rate * x1) + 1.0


def implied_k1(trace: pd.DataFrame, ramp_rate: float = ModelConstants.ramp_rate) -> float:
    """The spring rate k1 [N/m] a trace was ridden with, read from its k1_mod and x1."""
    ratio = trace["k1_mod"].to_numpy(dtype=float) / spring_multiplier(trace["x1"], ramp_rate)
    ratio = ratio[np.isfinite(ratio)]
    return float(np.median(ratio)) if ratio.size else math.nan


def k1_for_sag(sag_percent: float, model: ModelConstants = ModelConstants()) -> float:
    """The spring rate k1 [N/m] that sets the frame at sag_percent of travel at rest.

    At static equilibrium the frame's own balance (a1 = 0 at rest) is k1_mod * d1 = -m1 * g,
    whatever the tire does; with d1 = x1 * travel and sag = -x1 that is
    k1 = m1 g / (travel * sag * spring_multiplier(-sag))."""
    sag = sag_percent / 100.0
    return model.m1 * model.g / (model.travel * sag * float(spring_multiplier(-sag, model.ramp_rate)))


def sag_for_k1(k1: float, model: ModelConstants = ModelConstants()) -> float:
    """The static sag, % of travel, that spring rate k1 [N/m] gives: k1_for_sag's inverse
    (sag * spring_multiplier(-sag) rises with sag for the model's ramp, so the root is unique)."""
    from scipy.optimize import brentq
    if model.m1 * model.g == 0:
        return 0.0
    return brentq(lambda sag: k1_for_sag(sag, model) - k1, 1e-6, 200.0, xtol=1e-12, rtol=1e-14)
