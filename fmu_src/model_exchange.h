/*
 * The model as Model Exchange sees it: the host integrates the continuous states
 * (variables.def CONTINUOUS_STATE: the mechanical states, the objective integrals and the
 * ride-event times) and watches the event indicators (EVENT_INDICATOR). The zones that set
 * the rates of the event times are a mode, fixed between events, so the derivatives are
 * smooth wherever the host integrates. Independent of FMI, like simulation.c.
 */
#ifndef QUARTERBIKE_MODEL_EXCHANGE_H
#define QUARTERBIKE_MODEL_EXCHANGE_H

#include "model.h"
#include "ride_events.h"

/* Continuous states, in variables.def order: ME_y1, ME_v1, ... */
typedef enum {
#define CONTINUOUS_STATE(state, derivative) ME_##state,
#include "variables.def"
    ME_STATES
} MeState;

/* Event indicators, in variables.def order: EI_x2, ... */
typedef enum {
#define EVENT_INDICATOR(variable) EI_##variable,
#include "variables.def"
    EVENT_INDICATORS
} EventIndicator;

typedef struct {
    double time;
    double x[ME_STATES];
    /* Entry counts and minima; events.x1, events.x2 are the mode (the zones since the last
     * event). events' times are unused: the states carry them. */
    RideEvents events;
} MeRun;

/* Start at t0 from the mechanical state: integrals and times zero, the mode from the point. */
void me_start(MeRun *me, const Parameters *p, double t0, const double mechanical[MECHANICAL_STATES],
              double yg);

/* All outputs at (me->time, me->x) with ground height yg (n_steps and n_rejected are 0:
 * the host integrates). */
void me_outputs(const Parameters *p, const MeRun *me, double yg, Outputs *out);

void me_derivatives(const Parameters *p, const MeRun *me, double yg, double der[ME_STATES]);
void me_event_indicators(const Parameters *p, const MeRun *me, double yg, double z[EVENT_INDICATORS]);

/* At an event: count the zones entered since the last one and take them as the new mode;
 * ygdot is the ground's vertical velocity, which tells the zone an edge point enters. */
void me_update_mode(const Parameters *p, MeRun *me, double yg, double ygdot);

/* After a completed integrator step: the minima. Returns 1 when the point left the mode's
 * zones without an event (see ride_events_observe): the host should enter Event Mode. */
int me_observe(const Parameters *p, MeRun *me, double yg);

/* The outputs that are derivatives or event indicators, from the others: the zone rates
 * for the zones of (zone_x1, zone_x2). Co-Simulation passes the current point. */
void outputs_derive(Outputs *out, double zone_x1, double zone_x2);

#endif
