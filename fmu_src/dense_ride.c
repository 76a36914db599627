#include <math.h>

#include "dense_ride.h"

/* The floor of the extension's error scale: the extension is measured against itself down
 * to about the rounding of positions of a few metres. */
static const double EXTENSION_ATOL = 1e-14;   /* m */

/* Version 2's step-size control: Gustafsson's PI controller for a method of order 5
 * (alpha = 0.7/5, beta = 0.4/5). Its error target sits further below 1 than Hairer's, which
 * suits the ride: the terrain's curvature is rough at every scale, so the error estimate
 * jumps from step to step, and fewer rejected steps more than pay for the shorter ones. */
static const Dopri5Control CONTROL = {
    .safety = 0.9, .factor_min = 0.2, .factor_max = 10.0,
    .alpha = 0.7 / 5.0, .beta = 0.4 / 5.0, .reject_exponent = 0.2};

static double extension(const Parameters *p, const double *y)
{
    return (y[STATE_Y1] - y[STATE_Y2]) - p->spring_length;
}

static double scaled(double error, double atol, double rtol, double magnitude_a, double magnitude_b)
{
    const double r = error / (atol + rtol * greater(fabs(magnitude_a), fabs(magnitude_b)));
    return r * r;
}

/* The RMS of the scaled errors of the suspension's extension (against itself, so that it
 * is as accurate near full extension, x1 = 0, as anywhere), the wheel's height above the
 * ground, and the two velocities. */
static double error_norm(void *context, double t, double h, const double *error,
                         const double *y_start, const double *y_end)
{
    Simulation *sim = context;
    const double rtol = sim->rtol, atol = sim->p.abs_tol;
    /* The integrator's last evaluation was at t + h, which left the ground there. */
    const double ground = sim->rhs_time == t + h ? sim->rhs_ground : simulation_ground(sim, t + h, NULL);
    const double sum = scaled(error[STATE_Y1] - error[STATE_Y2], EXTENSION_ATOL, rtol,
                              extension(&sim->p, y_start), extension(&sim->p, y_end))
                     + scaled(error[STATE_Y2], atol, rtol, y_start[STATE_Y2] - ground, y_end[STATE_Y2] - ground)
                     + scaled(error[STATE_V1], atol, rtol, y_start[STATE_V1], y_end[STATE_V1])
                     + scaled(error[STATE_V2], atol, rtol, y_start[STATE_V2], y_end[STATE_V2]);
    return sqrt(sum / MECHANICAL_STATES);
}

/* The integral of a1^2 over the step, a1 the derivative of the dense output of v1: a
 * cubic, whose square 4-point Gauss-Legendre integrates exactly. */
static double a1_sq_integral(const Dopri5Step *step)
{
    static const double NODES[4] = {0.069431844202973712, 0.33000947820757187,
                                    0.66999052179242813, 0.93056815579702629};
    static const double WEIGHTS[4] = {0.17392742256872693, 0.32607257743127307,
                                      0.32607257743127307, 0.17392742256872693};
    double v1[5], sum = 0.0;
    dopri5_step_polynomial(step, STATE_V1, v1);
    for (int k = 0; k < 4; k++) {
        const double s = NODES[k];
        const double rate = v1[1] + s * (2.0 * v1[2] + s * (3.0 * v1[3] + s * 4.0 * v1[4]));   /* h * a1 */
        sum += WEIGHTS[k] * rate * rate;
    }
    return sum / step->h;
}

/* The ground over [t, t + h] against its chord (the input is linear: its chord). */
static void ground_span(Simulation *sim, double t, double h, TerrainSpan *span)
{
    if (sim->table) {
        terrain_table_span(sim->table, t, t + h, &sim->span_cursor, span);
        return;
    }
    span->start = simulation_ground(sim, t, NULL);
    span->end = simulation_ground(sim, t + h, NULL);
    span->below = span->above = 0.0;
    span->integral = 0.5 * (span->start + span->end) * h;
}

