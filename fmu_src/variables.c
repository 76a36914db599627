#include "variables.h"

void parameters_set_defaults(Parameters *p)
{
#define REAL_PARAMETER(name, vr, start, unit, bound, description) p->name = start;
#define INTEGER_PARAMETER(name, vr, start, min, max, description) p->name = start;
#include "variables.def"
}

int within_bound(double value, Bound bound)
{
    switch (bound) {
    case POSITIVE: return value > 0.0;
    case NONNEGATIVE: return value >= 0.0;
    case NEGATIVE: return value < 0.0;
    default: return 1;
    }
}

const char *bound_text(Bound bound)
{
    static const char *const text[] = {"finite", "finite and > 0", "finite and >= 0", "finite and < 0"};
    return text[bound];
}
