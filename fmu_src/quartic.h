/*
 * Quartic polynomials on an interval, as the integrator's dense output gives the ride's
 * indicators within one step: values, exact integrals, and, from rigorous range bounds
 * and subdivision, every crossing of a zone's edge and the smallest value. Used by
 * solver version 2 to find the events inside a step (ride_events.c). Pure functions.
 */
#ifndef QUARTERBIKE_QUARTIC_H
#define QUARTERBIKE_QUARTIC_H

/* min and max of finite values, inlined (fmin and fmax are library calls that also order
 * NaNs): the event search runs at every step. */
static inline double lesser(double a, double b) { return a < b ? a : b; }
static inline double greater(double a, double b) { return a > b ? a : b; }

/* c[0] + c[1] x + c[2] x^2 + c[3] x^3 + c[4] x^4 */
typedef struct {
    double c[5];
} Quartic;

double quartic_value(const Quartic *p, double x);

/* The integral of p from a to b, exact but for rounding. */
double quartic_integral(const Quartic *p, double a, double b);

/* A bound [low, high] of p on [0, 1] (from its Bernstein coefficients). */
void quartic_range(const Quartic *p, double *low, double *high);

/* A zone of values: at or below its edge, at or above it, or strictly above it. */
typedef enum { ZONE_AT_OR_BELOW, ZONE_AT_OR_ABOVE, ZONE_ABOVE } ZoneSide;
typedef struct {
    double edge;
    ZoneSide side;
} Zone;

int zone_contains(Zone zone, double value);

/* p on [a, b] with a bound of its range there, [low, high]. */
typedef struct {
    Quartic p;
    double a, b;
    double low, high;
} QuarticPiece;

void quartic_piece(const Quartic *p, double a, double b, QuarticPiece *piece);

/* Most crossings one piece reports: a quartic crosses an edge at most 4 times; rounding
 * near a double root can add pairs, which are dropped (the count's parity is kept). */
#define QUARTIC_MAX_CROSSINGS 8

/* Where p enters or leaves zone within the piece, in increasing order, into at[]: each
 * crossing toggles membership, which is that of value_a at a and of value_b at b (the
 * exact values there, which the caller carries from piece to piece so that neighbours
 * agree). Returns the count; its parity is whether the memberships at a and b differ. */
int quartic_crossings(const QuarticPiece *piece, Zone zone, double value_a, double value_b,
                      double at[QUARTIC_MAX_CROSSINGS]);

/* min(best, the smallest value of p on the piece), to about 1e-12 of the value's scale. */
double quartic_minimum(const QuarticPiece *piece, double best);

#endif
