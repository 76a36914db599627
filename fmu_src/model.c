#include <math.h>
#include <stddef.h>

#include "model.h"

/* Suspension spring multiplier: stiffens exponentially at both travel limits. */
static double spring_rate(const Parameters *p, double x1)
{
    return p->k1 * (exp(-p->ramp_rate * (x1 + 1.0)) + exp(p->ramp_rate * x1) + 1.0);
}

/* Tire spring multiplier: vanishes on lift-off (x2 > 1), stiffens on bottoming (x2 -> 0).
 * The small exp(-r*x2) term persists while airborne, as in the paper. */
static double tire_rate(const Parameters *p, double x2)
{
    return p->k2 * (0.5 * (tanh(p->contact_steepness * (1.0 - x2)) + 1.0)
                    + exp(-p->ramp_rate * x2));
}

/* Damping coefficient: b_CH, b_CL, b_RL, b_RH in the four rate regimes, joined by tanh steps. */
static double damping(const Parameters *p, double v_net)
{
    const double q = p->damping_steepness;
    return 0.5 * (p->b_CL - p->b_CH) * (tanh(q * (v_net - p->v_cross_C)) + 1.0)
         + 0.5 * (p->b_RL - p->b_CL) * (tanh(q * v_net) + 1.0)
         + 0.5 * (p->b_RH - p->b_RL) * (tanh(q * (v_net - p->v_cross_R)) + 1.0)
         + p->b_CH;
}

/* Suspension spring length beyond its free length (m, < 0 compressed). */
static double spring_extension(const Parameters *p, const double s[MECHANICAL_STATES])
{
    return (s[STATE_Y1] - s[STATE_Y2]) - p->spring_length;
}

/* Wheel height above the ground (m): the tire's loaded thickness while it touches. */
static double tire_height(const double s[MECHANICAL_STATES], double yg)
{
    return s[STATE_Y2] - yg;
}

void model_displacements(const Parameters *p, const double s[MECHANICAL_STATES], double yg,
                         double *x1, double *x2)
{
    *x1 = spring_extension(p, s) / p->travel;
    *x2 = tire_height(s, yg) / p->tire_thickness;
}

void model_displacement_rates(const Parameters *p, const double s[MECHANICAL_STATES], double ygdot,
                              double *x1_rate, double *x2_rate)
{
    *x1_rate = (s[STATE_V1] - s[STATE_V2]) / p->travel;
    *x2_rate = (s[STATE_V2] - ygdot) / p->tire_thickness;
}

void model_quantities(const Parameters *p, const double s[MECHANICAL_STATES],
                      double yg, Outputs *out)
{
    const double d1 = spring_extension(p, s);
    const double d2 = tire_height(s, yg) - p->tire_thickness;
    const double v_net = s[STATE_V1] - s[STATE_V2];

    out->yg = yg;
    model_displacements(p, s, yg, &out->x1, &out->x2);
    out->v_net = v_net;
    out->k1_mod = spring_rate(p, out->x1);
    out->k2_mod = tire_rate(p, out->x2);
    out->b1 = damping(p, v_net);
    out->gap = out->x2 > 1.0 ? out->x2 - 1.0 : 0.0;

    const double suspension_force = out->b1 * v_net + out->k1_mod * d1;  /* pushes the bodies apart when < 0 */
    out->a1 = -p->g - suspension_force / p->m1;
    out->a2 = -p->g + suspension_force / p->m2 - out->k2_mod * d2 / p->m2;
}

/* Solve f(x) = target for x in [lo, hi] where f is increasing and f(lo) < target < f(hi):
 * bisection, which cannot diverge, to full double precision. */
typedef double (*Balance)(const Parameters *p, double x);

static double solve_increasing(const Parameters *p, Balance f, double target, double lo, double hi)
{
    for (int i = 0; i < 200 && hi - lo > 1e-15 * (fabs(lo) + fabs(hi)); i++) {
        const double mid = 0.5 * (lo + hi);
        if (f(p, mid) < target) lo = mid; else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* Spring force k1_mod(x1) * d1 as a function of x1 (increasing for x1 < 0). */
static double spring_force(const Parameters *p, double x1)
{
    return spring_rate(p, x1) * x1 * p->travel;
}

/* Tire force k2_mod(x2) * d2 as a function of x2 (increasing for x2 < 1). */
static double tire_force(const Parameters *p, double x2)
{
    return tire_rate(p, x2) * (x2 - 1.0) * p->tire_thickness;
}

/* Extend lo downwards until f(lo) < target; NaN when the force cannot be reached. */
static double bracket_below(const Parameters *p, Balance f, double target, double lo)
{
    for (int i = 0; i < 60; i++, lo = 2.0 * lo - 1.0) {
        const double value = f(p, lo);
        if (!isfinite(value)) return NAN;
        if (value < target) return lo;
    }
    return NAN;
}

const char *model_initial_state(const Parameters *p, double yg, double ygdot,
                                double s[MECHANICAL_STATES])
{
    double x1 = 0.0, x2 = 1.0, velocity = 0.0;
    if (p->start_mode == 0) {
        /* Frame at rest on the spring: k1_mod*d1 = -m1*g; wheel: k2_mod*d2 = -(m1+m2)*g. */
        const double frame_load = -p->m1 * p->g, total_load = -(p->m1 + p->m2) * p->g;
        const double x1_lo = bracket_below(p, spring_force, frame_load, -1.0);
        const double x2_lo = bracket_below(p, tire_force, total_load, 0.0);
        if (isnan(x1_lo)) return "no static equilibrium of the suspension spring under the frame's weight";
        if (isnan(x2_lo)) return "no static equilibrium of the tire under the bike's weight";
        x1 = frame_load < 0.0 ? solve_increasing(p, spring_force, frame_load, x1_lo, 0.0) : 0.0;
        x2 = total_load < 0.0 ? solve_increasing(p, tire_force, total_load, x2_lo, 1.0) : 1.0;
        velocity = ygdot;
    }
    s[STATE_Y2] = yg + x2 * p->tire_thickness;
    s[STATE_Y1] = s[STATE_Y2] + p->spring_length + x1 * p->travel;
    s[STATE_V1] = velocity;
    s[STATE_V2] = velocity;
    return NULL;
}