/* The tire piece by piece of the ground, each piece's x2 a quartic in theta. */
static void tire_pieces(Simulation *sim, const Dopri5Step *step, const Quartic *wheel, double x2_end)
{
    const double *y2 = wheel->c;
    const double t = step->t, h = step->h, thickness = sim->p.tire_thickness;
    for (double theta_a = 0.0, time = t; theta_a < 1.0;) {
        double slope, piece_end;
        const double ground = simulation_ground_piece(sim, time, &slope, &piece_end);
        const double theta_b = piece_end < t + h ? lesser(1.0, greater(theta_a, (piece_end - t) / h)) : 1.0;
        /* x2 = (y2 - ground) / T, the ground linear in theta on the piece */
        Quartic x2 = {{(y2[0] - (ground - slope * h * theta_a)) / thickness, (y2[1] - slope * h) / thickness,
                       y2[2] / thickness, y2[3] / thickness, y2[4] / thickness}};
        const double x2_b = theta_b == 1.0 ? x2_end : quartic_value(&x2, theta_b);
        sim->int_gap += ride_events_tire_piece(&sim->events, h, &x2, theta_a, theta_b, x2_b);
        theta_a = theta_b;
        time = piece_end;
    }
}

/* The tire over the step: piece by piece where it may cross an edge or go lower than ever,
 * else at once (most steps). x2's range is bounded through the wheel's height above the
 * ground's chord, a quartic in theta, and the ground's departures from the chord. */
static void tire_step(Simulation *sim, const Dopri5Step *step, const Quartic *wheel, double x2_end)
{
    const double h = step->h, thickness = sim->p.tire_thickness, *y2 = wheel->c;
    TerrainSpan ground;
    ground_span(sim, step->t, h, &ground);
    const Quartic above_chord = {{y2[0] - ground.start, y2[1] - (ground.end - ground.start), y2[2], y2[3], y2[4]}};
    double low, high;
    quartic_range(&above_chord, &low, &high);
    if (!ride_events_tire_clear(&sim->events, (low - ground.above) / thickness, (high - ground.below) / thickness,
                                x2_end)) {
        tire_pieces(sim, step, wheel, x2_end);
        return;
    }
    if (ride_events_tire_clear_step(&sim->events, h, x2_end)) {
        /* airborne: x2 - 1 > 0 throughout, whose integral is >= 0 but for rounding */
        const double height = h * quartic_integral(wheel, 0.0, 1.0) - ground.integral;
        sim->int_gap += greater(0.0, height / thickness - h);
    }
}

/* The step's events and integrals. */
static void account_step(void *context, const Dopri5Step *step)
{
    Simulation *sim = context;
    const Parameters *p = &sim->p;
    const double t = step->t, h = step->h;
    double x1_end, x2_end;
    const double ground_end = sim->rhs_time == t + h ? sim->rhs_ground : simulation_ground(sim, t + h, NULL);
    model_displacements(p, step->y_end, ground_end, &x1_end, &x2_end);

    Quartic frame, wheel;     /* y1 and y2 along the step */
    dopri5_step_polynomial(step, STATE_Y1, frame.c);
    dopri5_step_polynomial(step, STATE_Y2, wheel.c);
    /* x1 = ((y1 - y2) - L) / travel */
    Quartic x1 = {{((frame.c[0] - wheel.c[0]) - p->spring_length) / p->travel}};
    for (int k = 1; k < 5; k++) x1.c[k] = (frame.c[k] - wheel.c[k]) / p->travel;
    ride_events_suspension_step(&sim->events, h, &x1, x1_end);
    tire_step(sim, step, &wheel, x2_end);
    sim->int_a1_sq += a1_sq_integral(step);
    ride_events_end_step(&sim->events, t + h);
}

void dense_ride_settings(Simulation *sim, Dopri5Settings *settings)
{
    *settings = (Dopri5Settings){.rtol = sim->rtol, .atol = sim->p.abs_tol, .max_steps = sim->p.max_steps,
                                 .hook_context = sim, .control = &CONTROL, .on_step = account_step,
                                 .error_norm = error_norm};
}
