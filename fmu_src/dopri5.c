#include <float.h>
#include <math.h>

#include "dopri5.h"

/* Dormand-Prince 5(4) tableau. */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561, A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247, A64 = 49.0 / 176,
                    A65 = -5103.0 / 18656;
/* Fifth-order weights (also the last stage row, which makes the method FSAL). */
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784,
                    B6 = 11.0 / 84;
/* Fifth minus fourth order weights: the embedded error estimate. */
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920, E5 = -17253.0 / 339200,
                    E6 = 22.0 / 525, E7 = -1.0 / 40;

/* Hairer's continuous extension of order 4 (Hairer, Norsett & Wanner, II.6). */
static const double D1 = -12715105075.0 / 11282082432.0, D3 = 87487479700.0 / 32700410799.0,
                    D4 = -10690763975.0 / 1880347072.0, D5 = 701980252875.0 / 199316789632.0,
                    D6 = -1453857185.0 / 822651844.0, D7 = 69997945.0 / 29380423.0;

/* Step-size control (Hairer's dopri5 constants). */
const Dopri5Control DOPRI5_HAIRER_CONTROL = {
    .safety = 0.9, .factor_min = 0.2, .factor_max = 10.0,
    .alpha = 0.2 - 0.04 * 0.75, .beta = 0.04, .reject_exponent = 0.2};

void dopri5_init(Dopri5 *s, int n, int n_controlled, double t0, const double *y0)
{
    s->n = n;
    s->n_controlled = n_controlled;
    s->t = t0;
    for (int i = 0; i < n; i++) s->y[i] = y0[i];
    s->h = 0.0;
    s->f0_valid = 0;
    s->previous_error = 1e-4;
    s->n_accepted = s->n_rejected = 0;
}

void dopri5_invalidate(Dopri5 *s)
{
    s->f0_valid = 0;
}

static double scaled_rms(const Dopri5 *s, const Dopri5Settings *c, const double *v,
                         const double *y_a, const double *y_b)
{
    double sum = 0.0;
    for (int i = 0; i < s->n_controlled; i++) {
        const double scale = c->atol + c->rtol * fmax(fabs(y_a[i]), fabs(y_b[i]));
        const double r = v[i] / scale;
        sum += r * r;
    }
    return sqrt(sum / s->n_controlled);
}

/* Starting step (Hairer, Norsett & Wanner, II.4): an Euler probe of the curvature. */
static double initial_step(const Dopri5 *s, const Dopri5Settings *c, Dopri5Rhs rhs, void *ctx,
                           double span)
{
    double y1[DOPRI5_MAX_DIM], f1[DOPRI5_MAX_DIM], df[DOPRI5_MAX_DIM];
    const double d0 = scaled_rms(s, c, s->y, s->y, s->y);
    const double d1 = scaled_rms(s, c, s->f0, s->y, s->y);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = fmin(h0, span);
    for (int i = 0; i < s->n; i++) y1[i] = s->y[i] + h0 * s->f0[i];
    rhs(ctx, s->t + h0, y1, f1);
    for (int i = 0; i < s->n; i++) df[i] = (f1[i] - s->f0[i]) / h0;
    const double d2 = scaled_rms(s, c, df, s->y, s->y);
    const double dmax = fmax(d1, d2);
    const double h1 = dmax <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / dmax, 1.0 / 5.0);
    const double h = fmin(100.0 * h0, h1);
    return isfinite(h) && h > 0.0 ? fmin(h, span) : fmin(1e-6, span);
}

/* The stages of a trial step that the continuous extension needs (k1 is f0, k7 f_new). */
typedef struct {
    double k3[DOPRI5_MAX_DIM], k4[DOPRI5_MAX_DIM], k5[DOPRI5_MAX_DIM], k6[DOPRI5_MAX_DIM];
} Stages;

