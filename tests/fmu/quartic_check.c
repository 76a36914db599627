/*
 * Checks of fmu_src/quartic.c against brute force, for test_quartic.py: quartic_crossings
 * on random quartics and edges (counts and positions against a dense sampling, and against
 * quartics built from known roots), the parity rule, polynomials that hug an edge (the split
 * budget must end the search at once), double roots touching an edge, and quartic_minimum
 * against a dense sampling refined by golden sections.
 * Usage: quartic_check TRIALS. Prints one line per check, "name: cases N ... failures F", and
 * a last line "failures F"; exit status 0 when F is 0. quartic_check touch: a touch of the
 * edge within rounding followed by crossings in the same piece (a known limitation).
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "quartic.h"

static long failures = 0;

#define CHECK(condition, ...)                                                       \
    do {                                                                            \
        if (!(condition)) {                                                         \
            if (failures < 20) {                                                    \
                fprintf(stderr, "line %d: %s is false: ", __LINE__, #condition);    \
                fprintf(stderr, __VA_ARGS__);                                       \
                fputc('\n', stderr);                                                \
            }                                                                       \
            failures++;                                                             \
        }                                                                           \
    } while (0)

/* ---- A seeded generator (xorshift64*) --------------------------------------------------- */

static uint64_t state = 0x9E3779B97F4A7C15u;

static double uniform(double low, double high)
{
    state ^= state >> 12;
    state ^= state << 25;
    state ^= state >> 27;
    const double unit = (double)((state * 0x2545F4914F6CDD1Du) >> 11) * 0x1.0p-53;
    return low + (high - low) * unit;
}

static const Zone *random_zone(double edge, Zone *zone)
{
    static const ZoneSide SIDES[] = {ZONE_AT_OR_BELOW, ZONE_AT_OR_ABOVE, ZONE_ABOVE};
    zone->edge = edge;
    zone->side = SIDES[(int)uniform(0.0, 3.0) % 3];
    return zone;
}

static double seconds_since(clock_t start)
{
    return (double)(clock() - start) / CLOCKS_PER_SEC;
}

/* ---- Brute force -------------------------------------------------------------------------- */

enum { CELLS = 1 << 14 };

/* Where membership changes along CELLS equal cells of [a, b] (the ends' membership from
 * value_a, value_b as quartic_crossings takes them): the cells' indices into cell[], their
 * count returned. *closest gets the smallest |p - edge| at a sampled interior extremum of p,
 * where a tangency or two crossings within a cell could hide. */
static int sampled_crossings(const Quartic *p, Zone zone, double a, double b, double value_a,
                             double value_b, int cell[], int most, double *closest)
{
    int count = 0;
    double previous = value_a, before = NAN;
    int inside = zone_contains(zone, value_a);
    *closest = INFINITY;
    for (int i = 1; i <= CELLS; i++) {
        const double value = i == CELLS ? value_b : quartic_value(p, a + (b - a) * ((double)i / CELLS));
        if (i >= 2 && (value - previous) * (previous - before) <= 0.0)
            *closest = lesser(*closest, fabs(previous - zone.edge));
        const int now = zone_contains(zone, value);
        if (now != inside) {
            if (count < most) cell[count] = i - 1;
            count++;
        }
        inside = now;
        before = previous;
        previous = value;
    }
    return count;
}

/* The smallest value of p on [a, b]: the least sample, refined by golden sections around
 * every sampled local minimum. */
