/*
 * The quarter-bike physics (design brief section 2): a frame mass on a nonlinear
 * suspension spring and a four-regime damper, a wheel on a nonlinear tire spring.
 * Pure functions of the parameters, the mechanical state and the ground height.
 */
#ifndef QUARTERBIKE_MODEL_H
#define QUARTERBIKE_MODEL_H

#include "variables.h"

/* Mechanical state vector: frame and wheel positions and velocities (m, m/s). */
enum { STATE_Y1, STATE_V1, STATE_Y2, STATE_V2, MECHANICAL_STATES };

/* The normalized displacements alone: x1 of the suspension (usable stroke [-1, 0]) and
 * x2 of the tire (1 = unloaded contact). Cheap enough to call on every accepted step. */
void model_displacements(const Parameters *p, const double state[MECHANICAL_STATES], double yg,
                         double *x1, double *x2);

/* Their rates dx1/dt and dx2/dt, given the ground's vertical velocity ygdot. */
void model_displacement_rates(const Parameters *p, const double state[MECHANICAL_STATES], double ygdot,
                              double *x1_rate, double *x2_rate);

/* The algebraic outputs (x1, x2, v_net, b1, k1_mod, k2_mod, gap, a1, a2) and yg;
 * fields that are not functions of the state (accumulators, counters) are left alone. */
void model_quantities(const Parameters *p, const double state[MECHANICAL_STATES],
                      double yg, Outputs *out);

/* Initial state for start_mode: static equilibrium on the ground moving with
 * the ground velocity ygdot (0), or unloaded springs at rest (1).
 * Returns NULL on success, else a message saying why no state was found. */
const char *model_initial_state(const Parameters *p, double yg, double ygdot,
                                double state[MECHANICAL_STATES]);

#endif