/* One trial step of size h from (t, y); returns the scaled error (inf if non-finite). */
static double trial_step(const Dopri5 *s, const Dopri5Settings *c, Dopri5Rhs rhs, void *ctx,
                         double h, double *y_new, double *f_new, Stages *stages)
{
    const int n = s->n;
    const double *y = s->y, *k1 = s->f0;
    double k2[DOPRI5_MAX_DIM], stage[DOPRI5_MAX_DIM], error[DOPRI5_MAX_DIM];
    double *k3 = stages->k3, *k4 = stages->k4, *k5 = stages->k5, *k6 = stages->k6;
    const double t = s->t;

    for (int i = 0; i < n; i++) stage[i] = y[i] + h * A21 * k1[i];
    rhs(ctx, t + C2 * h, stage, k2);
    for (int i = 0; i < n; i++) stage[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
    rhs(ctx, t + C3 * h, stage, k3);
    for (int i = 0; i < n; i++) stage[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    rhs(ctx, t + C4 * h, stage, k4);
    for (int i = 0; i < n; i++)
        stage[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    rhs(ctx, t + C5 * h, stage, k5);
    for (int i = 0; i < n; i++)
        stage[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    rhs(ctx, t + h, stage, k6);
    for (int i = 0; i < n; i++)
        y_new[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
    rhs(ctx, t + h, y_new, f_new);
    for (int i = 0; i < n; i++) {
        if (!isfinite(y_new[i]) || !isfinite(f_new[i])) return INFINITY;
        error[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * f_new[i]);
    }
    const double err = c->error_norm ? c->error_norm(c->hook_context, t, h, error, y, y_new)
                                     : scaled_rms(s, c, error, y, y_new);
    return isfinite(err) ? err : INFINITY;
}

/* The accepted step from (s->t, s->y) with its continuous extension, for the dense hook. */
static void dense_step(const Dopri5 *s, double h, const double *y_new, const double *f_new,
                       const Stages *k, Dopri5Step *step)
{
    step->n = s->n;
    step->t = s->t;
    step->h = h;
    step->y_start = s->y;
    step->y_end = y_new;
    step->f_start = s->f0;
    step->f_end = f_new;
    for (int i = 0; i < s->n; i++) {
        const double rise = y_new[i] - s->y[i], spline = h * s->f0[i] - rise;
        step->r[0][i] = s->y[i];
        step->r[1][i] = rise;
        step->r[2][i] = spline;
        step->r[3][i] = rise - h * f_new[i] - spline;
        step->r[4][i] = h * (D1 * s->f0[i] + D3 * k->k3[i] + D4 * k->k4[i] + D5 * k->k5[i]
                             + D6 * k->k6[i] + D7 * f_new[i]);
    }
}

double dopri5_step_value(const Dopri5Step *step, int i, double theta)
{
    const double rest = 1.0 - theta;
    return step->r[0][i] + theta * (step->r[1][i] + rest * (step->r[2][i]
         + theta * (step->r[3][i] + rest * step->r[4][i])));
}

void dopri5_step_polynomial(const Dopri5Step *step, int i, double c[5])
{
    const double r0 = step->r[0][i], r1 = step->r[1][i], r2 = step->r[2][i], r3 = step->r[3][i],
                 r4 = step->r[4][i];
    /* r0 + r1 t + r2 (t - t^2) + r3 (t^2 - t^3) + r4 (t^2 - 2 t^3 + t^4) */
    c[0] = r0;
    c[1] = r1 + r2;
    c[2] = r3 + r4 - r2;
    c[3] = -r3 - 2.0 * r4;
    c[4] = r4;
}

Dopri5Status dopri5_advance(Dopri5 *s, const Dopri5Settings *c, Dopri5Rhs rhs, void *ctx,
                            double t_end)
{
    const Dopri5Control *control = c->control ? c->control : &DOPRI5_HAIRER_CONTROL;
    if (!s->f0_valid) {
        rhs(ctx, s->t, s->y, s->f0);
        s->f0_valid = 1;
    }
    if (t_end <= s->t) return DOPRI5_OK;
    if (s->h <= 0.0) s->h = initial_step(s, c, rhs, ctx, t_end - s->t);

    long steps = 0;
    int last_rejected = 0;
    while (s->t < t_end) {
        const double floor = 64.0 * DBL_EPSILON * fmax(fabs(s->t), 1.0);
        /* A step carried over from a span shorter than the floor (a tiny doStep) is no sign
         * of trouble: start this call at the floor. */
        if (steps == 0 && s->h < floor) s->h = floor;
        /* Never step past t_end; land on it exactly when the rest is (nearly) one step. */
        const int reaches_end = s->t + s->h * (1.0 + 1e-9) >= t_end;
        /* The floor stops steps that shrank short of the remaining span, not a tiny span. */
        if (s->h < floor && !reaches_end) return DOPRI5_STEP_TOO_SMALL;
        if (steps++ >= c->max_steps) return DOPRI5_TOO_MANY_STEPS;

        const double h = reaches_end ? t_end - s->t : s->h;

        double y_new[DOPRI5_MAX_DIM], f_new[DOPRI5_MAX_DIM];
        Stages stages;
        const double err = trial_step(s, c, rhs, ctx, h, y_new, f_new, &stages);

        if (err <= 1.0) {
            /* PI controller: grow gently, and not at all right after a rejection. */
            double factor = control->safety * pow(fmax(err, 1e-10), -control->alpha)
                          * pow(s->previous_error, control->beta);
            factor = fmin(control->factor_max, fmax(control->factor_min, factor));
            if (last_rejected) factor = fmin(factor, 1.0);
            if (c->on_step) {
                Dopri5Step step;
                dense_step(s, h, y_new, f_new, &stages, &step);
                c->on_step(c->hook_context, &step);
            }
            s->t = reaches_end ? t_end : s->t + h;
            for (int i = 0; i < s->n; i++) {
                s->y[i] = y_new[i];
                s->f0[i] = f_new[i];
            }
            s->previous_error = fmax(err, 1e-4);
            s->n_accepted++;
            /* A step shortened to land on t_end says little about the next one's size. */
            s->h = reaches_end ? fmax(s->h, h * factor) : h * factor;
            last_rejected = 0;
            if (c->on_accepted) c->on_accepted(c->hook_context, s->t, s->y);
        } else {
            /* Shrink by the error estimate; a non-finite trial shrinks by the largest factor. */
            const double factor = isfinite(err)
                ? fmax(control->factor_min, control->safety * pow(err, -control->reject_exponent))
                : control->factor_min;
            s->h = h * factor;
            s->n_rejected++;
            last_rejected = 1;
        }
    }
    return DOPRI5_OK;
}

const char *dopri5_status_message(Dopri5Status status)
{
    switch (status) {
    case DOPRI5_OK: return "ok";
    case DOPRI5_STEP_TOO_SMALL: return "step size fell below the floor (stiff or singular dynamics)";
    case DOPRI5_TOO_MANY_STEPS: return "max_steps integrator steps taken before the communication point";
    }
    return "unknown integrator status";
}
