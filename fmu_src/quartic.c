#include <float.h>
#include <math.h>

#include "quartic.h"

/* Subdivision stops where the polynomial is flat within rounding (as at a touch of the
 * edge or a constant on it), at intervals 2^-MAX_DEPTH of a piece, or after MAX_SPLITS
 * splits of one search: a crossing left unresolved there is placed at the interval's
 * middle. */
enum { MAX_DEPTH = 40, MAX_SPLITS = 200 };
static const double FLAT = 16.0 * DBL_EPSILON;   /* of the values' magnitude */

double quartic_value(const Quartic *p, double x)
{
    const double *c = p->c;
    return c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])));
}

static double antiderivative(const Quartic *p, double x)
{
    const double *c = p->c;
    return x * (c[0] + x * (c[1] / 2.0 + x * (c[2] / 3.0 + x * (c[3] / 4.0 + x * c[4] / 5.0))));
}

double quartic_integral(const Quartic *p, double a, double b)
{
    return antiderivative(p, b) - antiderivative(p, a);
}

int zone_contains(Zone zone, double value)
{
    switch (zone.side) {
    case ZONE_AT_OR_BELOW: return value <= zone.edge;
    case ZONE_AT_OR_ABOVE: return value >= zone.edge;
    default: return value > zone.edge;
    }
}

/* q(s) = p(a + (b - a) s): a Taylor shift to a, then a scaling to the interval's width. */
static void shifted(const Quartic *p, double a, double b, Quartic *q)
{
    for (int k = 0; k < 5; k++) q->c[k] = p->c[k];
    if (a == 0.0 && b == 1.0) return;
    for (int i = 0; i < 4; i++)
        for (int j = 3; j >= i; j--) q->c[j] += a * q->c[j + 1];
    double scale = 1.0;
    const double width = b - a;
    for (int k = 1; k < 5; k++) {
        scale *= width;
        q->c[k] *= scale;
    }
}

/* The Bernstein coefficients of q on [0, 1]: q lies within their range, q's ends are the
 * first and the last, and q is monotone where their differences share a strict sign. */
static void bernstein(const Quartic *q, double b[5])
{
    const double *c = q->c;
    b[0] = c[0];
    b[1] = c[0] + c[1] / 4.0;
    b[2] = c[0] + c[1] / 2.0 + c[2] / 6.0;
    b[3] = c[0] + 0.75 * c[1] + c[2] / 2.0 + c[3] / 4.0;
    b[4] = c[0] + c[1] + c[2] + c[3] + c[4];
}

static void range_of(const double b[5], double *low, double *high)
{
    *low = *high = b[0];
    for (int k = 1; k < 5; k++) {
        *low = lesser(*low, b[k]);
        *high = greater(*high, b[k]);
    }
}

static int monotone(const double b[5])
{
    int rising = 1, falling = 1;
    for (int k = 0; k < 4; k++) {
        rising &= b[k + 1] > b[k];
        falling &= b[k + 1] < b[k];
    }
    return rising || falling;
}

void quartic_range(const Quartic *p, double *low, double *high)
{
    double b[5];
    bernstein(p, b);
    range_of(b, low, high);
}

void quartic_piece(const Quartic *p, double a, double b, QuarticPiece *piece)
{
    Quartic q;
    shifted(p, a, b, &q);
    piece->p = *p;
    piece->a = a;
    piece->b = b;
    quartic_range(&q, &piece->low, &piece->high);
}

/* The root of the monotone q(s) - edge on [0, 1] (Illinois' regula falsi); an end when
 * rounding leaves no sign change. */
