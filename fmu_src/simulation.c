#include <math.h>

#include "dense_ride.h"
#include "simulation.h"

double simulation_ground(Simulation *sim, double t, double *slope)
{
    if (sim->table) return terrain_table_height(sim->table, t, &sim->table_cursor, slope);
    if (slope) *slope = sim->y_ground_slope;
    return sim->y_ground + sim->y_ground_slope * (t - sim->input_time);
}

/* Right-hand side of the integrated system: mechanics plus the objective integrands. */
static void rhs(void *context, double t, const double *y, double *dydt)
{
    Simulation *sim = context;
    Outputs q;
    sim->rhs_time = t;
    sim->rhs_ground = simulation_ground(sim, t, NULL);
    model_quantities(&sim->p, y, sim->rhs_ground, &q);
    dydt[STATE_Y1] = y[STATE_V1];
    dydt[STATE_V1] = q.a1;
    dydt[STATE_Y2] = y[STATE_V2];
    dydt[STATE_V2] = q.a2;
    dydt[STATE_INT_GAP] = q.gap;
    dydt[STATE_INT_A1_SQ] = q.a1 * q.a1;
}

static int all_finite(const double *values, int count)
{
    for (int i = 0; i < count; i++)
        if (!isfinite(values[i])) return 0;
    return 1;
}

/* Legal but extreme parameters can overflow the start: refuse it rather than integrate it. */
static const char *check_start_finite(Simulation *sim, double t0, const double *y)
{
    if (!all_finite(y, SIMULATION_STATES))
        return "the initial state is not finite (parameters too extreme for double precision)";
    double dydt[SIMULATION_STATES];
    rhs(sim, t0, y, dydt);
    if (!all_finite(dydt, SIMULATION_STATES))
        return "the initial derivative is not finite (parameters too extreme for double precision)";
    return NULL;
}

int simulation_states(int solver_version)
{
    return solver_version == 1 ? SIMULATION_STATES : MECHANICAL_STATES;
}

const char *simulation_start(Simulation *sim, double t0)
{
    double slope, y[SIMULATION_STATES] = {0};
    sim->input_time = t0;
    const double yg = simulation_ground(sim, t0, &slope);
    const char *problem = model_initial_state(&sim->p, yg, slope, y);
    if (!problem) problem = check_start_finite(sim, t0, y);
    if (problem) return problem;
    /* Only the mechanical states take part in error control; version 1's integrals follow them. */
    dopri5_init(&sim->solver, simulation_states(sim->p.solver_version), MECHANICAL_STATES, t0, y);
    double x1, x2;
    model_displacements(&sim->p, y, yg, &x1, &x2);
    ride_events_start(&sim->events, t0, x1, x2);
    sim->int_gap = sim->int_a1_sq = 0.0;
    return NULL;
}

/* The integrator's hook: every accepted point goes to the event counters. */
static void record_accepted_step(void *context, double t, const double *y)
{
    Simulation *sim = context;
    double x1, x2;
    /* The ground depends on t alone within one advance: a match is the same height. */
    const double yg = t == sim->rhs_time ? sim->rhs_ground : simulation_ground(sim, t, NULL);
    model_displacements(&sim->p, y, yg, &x1, &x2);
    ride_events_step(&sim->events, t, x1, x2);
}

Dopri5Status simulation_advance(Simulation *sim, double t_end)
{
    if (sim->p.solver_version == 1) {
        const Dopri5Settings settings = {sim->rtol, sim->p.abs_tol, sim->p.max_steps,
                                         record_accepted_step, sim, NULL, NULL, NULL};
        return dopri5_advance(&sim->solver, &settings, rhs, sim, t_end);
    }
    Dopri5Settings settings;
    dense_ride_settings(sim, &settings);
    const Dopri5Status status = dopri5_advance(&sim->solver, &settings, rhs, sim, t_end);
    /* A step that landed on t_end ends exactly there. */
    ride_events_end_step(&sim->events, sim->solver.t);
    return status;
}

double simulation_ground_piece(Simulation *sim, double t, double *slope, double *piece_end)
{
    if (sim->table) return terrain_table_piece(sim->table, t, &sim->table_cursor, slope, piece_end);
    *slope = sim->y_ground_slope;
    *piece_end = INFINITY;
    return sim->y_ground + sim->y_ground_slope * (t - sim->input_time);
}

void simulation_set_ground_input(Simulation *sim, double y_ground)
{
    sim->y_ground = y_ground;
    sim->y_ground_slope = 0.0;
    sim->input_time = sim->solver.t;
    if (!sim->table) dopri5_invalidate(&sim->solver);
}

void simulation_set_ground_slope(Simulation *sim, double slope)
{
    /* Re-anchor at the current time so the held value stays continuous. */
    sim->y_ground = simulation_ground(sim, sim->solver.t, NULL);
    sim->input_time = sim->solver.t;
    sim->y_ground_slope = slope;
    if (!sim->table) dopri5_invalidate(&sim->solver);
}

void simulation_outputs(Simulation *sim, Outputs *out)
{
    const double *y = sim->solver.y;
    model_quantities(&sim->p, y, simulation_ground(sim, sim->solver.t, NULL), out);
    out->y1 = y[STATE_Y1];
    out->v1 = y[STATE_V1];
    out->y2 = y[STATE_Y2];
    out->v2 = y[STATE_V2];
    const int integrated = sim->p.solver_version == 1;
    out->int_gap = integrated ? y[STATE_INT_GAP] : sim->int_gap;
    out->int_a1_sq = integrated ? y[STATE_INT_A1_SQ] : sim->int_a1_sq;
    out->n_steps = sim->solver.n_accepted;
    out->n_rejected = sim->solver.n_rejected;
    const RideEvents *ev = &sim->events;
    out->rim_time = ev->rim_time;
    out->rim_strikes = ev->rim_strikes;
    out->bottom_time = ev->bottom_time;
    out->bottom_outs = ev->bottom_outs;
    out->top_outs = ev->top_outs;
    out->airborne_time = ev->airborne_time;
    out->min_x1 = ev->min_x1;
    out->min_x2 = ev->min_x2;
}
