/* Structures and value references generated from variables.def, shared by all layers. */
#ifndef QUARTERBIKE_VARIABLES_H
#define QUARTERBIKE_VARIABLES_H

/* Value references, one enumerator per variable: VR_k1, VR_y_ground, ... */
typedef enum {
#define REAL_PARAMETER(name, vr, start, unit, bound, description) VR_##name = vr,
#define INTEGER_PARAMETER(name, vr, start, min, max, description) VR_##name = vr,
#define STRING_PARAMETER(name, vr, start, description) VR_##name = vr,
#define REAL_INPUT(name, vr, start, unit, description) VR_##name = vr,
#define REAL_OUTPUT(name, vr, unit, description) VR_##name = vr,
#define INTEGER_OUTPUT(name, vr, description) VR_##name = vr,
#include "variables.def"
    VR_COUNT
} ValueReference;

/* Every numeric parameter, physics and solver settings alike, in SI units. */
typedef struct {
#define REAL_PARAMETER(name, vr, start, unit, bound, description) double name;
#define INTEGER_PARAMETER(name, vr, start, min, max, description) int name;
#include "variables.def"
} Parameters;

/* Every output, as the FMU reports it at the current time. */
typedef struct {
#define REAL_OUTPUT(name, vr, unit, description) double name;
#define INTEGER_OUTPUT(name, vr, description) long name;
#include "variables.def"
} Outputs;

/* Parameters at their start values. */
void parameters_set_defaults(Parameters *p);

/* The bound column of variables.def: what a Real parameter must satisfy besides being
 * finite, the declared min or max included. POSITIVE: >= DBL_MIN; NONNEGATIVE: >= 0;
 * NEGATIVE: <= -DBL_MIN. */
typedef enum { ANY, POSITIVE, NONNEGATIVE, NEGATIVE } Bound;
int within_bound(double value, Bound bound);
const char *bound_text(Bound bound);   /* the whole requirement, finiteness included */

#endif
