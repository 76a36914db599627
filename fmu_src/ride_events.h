/*
 * Ride events of one run, counted on the integrator's accepted steps: time on the rim
 * (x2 <= 0), past full compression (x1 <= -1) and airborne (x2 > 1), entries into the
 * rim, bottom-out (x1 <= -1) and top-out (x1 >= 0) zones, and the smallest x1 and x2.
 *
 * Between two accepted points x1 and x2 are taken as linear in time: a step wholly inside
 * a zone adds its whole length, a step across a zone edge the interpolated part of it.
 * An entry is an accepted point inside a zone after one outside it (the first point
 * counts when it starts inside). An excursion that begins and ends within one step is
 * not seen. Plain data: a copy is a snapshot.
 */
#ifndef QUARTERBIKE_RIDE_EVENTS_H
#define QUARTERBIKE_RIDE_EVENTS_H

typedef struct {
    double rim_time, bottom_time, airborne_time;   /* s */
    long rim_strikes, bottom_outs, top_outs;
    double min_x1, min_x2;                         /* over the accepted points */
    double t, x1, x2;                              /* the last accepted point */
} RideEvents;

/* Start a run at (t, x1, x2): no time yet, an entry for each zone the point is inside. */
void ride_events_start(RideEvents *ev, double t, double x1, double x2);

/* Account for the step from the last accepted point to (t, x1, x2), t >= ev->t. */
void ride_events_step(RideEvents *ev, double t, double x1, double x2);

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