static double monotone_root(const Quartic *q, double edge)
{
    double lo = 0.0, hi = 1.0, f_lo = q->c[0] - edge, f_hi = quartic_value(q, 1.0) - edge;
    if ((f_lo > 0.0) == (f_hi > 0.0)) return fabs(f_lo) <= fabs(f_hi) ? 0.0 : 1.0;
    int side = 0;
    for (int i = 0; i < 100 && hi - lo > 1e-15; i++) {
        const double s = lesser(hi, greater(lo, (lo * f_hi - hi * f_lo) / (f_hi - f_lo)));
        const double f = quartic_value(q, s) - edge;
        if (f == 0.0) return s;
        if ((f > 0.0) == (f_lo > 0.0)) {
            lo = s, f_lo = f;
            if (side == -1) f_hi /= 2.0;
            side = -1;
        } else {
            hi = s, f_hi = f;
            if (side == 1) f_lo /= 2.0;
            side = 1;
        }
    }
    return 0.5 * (lo + hi);
}

typedef struct {
    double *at;
    int count;
    int splits;      /* left before the search stops dividing */
} Crossings;

/* A full list drops its last crossing instead of adding one: the parity stays right. */
static void add_crossing(Crossings *list, double x)
{
    if (list->count < QUARTIC_MAX_CROSSINGS) list->at[list->count++] = x;
    else list->count--;
}

static void crossings_on(const Quartic *p, Zone zone, double a, double b, double value_a,
                         double value_b, int depth, Crossings *list)
{
    const int inside_a = zone_contains(zone, value_a), inside_b = zone_contains(zone, value_b);
    Quartic q;
    shifted(p, a, b, &q);
    double bern[5], low, high;
    bernstein(&q, bern);
    range_of(bern, &low, &high);
    if (zone.edge < lesser(low, lesser(value_a, value_b)) || zone.edge > greater(high, greater(value_a, value_b)))
        return;   /* the edge is out of reach: membership is that of both ends */
    if (monotone(bern)) {
        if (inside_a != inside_b) add_crossing(list, a + (b - a) * monotone_root(&q, zone.edge));
        return;
    }
    const double middle = 0.5 * (a + b);
    const int flat = high - low <= FLAT * (fabs(low) + fabs(high) + fabs(zone.edge));
    if (flat || depth >= MAX_DEPTH || list->splits <= 0 || middle <= a || middle >= b) {
        if (inside_a != inside_b) add_crossing(list, middle);
        return;
    }
    list->splits--;
    const double value_middle = quartic_value(p, middle);
    crossings_on(p, zone, a, middle, value_a, value_middle, depth + 1, list);
    crossings_on(p, zone, middle, b, value_middle, value_b, depth + 1, list);
}

int quartic_crossings(const QuarticPiece *piece, Zone zone, double value_a, double value_b,
                      double at[QUARTIC_MAX_CROSSINGS])
{
    const double lowest = lesser(piece->low, lesser(value_a, value_b));
    const double highest = greater(piece->high, greater(value_a, value_b));
    if (zone.edge < lowest || zone.edge > highest) return 0;
    Crossings list = {at, 0, MAX_SPLITS};
    crossings_on(&piece->p, zone, piece->a, piece->b, value_a, value_b, 0, &list);
    return list.count;
}

static double minimum_on(const Quartic *p, double a, double b, double best, int depth, int *splits)
{
    Quartic q;
    shifted(p, a, b, &q);
    double bern[5], low, high;
    bernstein(&q, bern);
    range_of(bern, &low, &high);
    if (low >= best - 1e-12 * greater(1.0, fabs(best))) return best;
    best = lesser(best, lesser(bern[0], bern[4]));
    const double middle = 0.5 * (a + b);
    if (monotone(bern) || depth >= MAX_DEPTH || *splits <= 0 || middle <= a || middle >= b) return best;
    --*splits;
    best = minimum_on(p, a, middle, best, depth + 1, splits);
    return minimum_on(p, middle, b, best, depth + 1, splits);
}

double quartic_minimum(const QuarticPiece *piece, double best)
{
    if (piece->low >= best) return best;
    int splits = MAX_SPLITS;
    return minimum_on(&piece->p, piece->a, piece->b, best, 0, &splits);
}
