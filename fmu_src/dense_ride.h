/*
 * Solver version 2's ride: the integrator carries only the mechanical states, with an
 * error norm that is the same wherever the bike is (the suspension's extension measured
 * against itself, the wheel against its height above the ground), and each accepted
 * step's dense output gives the rest:
 *   - the ride events, located inside the step (ride_events.h);
 *   - the integral of the gap max(0, x2 - 1), exact between the take-off and landing
 *     crossings (x2 is a quartic on each linear piece of the ground);
 *   - the integral of a1^2, the square of the dense output's frame acceleration by
 *     4-point Gauss-Legendre quadrature, exact for it and with positive weights.
 * Both integrals add a non-negative amount at every step.
 */
#ifndef QUARTERBIKE_DENSE_RIDE_H
#define QUARTERBIKE_DENSE_RIDE_H

#include "simulation.h"

/* The integrator settings of a version 2 ride of sim (its hooks take sim as context). */
void dense_ride_settings(Simulation *sim, Dopri5Settings *settings);

#endif
