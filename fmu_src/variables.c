#include <float.h>

#include "variables.h"

void parameters_set_defaults(Parameters *p)
{
#define REAL_PARAMETER(name, vr, start, unit, bound, description) p->name = start;
#define INTEGER_PARAMETER(name, vr, start, min, max, description) p->name = start;
#include "variables.def"
}

/* The bounds exactly as modelDescription.xml declares them (build_fmu.py _BOUNDS), bound
 * values included: a positive parameter's min is DBL_MIN, the smallest positive normal
 * double, so zero is excluded by a declared minimum (a subnormal minimum could not be
 * read back by every XML reader's strtod, which reports underflow for it). */
int within_bound(double value, Bound bound)
{
    switch (bound) {
    case POSITIVE: return value >= DBL_MIN;
    case NONNEGATIVE: return value >= 0.0;
    case NEGATIVE: return value <= -DBL_MIN;
    default: return 1;
    }
}

const char *bound_text(Bound bound)
{
    static const char *const text[] = {
        "finite",
        "finite and >= its min 2.2250738585072014e-308 (> 0)",
        "finite and >= its min 0",
        "finite and <= its max -2.2250738585072014e-308 (< 0)"};
    return text[bound];
}