static double sampled_minimum(const Quartic *p, double a, double b)
{
    const double width = (b - a) / CELLS;
    double best = lesser(quartic_value(p, a), quartic_value(p, b));
    double left = quartic_value(p, a), middle = quartic_value(p, a + width);
    for (int i = 1; i < CELLS; i++) {
        const double right = quartic_value(p, a + (i + 1) * width);
        if (middle <= left && middle <= right) {
            double lo = a + (i - 1) * width, hi = a + (i + 1) * width;
            for (int k = 0; k < 200 && hi - lo > 0.0; k++) {
                const double x1 = hi - 0.6180339887498949 * (hi - lo), x2 = lo + 0.6180339887498949 * (hi - lo);
                if (quartic_value(p, x1) <= quartic_value(p, x2)) hi = x2;
                else lo = x1;
                if (!(x1 < x2)) break;
            }
            best = lesser(best, quartic_value(p, 0.5 * (lo + hi)));
            best = lesser(best, middle);
        }
        left = middle;
        middle = right;
    }
    return best;
}

static void random_quartic(Quartic *p, double scale)
{
    for (int k = 0; k < 5; k++) p->c[k] = uniform(-scale, scale);
}

/* The piece [a, b] of [0, 1] a random draw picks: the whole step, or a part of it (a piece
 * of the ground). */
static void random_piece(double *a, double *b)
{
    if (uniform(0.0, 1.0) < 0.4) {
        *a = 0.0, *b = 1.0;
        return;
    }
    const double u = uniform(0.0, 1.0), v = uniform(0.0, 1.0);
    *a = lesser(u, v), *b = greater(u, v);
    if (*b - *a < 1e-3) *b = lesser(1.0, *a + 1e-3);
}

/* The crossings of piece: sorted, inside [a, b], of the parity of the ends' memberships. */
static int checked_crossings(const QuarticPiece *piece, Zone zone, double value_a, double value_b,
                             double at[QUARTIC_MAX_CROSSINGS])
{
    const int count = quartic_crossings(piece, zone, value_a, value_b, at);
    CHECK(count >= 0 && count <= QUARTIC_MAX_CROSSINGS, "count %d", count);
    CHECK(count % 2 == (zone_contains(zone, value_a) != zone_contains(zone, value_b)),
          "count %d, inside at a %d, at b %d", count, zone_contains(zone, value_a), zone_contains(zone, value_b));
    for (int i = 0; i < count && i < QUARTIC_MAX_CROSSINGS; i++) {
        CHECK(at[i] >= piece->a && at[i] <= piece->b, "crossing %.17g outside [%.17g, %.17g]", at[i], piece->a,
              piece->b);
        if (i) CHECK(at[i] >= at[i - 1], "crossings out of order: %.17g after %.17g", at[i], at[i - 1]);
    }
    return count;
}

/* A random quartic (coefficients of either scale) on a random piece of [0, 1]. */
static void random_case(Quartic *p, double *a, double *b, QuarticPiece *piece)
{
    random_quartic(p, uniform(0.0, 1.0) < 0.5 ? 1.0 : 50.0);
    random_piece(a, b);
    quartic_piece(p, *a, *b, piece);
}


/* Random quartics and edges against the dense sampling: equal counts and each crossing in
 * its cell wherever no extremum comes within 1e-7 of the edge (there a sampling misses a
 * tangency or two crossings in a cell: only the parity is checked). */
static void random_against_sampling(int trials)
{
    long cases = 0, ambiguous = 0, crossings = 0, failed_before = failures;
    for (int trial = 0; trial < trials; trial++) {
        Quartic p;
        double a, b;
        QuarticPiece piece;
        random_case(&p, &a, &b, &piece);
        const double value_a = quartic_value(&p, a), value_b = quartic_value(&p, b);
        /* an edge the piece reaches (a value inside it), one at an end, or anywhere near */
        const double pick = uniform(0.0, 1.0);
        const double edge = pick < 0.6 ? quartic_value(&p, uniform(a, b))
                          : pick < 0.7 ? value_a : pick < 0.8 ? value_b
                          : uniform(piece.low - 1.0, piece.high + 1.0);
        Zone zone;
        random_zone(edge, &zone);
        double at[QUARTIC_MAX_CROSSINGS], closest;
        int cell[QUARTIC_MAX_CROSSINGS];
        const int count = checked_crossings(&piece, zone, value_a, value_b, at);
        const int expected = sampled_crossings(&p, zone, a, b, value_a, value_b, cell, QUARTIC_MAX_CROSSINGS,
                                               &closest);
        cases++;
        if (closest < 1e-7) {
            ambiguous++;
            continue;
        }
        CHECK(count == expected, "trial %d: %d crossings, the sampling finds %d (edge %.17g, [%g, %g])", trial,
              count, expected, edge, a, b);
        if (count != expected) continue;
        crossings += count;
        const double width = (b - a) / CELLS;
        for (int i = 0; i < count; i++) {
            const double low = a + cell[i] * width, high = a + (cell[i] + 1) * width;
            CHECK(at[i] >= low - 1e-12 && at[i] <= high + 1e-12, "trial %d: crossing %d at %.17g, the sampling's "
                  "cell is [%.17g, %.17g]", trial, i, at[i], low, high);
        }
    }
    printf("random quartics against a sampling: cases %ld ambiguous %ld crossings %ld failures %ld\n", cases,
           ambiguous, crossings, failures - failed_before);
}

