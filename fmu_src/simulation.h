/*
 * One quarter-bike run: the model, its ground source, the integrator, the objective
 * integrals and the ride events, in the numerics of the parameter solver_version.
 * Independent of FMI, so the same code runs inside the FMU and in a plain C loop.
 *
 * Version 1 carries the integrals as quadrature states of the Dormand-Prince step (one of
 * whose weights is negative) and counts the events on the accepted points. Version 2
 * integrates only the mechanics and takes the rest from each accepted step's dense
 * output: the events are located inside the step (ride_events.h), the gap is integrated
 * exactly between its crossings and a1^2 by 4-point Gauss-Lobatto quadrature, whose
 * weights are positive, so neither integral can decrease.
 */
#ifndef QUARTERBIKE_SIMULATION_H
#define QUARTERBIKE_SIMULATION_H

#include "dopri5.h"
#include "model.h"
#include "ride_events.h"
#include "terrain_table.h"

/* Integrated state: the mechanical states, then (version 1 only) the objective integrals. */
enum { STATE_INT_GAP = MECHANICAL_STATES, STATE_INT_A1_SQ, SIMULATION_STATES };

/* The integrator's dimension in a solver version. */
int simulation_states(int solver_version);

typedef struct {
    Parameters p;
    double rtol;
    /* Ground: the table when one is loaded, else the input held with its slope
     * y_ground + y_ground_slope * (t - input_time). */
    const TerrainTable *table;
    size_t table_cursor;
    size_t span_cursor;  /* version 2's table cursor at the start of the next step: a hint, not state */
    double y_ground, y_ground_slope, input_time;
    Dopri5 solver;
    RideEvents events;   /* up to solver.t */
    double int_gap, int_a1_sq;   /* version 2's objective integrals, up to solver.t */
    /* The ground of the last right-hand side evaluation, which the integrator makes at each
     * accepted point just before its hook: the hook reuses it instead of a second lookup. */
    double rhs_time, rhs_ground;
} Simulation;

/* Ground height and slope at time t. */
double simulation_ground(Simulation *sim, double t, double *slope);

/* The same, with where the linear piece of the ground through t ends (+infinity for the
 * input, which is linear within a communication step). */
double simulation_ground_piece(Simulation *sim, double t, double *slope, double *piece_end);

/* Set the initial state at time t0 from sim->p. NULL on success, else the reason. */
const char *simulation_start(Simulation *sim, double t0);

/* Advance to t_end (one communication step), in sim->p.solver_version's numerics. */
Dopri5Status simulation_advance(Simulation *sim, double t_end);

/* Set a new ground input value at the current time (slope reset to 0). */
void simulation_set_ground_input(Simulation *sim, double y_ground);
void simulation_set_ground_slope(Simulation *sim, double slope);

/* All outputs at the current time. */
void simulation_outputs(Simulation *sim, Outputs *out);

#endif
