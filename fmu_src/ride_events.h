/*
 * Ride events of one run: time on the rim (x2 <= 0), past full compression (x1 <= -1) and
 * airborne (x2 > 1), entries into the rim, bottom-out (x1 <= -1) and top-out (x1 >= 0)
 * zones, and the smallest x1 and x2. The first point counts as an entry into each zone it
 * starts inside. Plain data: a copy is a snapshot.
 *
 * Solver version 1 counts on the integrator's accepted points: between two of them x1 and
 * x2 are taken as linear in time, and an entry is an accepted point inside a zone after
 * one outside it, so an excursion that begins and ends within one step is not seen.
 * Solver version 2 follows the dense output inside each step: every crossing of a zone's
 * edge is located, an entry is a crossing into the zone, the times are the lengths between
 * crossings and the minima are over the whole trajectory.
 */
#ifndef QUARTERBIKE_RIDE_EVENTS_H
#define QUARTERBIKE_RIDE_EVENTS_H

#include "quartic.h"

typedef struct {
    double rim_time, bottom_time, airborne_time;   /* s */
    long rim_strikes, bottom_outs, top_outs;
    double min_x1, min_x2;                         /* over the accepted points */
    double t, x1, x2;                              /* the last accepted point */
} RideEvents;

/* Start a run at (t, x1, x2): no time yet, an entry for each zone the point is inside. */
void ride_events_start(RideEvents *ev, double t, double x1, double x2);

/* Version 1: account for the step from the last accepted point to (t, x1, x2), t >= ev->t. */
void ride_events_step(RideEvents *ev, double t, double x1, double x2);

/* Version 2: one accepted step of length h from ev->t, whose dense output gives x1 as one
 * quartic in theta = (time - ev->t) / h on [0, 1] and x2 as a quartic on each piece of the
 * ground (linear between table rows). Give the suspension's quartic and x1 at theta = 1,
 * then each tire piece in order with x2 at its end (ev->x2 holds x2 at its start), then
 * end the step at its time. A tire piece returns the integral of the gap max(0, x2 - 1)
 * over it, in s. */
void ride_events_suspension_step(RideEvents *ev, double h, const Quartic *x1, double x1_end);
double ride_events_tire_piece(RideEvents *ev, double h, const Quartic *x2, double theta_a,
                              double theta_b, double x2_b);
void ride_events_end_step(RideEvents *ev, double t);

/* Most tire steps need no piece: whether a step whose x2 stays within [low, high] and ends
 * at x2_end crosses no tire edge and sets no new minimum; if so, account for it at once
 * (it returns whether the step was airborne, whose gap the caller integrates). */
int ride_events_tire_clear(const RideEvents *ev, double low, double high, double x2_end);
int ride_events_tire_clear_step(RideEvents *ev, double h, double x2_end);

/* Model Exchange counts the same zones at state events instead of accepted steps: the
 * host's integrator carries the times as states, and ev->x1, ev->x2 hold the point of
 * the last event, which fixes the zones (the mode) until the next one. */

/* An event at (t, x1, x2), moving at rates (x1_rate, x2_rate): an entry for each zone the
 * trajectory is inside just after the point and was not at the last event; the zones
 * just after become the mode. A host's event is often exactly on a zone's edge (the
 * indicator is 0), where the zone it enters is the one the rate points into. */
void ride_events_switch(RideEvents *ev, double t, double x1, double x2, double x1_rate, double x2_rate);

/* Fold a point into the minima alone (the mode stays). Returns 1 when the point is in
 * other zones than the mode: an edge was crossed where the host reported no event (a root
 * finder does not report an indicator that leaves exactly 0, as at a start at rest on an
 * edge), so the host should make one. */
int ride_events_observe(RideEvents *ev, double x1, double x2);

/* 1 inside, 0 outside each timed zone at (x1, x2): the rates of rim_time, bottom_time and
 * airborne_time. */
void ride_events_zone_rates(double x1, double x2, double *rim, double *bottom, double *airborne);

#endif
