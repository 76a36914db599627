"""An independent implementation of the quarter-bike equations (design brief section 2)
in numpy/scipy, for verifying the FMU. It shares no code with the C model."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


@dataclass
class Params:
    k1: float = 6000.0
    k2: float = 20000.0
    b_RH: float = 1000.0
    b_RL: float = 1000.0
    b_CL: float = 1000.0
    b_CH: float = 1000.0
    v_cross_R: float = 2.0
    v_cross_C: float = -2.0
    m1: float = 50.0
    m2: float = 5.0
    g: float = 9.81
    travel: float = 0.2
    tire_thickness: float = 0.0635
    spring_length: float = 0.5
    ramp_rate: float = 10.0
    contact_steepness: float = 100.0
    damping_steepness: float = 100.0


def k1_mod(p: Params, x1):
    r = p.ramp_rate
    return p.k1 * (np.exp(-r * (x1 + 1)) + np.exp(r * x1) + 1)


def k2_mod(p: Params, x2):
    return p.k2 * (0.5 * (np.tanh(p.contact_steepness * (1 - x2)) + 1) + np.exp(-p.ramp_rate * x2))


def damping(p: Params, vn):
    q = p.damping_steepness
    return ((p.b_CL - p.b_CH) / 2 * (np.tanh(q * (vn - p.v_cross_C)) + 1)
            + (p.b_RL - p.b_CL) / 2 * (np.tanh(q * vn) + 1)
            + (p.b_RH - p.b_RL) / 2 * (np.tanh(q * (vn - p.v_cross_R)) + 1)
            + p.b_CH)


def accelerations(p: Params, y1, v1, y2, v2, yg):
    d1 = (y1 - y2) - p.spring_length
    x1 = d1 / p.travel
    d2 = (y2 - yg) - p.tire_thickness
    x2 = (y2 - yg) / p.tire_thickness
    vn = v1 - v2
    b1 = damping(p, vn)
    a1 = -p.g - b1 / p.m1 * vn - k1_mod(p, x1) / p.m1 * d1
    a2 = -p.g + b1 / p.m2 * vn + k1_mod(p, x1) / p.m2 * d1 - k2_mod(p, x2) / p.m2 * d2
    return a1, a2, np.maximum(0.0, x2 - 1)


def equilibrium(p: Params, yg0: float, ygdot0: float) -> np.ndarray:
    """Static equilibrium by root finding on the two spring balances."""
    x1 = brentq(lambda x: k1_mod(p, x) * x * p.travel + p.m1 * p.g, -1.5, 0.0, xtol=1e-15)
    x2 = brentq(lambda x: k2_mod(p, x) * (x - 1) * p.tire_thickness + (p.m1 + p.m2) * p.g,
                -0.5, 1.0, xtol=1e-15)
    y2 = yg0 + x2 * p.tire_thickness
    y1 = y2 + p.spring_length + x1 * p.travel
    return np.array([y1, ygdot0, y2, ygdot0])


def simulate(p: Params, table_time, table_height, t_end, sample_times, rtol=1e-10, atol=1e-12):
    """Trajectories at sample_times and the two objective integrals at t_end."""
    table_time = np.asarray(table_time)
    table_height = np.asarray(table_height)
    slope0 = (table_height[1] - table_height[0]) / (table_time[1] - table_time[0])
    y0 = np.concatenate((equilibrium(p, table_height[0], slope0), [0.0, 0.0]))

    def rhs(t, y):
        yg = np.interp(t, table_time, table_height)
        a1, a2, gap = accelerations(p, y[0], y[1], y[2], y[3], yg)
        return [y[1], a1, y[3], a2, gap, a1 * a1]

    # The table's breakpoints are kinks in the input: integrate segment by segment.
    sample_times = np.asarray(sample_times, dtype=float)
    breaks = table_time[(table_time > 0) & (table_time < t_end)]
    edges = np.concatenate(([0.0], breaks, [t_end]))
    samples = np.empty((sample_times.size, y0.size))
    state = y0
    for start, stop in zip(edges[:-1], edges[1:]):
        inside = np.flatnonzero((sample_times > start) & (sample_times <= stop))
        t_eval = np.union1d(sample_times[inside], [stop])
        sol = solve_ivp(rhs, (start, stop), state, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
        assert sol.success, sol.message
        samples[inside] = sol.y[:, np.searchsorted(t_eval, sample_times[inside])].T
        state = sol.y[:, -1]
    samples[sample_times == 0.0] = y0
    return samples, state[4], state[5]