/* p = edge + scale * (x - r1)(x - r2)(x - r3)(x - r4), with roots drawn apart: the crossings
 * are the roots inside the piece, to 1e-9. Complex pairs ((x - u)^2 + v^2) replace some. */
static void known_roots(int trials)
{
    long cases = 0, crossings = 0, failed_before = failures;
    for (int trial = 0; trial < trials; trial++) {
        double roots[4];
        int real = 0;
        double poly[5] = {1.0, 0.0, 0.0, 0.0, 0.0};   /* monomial coefficients, built factor by factor */
        int degree = 0;
        for (int factor = 0; factor < 4;) {
            double quadratic[3] = {0.0, 0.0, 0.0};
            int order;
            if (factor <= 2 && uniform(0.0, 1.0) < 0.25) {           /* a complex pair */
                const double u = uniform(-0.5, 1.5), v = uniform(0.05, 1.0);
                quadratic[0] = u * u + v * v, quadratic[1] = -2.0 * u, quadratic[2] = 1.0;
                order = 2;
            } else {
                double r;
                int apart;
                int tries = 0;
                do {   /* at least 0.01 from the other roots and from the piece's ends */
                    r = uniform(-0.5, 1.5);
                    apart = 1;
                    for (int k = 0; k < real; k++) apart &= fabs(r - roots[k]) > 0.01;
                } while (!apart && ++tries < 100);
                roots[real++] = r;
                quadratic[0] = -r, quadratic[1] = 1.0;
                order = 1;
            }
            double next[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
            for (int i = 0; i <= degree; i++)
                for (int j = 0; j <= order; j++) next[i + j] += poly[i] * quadratic[j];
            degree += order;
            factor += order;
            for (int k = 0; k < 5; k++) poly[k] = next[k];
        }
        const double scale = uniform(0.5, 20.0) * (uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0);
        const double edge = uniform(-2.0, 2.0);
        Quartic p = {{edge + scale * poly[0], scale * poly[1], scale * poly[2], scale * poly[3], scale * poly[4]}};
        double a, b;
        random_piece(&a, &b);
        int inside_roots = 0;
        double expected[4];
        int too_close = 0;
        for (int k = 0; k < real; k++) {
            too_close |= fabs(roots[k] - a) < 1e-6 || fabs(roots[k] - b) < 1e-6;
            if (roots[k] > a && roots[k] < b) expected[inside_roots++] = roots[k];
        }
        if (too_close) continue;
        for (int i = 1; i < inside_roots; i++)      /* sort */
            for (int j = i; j > 0 && expected[j] < expected[j - 1]; j--) {
                const double swap = expected[j];
                expected[j] = expected[j - 1], expected[j - 1] = swap;
            }
        QuarticPiece piece;
        quartic_piece(&p, a, b, &piece);
        Zone zone;
        random_zone(edge, &zone);
        double at[QUARTIC_MAX_CROSSINGS];
        const int count = checked_crossings(&piece, zone, quartic_value(&p, a), quartic_value(&p, b), at);
        cases++;
        CHECK(count == inside_roots, "trial %d: %d crossings, %d roots inside [%g, %g]", trial, count, inside_roots,
              a, b);
        if (count != inside_roots) continue;
        crossings += count;
        for (int i = 0; i < count; i++)
            CHECK(fabs(at[i] - expected[i]) < 1e-9, "trial %d: crossing %.17g, root %.17g", trial, at[i],
                  expected[i]);
        /* between crossings membership alternates, as the parts of the piece say */
        int inside = zone_contains(zone, quartic_value(&p, a));
        for (int i = 0; i <= count; i++) {
            const double from = i ? at[i - 1] : a, to = i < count ? at[i] : b;
            CHECK(zone_contains(zone, quartic_value(&p, 0.5 * (from + to))) == inside,
                  "trial %d: the part [%.17g, %.17g] is not %s the zone", trial, from, to, inside ? "in" : "out of");
            inside = !inside;
        }
    }
    printf("quartics of known roots: cases %ld crossings %ld failures %ld\n", cases, crossings,
           failures - failed_before);
}

/* The memberships at the ends are the caller's (carried from the neighbouring piece), not
 * p's own: the count's parity follows them even where p's end value is on the other side. */
static void parity_rule(void)
{
    long cases = 0, failed_before = failures;
    const ZoneSide sides[] = {ZONE_AT_OR_BELOW, ZONE_AT_OR_ABOVE, ZONE_ABOVE};
    /* p rises through 0.5 at x = 0.3 (and only there on [0, 1]) */
    const Quartic rising = {{-0.3, 1.0, 0.0, 0.0, 0.0}};
    const Quartic edge_at_a = {{0.0, 1.0, -0.5, 0.0, 0.0}};   /* on the edge 0 at a = 0 */
    QuarticPiece piece;
    double at[QUARTIC_MAX_CROSSINGS];
    for (int s = 0; s < 3; s++) {
        const Zone zone = {0.0, sides[s]};
        quartic_piece(&rising, 0.0, 1.0, &piece);
        const double ends[] = {-0.3, -1e-300, 0.0, 1e-300, 0.7};
        for (int i = 0; i < 5; i++)
            for (int j = 0; j < 5; j++) {
                checked_crossings(&piece, zone, ends[i], ends[j], at);
                cases++;
            }
        /* on the edge at a: the end's membership decides whether it is a crossing */
        quartic_piece(&edge_at_a, 0.0, 1.0, &piece);
        const int count = checked_crossings(&piece, zone, 0.0, quartic_value(&edge_at_a, 1.0), at);
        CHECK(count <= 1 && (count == 0 || at[0] < 1e-12), "%d crossings, the first at %g", count, at[0]);
        cases++;
    }
    printf("parity rule: cases %ld failures %ld\n", cases, failures - failed_before);
}

/* Constants exactly on the edge, and polynomials within rounding of it, in every zone and
 * with either end's membership: the search must end at once (the split budget) with a count
 * of the right parity. */
static void hugging_the_edge(void)
{
    long cases = 0, failed_before = failures;
    const ZoneSide sides[] = {ZONE_AT_OR_BELOW, ZONE_AT_OR_ABOVE, ZONE_ABOVE};
    const double edges[] = {0.0, 1.0, -1.0, 0.1};
    const clock_t start = clock();
    for (int repeat = 0; repeat < 20; repeat++)
        for (int e = 0; e < 4; e++)
            for (int s = 0; s < 3; s++) {
                const double edge = edges[e];
                const Zone zone = {edge, sides[s]};
                const Quartic hugging[] = {
                    {{edge, 0.0, 0.0, 0.0, 0.0}},
                    {{edge, 1e-300, -1e-300, 0.0, 0.0}},
                    {{edge, DBL_EPSILON, -3.0 * DBL_EPSILON, 2.0 * DBL_EPSILON, 0.0}},
                    {{edge, 0.0, 0.0, 0.0, 1e-17}},
                };
                for (int h = 0; h < 4; h++) {
                    const double below = nextafter(edge, -INFINITY), above = nextafter(edge, INFINITY);
                    const double ends[] = {edge, below, above};
                    for (int i = 0; i < 3; i++)
                        for (int j = 0; j < 3; j++) {
                            QuarticPiece piece;
                            quartic_piece(&hugging[h], 0.0, 1.0, &piece);
                            double at[QUARTIC_MAX_CROSSINGS];
                            checked_crossings(&piece, zone, ends[i], ends[j], at);
                            CHECK(quartic_minimum(&piece, INFINITY) >= below, "minimum below the edge %g", edge);
                            cases++;
                        }
                }
            }
    const double elapsed = seconds_since(start);
    printf("hugging the edge: cases %ld seconds %.3f per case %.3g failures %ld\n", cases, elapsed,
           elapsed / cases, failures - failed_before);
}

/* edge + scale (x - r)^2 (x - s)(x - t) with s, t outside the piece: p touches the edge at
 * r and stays on one side. An even count, and any crossings within 1e-6 of r (rounding may
 * dip p across the edge around r). */
static void double_roots(int trials)
{
    long cases = 0, pairs = 0, failed_before = failures;
    for (int trial = 0; trial < trials; trial++) {
        const double r = uniform(0.05, 0.95), s = uniform(-3.0, -0.1), t = uniform(1.1, 4.0);
        const double scale = uniform(0.5, 20.0) * (uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0);
        const double edge = trial % 4 == 0 ? 0.0 : uniform(-2.0, 2.0);
        /* (x - r)^2 = x^2 - 2 r x + r^2; (x - s)(x - t) = x^2 - (s + t) x + s t */
        const double q[3] = {r * r, -2.0 * r, 1.0}, w[3] = {s * t, -(s + t), 1.0};
        double poly[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) poly[i + j] += q[i] * w[j];
        Quartic p = {{edge + scale * poly[0], scale * poly[1], scale * poly[2], scale * poly[3], scale * poly[4]}};
        const ZoneSide sides[] = {ZONE_AT_OR_BELOW, ZONE_AT_OR_ABOVE, ZONE_ABOVE};
        for (int side = 0; side < 3; side++) {
            const Zone zone = {edge, sides[side]};
            QuarticPiece piece;
            quartic_piece(&p, 0.0, 1.0, &piece);
            double at[QUARTIC_MAX_CROSSINGS];
            const int count = checked_crossings(&piece, zone, quartic_value(&p, 0.0), quartic_value(&p, 1.0), at);
            cases++;
            CHECK(count % 2 == 0, "trial %d: %d crossings of a touching double root", trial, count);
            pairs += count / 2;
            /* rounding spreads the touch over about sqrt(1e-16 / scale) */
            for (int i = 0; i < count; i++)
                CHECK(fabs(at[i] - r) < 1e-6, "trial %d: crossing at %.17g, the double root at %.17g", trial, at[i], r);
        }
    }
    /* the exact touch: (x - 1/2)^2 on the edge 0 */
    const Quartic exact = {{0.25, -1.0, 1.0, 0.0, 0.0}};
    QuarticPiece piece;
    quartic_piece(&exact, 0.0, 1.0, &piece);
    for (int side = 0; side < 3; side++) {
        const Zone zone = {0.0, (ZoneSide)side};
        double at[QUARTIC_MAX_CROSSINGS];
        const int count = checked_crossings(&piece, zone, 0.25, 0.25, at);
        CHECK(count == 0 || (count == 2 && fabs(at[0] - 0.5) < 1e-7 && fabs(at[1] - 0.5) < 1e-7),
              "the exact touch: %d crossings", count);
        cases++;
    }
    printf("double roots: cases %ld pairs %ld failures %ld\n", cases, pairs, failures - failed_before);
}

/* quartic_minimum against the refined sampling: within 1e-11 of the value's scale, never
 * below the true minimum (beyond rounding), and min(best, ...) of the best given. */
static void minima(int trials)
{
    long cases = 0, failed_before = failures;
    double worst = 0.0;
    for (int trial = 0; trial < trials; trial++) {
        Quartic p;
        double a, b;
        QuarticPiece piece;
        random_case(&p, &a, &b, &piece);
        const double truth = sampled_minimum(&p, a, b);
        const double found = quartic_minimum(&piece, INFINITY);
        const double tolerance = 1e-11 * greater(1.0, fabs(truth));
        CHECK(fabs(found - truth) <= tolerance, "trial %d: minimum %.17g, the sampling's %.17g", trial, found, truth);
        worst = greater(worst, fabs(found - truth) / greater(1.0, fabs(truth)));
        CHECK(piece.low <= truth + tolerance && piece.high >= truth - tolerance, "trial %d: range [%g, %g] misses %g",
              trial, piece.low, piece.high, truth);
        /* a best already lower is kept; a higher one is replaced */
        CHECK(quartic_minimum(&piece, truth - 1.0) == truth - 1.0, "trial %d: a lower best was not kept", trial);
        const double higher = quartic_minimum(&piece, truth + 1.0);
        CHECK(fabs(higher - truth) <= tolerance, "trial %d: %.17g from a higher best, %.17g", trial, higher, truth);
        cases++;
    }
    printf("minima: cases %ld worst %.3g failures %ld\n", cases, worst, failures - failed_before);
}

/* A touch at 0.2 within rounding of the edge, and two plain crossings at 0.8 and 0.9 where
 * p is not monotone: the search spends its one budget of splits (or its list) on the touch,
 * and the crossings at 0.8 and 0.9 must still be found. */
static int touch_then_crossings(void)
{
    const double edges[] = {0.0, 1.0, -1.0, 0.3};
    const double roots[4] = {0.2, 0.2, 0.8, 0.9};
    int lost = 0;
    for (int e = 0; e < 4; e++)
        for (int s = 0; s < 2; s++) {
            double poly[5] = {1.0, 0.0, 0.0, 0.0, 0.0};
            for (int k = 0; k < 4; k++)
                for (int i = k + 1; i >= 0; i--) poly[i] = (i ? poly[i - 1] : 0.0) - roots[k] * poly[i];
            const double scale = s ? -1.0 : 1.0;
            Quartic p = {{edges[e] + scale * poly[0], scale * poly[1], scale * poly[2], scale * poly[3],
                          scale * poly[4]}};
            QuarticPiece piece;
            quartic_piece(&p, 0.0, 1.0, &piece);
            const Zone zone = {edges[e], ZONE_AT_OR_BELOW};
            double at[QUARTIC_MAX_CROSSINGS];
            const int count = quartic_crossings(&piece, zone, quartic_value(&p, 0.0), quartic_value(&p, 1.0), at);
            int found = 0;
            for (int i = 0; i < count; i++) found += fabs(at[i] - 0.8) < 1e-9 || fabs(at[i] - 0.9) < 1e-9;
            printf("touch at 0.2 on the edge %g, scale %g: %d crossings, %d of 0.8 and 0.9:", edges[e], scale, count,
                   found);
            for (int i = 0; i < count; i++) printf(" %.9f", at[i]);
            printf("\n");
            lost += found != 2;
        }
    printf("failures %d\n", lost);
    return lost ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc == 2 && argv[1][0] == 't') return touch_then_crossings();
    if (argc != 2) {
        fprintf(stderr, "usage: %s TRIALS | touch\n", argv[0]);
        return 2;
    }
    const int trials = atoi(argv[1]);
    random_against_sampling(trials);
    known_roots(trials);
    parity_rule();
    hugging_the_edge();
    double_roots(trials);
    minima(trials / 4);
    printf("failures %ld\n", failures);
    return failures ? 1 : 0;
}
