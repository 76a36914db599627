#include <math.h>

#include "ride_events.h"

/* Zone edges, in the model's normalized displacements. */
static const double RIM_X2 = 0.0, AIRBORNE_X2 = 1.0, BOTTOM_X1 = -1.0, TOP_X1 = 0.0;

static int on_rim(double x2) { return x2 <= RIM_X2; }
static int bottomed(double x1) { return x1 <= BOTTOM_X1; }
static int topped(double x1) { return x1 >= TOP_X1; }

/* Time within dt that v, linear from v0 to v1, spends at or below level. The fraction
 * of a crossing is in [0, 1] even after rounding, since subtraction rounds monotonically. */
static double time_at_or_below(double v0, double v1, double level, double dt)
{
    const int below0 = v0 <= level, below1 = v1 <= level;
    if (below0 && below1) return dt;
    if (!below0 && !below1) return 0.0;
    return below0 ? dt * ((level - v0) / (v1 - v0)) : dt * ((level - v1) / (v0 - v1));
}

void ride_events_start(RideEvents *ev, double t, double x1, double x2)
{
    ev->rim_time = ev->bottom_time = ev->airborne_time = 0.0;
    ev->rim_strikes = on_rim(x2);
    ev->bottom_outs = bottomed(x1);
    ev->top_outs = topped(x1);
    ev->min_x1 = x1;
    ev->min_x2 = x2;
    ev->t = t;
    ev->x1 = x1;
    ev->x2 = x2;
}

/* Outside every zone: the usual case, which needs no interpolation. */
static int outside_zones(double x1, double x2)
{
    return x2 > RIM_X2 && x2 <= AIRBORNE_X2 && x1 > BOTTOM_X1 && x1 < TOP_X1;
}

static void account_zones(RideEvents *ev, double dt, double x1, double x2)
{
    ev->rim_time += time_at_or_below(ev->x2, x2, RIM_X2, dt);
    ev->bottom_time += time_at_or_below(ev->x1, x1, BOTTOM_X1, dt);
    /* Airborne is the complement of x2 <= 1. */
    ev->airborne_time += dt - time_at_or_below(ev->x2, x2, AIRBORNE_X2, dt);
    ev->rim_strikes += !on_rim(ev->x2) && on_rim(x2);
    ev->bottom_outs += !bottomed(ev->x1) && bottomed(x1);
    ev->top_outs += !topped(ev->x1) && topped(x1);
}

void ride_events_step(RideEvents *ev, double t, double x1, double x2)
{
    if (!(outside_zones(ev->x1, ev->x2) && outside_zones(x1, x2))) account_zones(ev, t - ev->t, x1, x2);
    if (x1 < ev->min_x1) ev->min_x1 = x1;
    if (x2 < ev->min_x2) ev->min_x2 = x2;
    ev->t = t;
    ev->x1 = x1;
    ev->x2 = x2;
}

/* ---- Version 2: the zones along the dense output -------------------------------------- */

static const Zone RIM = {RIM_X2, ZONE_AT_OR_BELOW}, AIRBORNE = {AIRBORNE_X2, ZONE_ABOVE},
                  BOTTOM = {BOTTOM_X1, ZONE_AT_OR_BELOW}, TOP = {TOP_X1, ZONE_AT_OR_ABOVE};

enum { MAX_PARTS = QUARTIC_MAX_CROSSINGS / 2 + 1 };

static int clear_of(Zone zone, double low, double high)
{
    return zone.edge < low || zone.edge > high;
}

/* The parts of the piece inside zone, as [from, to] in theta; *entries counts the parts
 * that begin with a crossing into the zone. */
static int inside_parts(const QuarticPiece *piece, Zone zone, double value_a, double value_b,
                        double from[MAX_PARTS], double to[MAX_PARTS], long *entries)
{
    double at[QUARTIC_MAX_CROSSINGS];
    const int crossings = quartic_crossings(piece, zone, value_a, value_b, at);
    int inside = zone_contains(zone, value_a), parts = 0;
    double start = piece->a;
    for (int i = 0; i <= crossings; i++) {
        const double end = i < crossings ? at[i] : piece->b;
        if (inside) {
            from[parts] = start;
            to[parts] = end;
            parts++;
        }
        inside = !inside;
        *entries += inside && i < crossings;
        start = end;
    }
    return parts;
}

/* Time inside zone over the piece, in s, with its entries added to *entries. */
static double time_inside(const QuarticPiece *piece, Zone zone, double value_a, double value_b,
                          double h, long *entries)
{
    double from[MAX_PARTS], to[MAX_PARTS], time = 0.0;
    const int parts = inside_parts(piece, zone, value_a, value_b, from, to, entries);
    for (int i = 0; i < parts; i++) time += h * (to[i] - from[i]);
    return time;
}

