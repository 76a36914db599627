#include <string.h>

#include "model_exchange.h"

/* model.c works on the first MECHANICAL_STATES components in its own order. */
_Static_assert((int)ME_y1 == STATE_Y1 && (int)ME_v1 == STATE_V1 && (int)ME_y2 == STATE_Y2 && (int)ME_v2 == STATE_V2,
               "the mechanical Model Exchange states must come first, in model.h's order");

void outputs_derive(Outputs *out, double zone_x1, double zone_x2)
{
    out->a1_sq = out->a1 * out->a1;
    out->bottom_margin = out->x1 + 1.0;
    out->lift = out->x2 - 1.0;
    ride_events_zone_rates(zone_x1, zone_x2, &out->rim_rate, &out->bottom_rate, &out->airborne_rate);
}

void me_start(MeRun *me, const Parameters *p, double t0, const double mechanical[MECHANICAL_STATES],
              double yg)
{
    memset(me, 0, sizeof *me);
    me->time = t0;
    memcpy(me->x, mechanical, MECHANICAL_STATES * sizeof me->x[0]);
    double x1, x2;
    model_displacements(p, me->x, yg, &x1, &x2);
    ride_events_start(&me->events, t0, x1, x2);
}

void me_outputs(const Parameters *p, const MeRun *me, double yg, Outputs *out)
{
    model_quantities(p, me->x, yg, out);
    outputs_derive(out, me->events.x1, me->events.x2);
#define CONTINUOUS_STATE(state, derivative) out->state = me->x[ME_##state];
#include "variables.def"
    const RideEvents *ev = &me->events;
    out->n_steps = out->n_rejected = 0;
    out->rim_strikes = ev->rim_strikes;
    out->bottom_outs = ev->bottom_outs;
    out->top_outs = ev->top_outs;
    out->min_x1 = ev->min_x1;
    out->min_x2 = ev->min_x2;
}

void me_derivatives(const Parameters *p, const MeRun *me, double yg, double der[ME_STATES])
{
    Outputs out;
    me_outputs(p, me, yg, &out);
#define CONTINUOUS_STATE(state, derivative) der[ME_##state] = out.derivative;
#include "variables.def"
}

void me_event_indicators(const Parameters *p, const MeRun *me, double yg, double z[EVENT_INDICATORS])
{
    Outputs out;
    me_outputs(p, me, yg, &out);
#define EVENT_INDICATOR(variable) z[EI_##variable] = out.variable;
#include "variables.def"
}

void me_update_mode(const Parameters *p, MeRun *me, double yg, double ygdot)
{
    double x1, x2, x1_rate, x2_rate;
    model_displacements(p, me->x, yg, &x1, &x2);
    model_displacement_rates(p, me->x, ygdot, &x1_rate, &x2_rate);
    ride_events_switch(&me->events, me->time, x1, x2, x1_rate, x2_rate);
}

int me_observe(const Parameters *p, MeRun *me, double yg)
{
    double x1, x2;
    model_displacements(p, me->x, yg, &x1, &x2);
    return ride_events_observe(&me->events, x1, x2);
}
