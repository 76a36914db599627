#include "variables.h"

void parameters_set_defaults(Parameters *p)
{
#define REAL_PARAMETER(name, vr, start, unit, bound, description) p->name = start;
#define INTEGER_PARAMETER(name, vr, start, min, max, description) p->name = start;
#include "variables.def"
}