void ride_events_suspension_step(RideEvents *ev, double h, const Quartic *x1, double x1_end)
{
    QuarticPiece piece;
    quartic_piece(x1, 0.0, 1.0, &piece);
    const double low = lesser(piece.low, lesser(ev->x1, x1_end)), high = greater(piece.high, greater(ev->x1, x1_end));
    if (clear_of(BOTTOM, low, high) && clear_of(TOP, low, high) && low >= ev->min_x1) {
        /* no edge within reach and no new minimum: the zones of the start take the step */
        if (zone_contains(BOTTOM, ev->x1)) ev->bottom_time += h;
        ev->x1 = x1_end;
        return;
    }
    ev->bottom_time += time_inside(&piece, BOTTOM, ev->x1, x1_end, h, &ev->bottom_outs);
    time_inside(&piece, TOP, ev->x1, x1_end, h, &ev->top_outs);     /* top-outs are counted, not timed */
    ev->min_x1 = lesser(quartic_minimum(&piece, ev->min_x1), x1_end);
    ev->x1 = x1_end;
}

double ride_events_tire_piece(RideEvents *ev, double h, const Quartic *x2, double theta_a,
                              double theta_b, double x2_b)
{
    QuarticPiece piece;
    quartic_piece(x2, theta_a, theta_b, &piece);
    ev->rim_time += time_inside(&piece, RIM, ev->x2, x2_b, h, &ev->rim_strikes);
    double from[MAX_PARTS], to[MAX_PARTS], gap = 0.0;
    long take_offs = 0;
    const int parts = inside_parts(&piece, AIRBORNE, ev->x2, x2_b, from, to, &take_offs);
    for (int i = 0; i < parts; i++) {
        ev->airborne_time += h * (to[i] - from[i]);
        /* x2 - 1 > 0 throughout the part: its integral is >= 0 but for rounding. */
        gap += greater(0.0, h * (quartic_integral(x2, from[i], to[i]) - AIRBORNE_X2 * (to[i] - from[i])));
    }
    ev->min_x2 = lesser(quartic_minimum(&piece, ev->min_x2), x2_b);
    ev->x2 = x2_b;
    return gap;
}

int ride_events_tire_clear(const RideEvents *ev, double low, double high, double x2_end)
{
    low = lesser(low, lesser(ev->x2, x2_end));
    high = greater(high, greater(ev->x2, x2_end));
    return clear_of(RIM, low, high) && clear_of(AIRBORNE, low, high) && low >= ev->min_x2;
}

int ride_events_tire_clear_step(RideEvents *ev, double h, double x2_end)
{
    const int airborne = zone_contains(AIRBORNE, ev->x2);
    if (zone_contains(RIM, ev->x2)) ev->rim_time += h;
    if (airborne) ev->airborne_time += h;
    ev->x2 = x2_end;
    return airborne;
}

void ride_events_end_step(RideEvents *ev, double t)
{
    ev->t = t;
}

int ride_events_observe(RideEvents *ev, double x1, double x2)
{
    if (x1 < ev->min_x1) ev->min_x1 = x1;
    if (x2 < ev->min_x2) ev->min_x2 = x2;
    return on_rim(x2) != on_rim(ev->x2) || bottomed(x1) != bottomed(ev->x1)
        || topped(x1) != topped(ev->x1) || (x2 > AIRBORNE_X2) != (ev->x2 > AIRBORNE_X2);
}

/* A point just after (x, rate) for the zone whose edge is level: off the edge by the
 * direction of motion (a point at rest on the edge stays on it). */
static double just_after(double x, double rate, double level)
{
    if (x != level || rate == 0.0) return x;
    return rate > 0.0 ? nextafter(level, INFINITY) : nextafter(level, -INFINITY);
}

void ride_events_switch(RideEvents *ev, double t, double x1, double x2, double x1_rate, double x2_rate)
{
    const double rim_x2 = just_after(x2, x2_rate, RIM_X2), air_x2 = just_after(x2, x2_rate, AIRBORNE_X2);
    const double bottom_x1 = just_after(x1, x1_rate, BOTTOM_X1), top_x1 = just_after(x1, x1_rate, TOP_X1);
    ev->rim_strikes += !on_rim(ev->x2) && on_rim(rim_x2);
    ev->bottom_outs += !bottomed(ev->x1) && bottomed(bottom_x1);
    ev->top_outs += !topped(ev->x1) && topped(top_x1);
    ride_events_observe(ev, x1, x2);
    ev->t = t;
    /* The mode keeps one x1 and one x2: the point just off whichever edge it is on. */
    ev->x1 = x1 == BOTTOM_X1 ? bottom_x1 : top_x1;
    ev->x2 = x2 == RIM_X2 ? rim_x2 : air_x2;
}

void ride_events_zone_rates(double x1, double x2, double *rim, double *bottom, double *airborne)
{
    *rim = on_rim(x2) ? 1.0 : 0.0;
    *bottom = bottomed(x1) ? 1.0 : 0.0;
    *airborne = x2 > AIRBORNE_X2 ? 1.0 : 0.0;
}
