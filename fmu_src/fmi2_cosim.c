/*
 * FMI 2.0 Co-Simulation layer of QuarterBike: instance life cycle, state machine,
 * argument checks, logging and variable access. The physics lives in model.c, the
 * integrator in dopri5.c, the terrain table in terrain_table.c, and simulation.c
 * joins them; this file only translates FMI calls into those.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_state.h"
#include "guid.h"
#include "resource_uri.h"
#include "simulation.h"

/* ---- Instance --------------------------------------------------------------------- */

/* Phases and the Snapshot that fmi2GetFMUstate saves are in fmu_state.h. */

typedef enum { LOG_WARNING, LOG_DISCARD, LOG_ERROR, LOG_CATEGORIES } LogCategory;
static const char *const category_names[LOG_CATEGORIES] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError"};

typedef struct {
    fmi2CallbackFunctions callbacks;
    char *name;
    char *resource_dir;         /* local path of the FMU's resources, or NULL */
    int log_enabled[LOG_CATEGORIES];
    Snapshot s;
#define STRING_PARAMETER(field, vr, start, description) char *field;
#include "variables.def"
    char *table_path;           /* resolved path of the loaded table, NULL if none */
    TerrainTable table;
    TerrainFileStamp table_stamp; /* the file version table was parsed from */
    int warned_table_end;
} Instance;

/* ---- Logging and memory ------------------------------------------------------------ */

/* Errors and discards always reach the logger; warnings only when logging is on. */
static void log_message(Instance *in, fmi2Status status, LogCategory category, const char *format, ...)
{
    if (!in->callbacks.logger) return;
    if (category == LOG_WARNING && !in->log_enabled[category]) return;
    char text[1024], escaped[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* The message is passed as the format itself, so that loggers that cannot read
     * variadic arguments still see the text: escape '%'; '#' starts a variable
     * reference in FMI log messages: double it too. */
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '#' || text[i] == '%') escaped[j++] = text[i];
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    in->callbacks.logger(in->callbacks.componentEnvironment, in->name, status,
                         category_names[category], escaped);
}

static char *copy_string(Instance *in, const char *text)
{
    char *copy = in->callbacks.allocateMemory(strlen(text) + 1, 1);
    if (copy) strcpy(copy, text);
    return copy;
}

static void release(Instance *in, void *pointer)
{
    if (pointer) in->callbacks.freeMemory(pointer);
}

/* ---- Checks ------------------------------------------------------------------------ */

static int bad_phase(Instance *in, const char *function, int allowed)
{
    if (in->s.phase & allowed) return 0;
    log_message(in, fmi2Error, LOG_ERROR, "%s must not be called in the current state (phase %d)",
                function, (int)in->s.phase);
    return 1;
}

/* Common entry check: non-null instance, allowed phase, non-null arrays when n > 0. */
#define ENTER(function, allowed, ...)                                                     \
    Instance *in = (Instance *)c;                                                        \
    if (!in) return fmi2Error;                                                           \
    if (bad_phase(in, function, allowed)) return fmi2Error;                             \
    do {                                                                                 \
        const void *arrays[] = {__VA_ARGS__};                                            \
        for (size_t a = 0; a < sizeof arrays / sizeof arrays[0]; a++)                     \
            if (nvr > 0 && !arrays[a]) {                                                 \
                log_message(in, fmi2Error, LOG_ERROR, "%s: null array argument", function); \
                return fmi2Error;                                                        \
            }                                                                            \
    } while (0)

static fmi2Status unknown_reference(Instance *in, const char *function, fmi2ValueReference vr)
{
    log_message(in, fmi2Error, LOG_ERROR, "%s: value reference %u is not a variable of this type "
                "that may be accessed here", function, vr);
    return fmi2Error;
}

/* ---- Starting a run ---------------------------------------------------------------- */

static int is_absolute_path(const char *path)
{
#ifdef _WIN32
    return path[0] == '\\' || path[0] == '/' || (path[0] && path[1] == ':');
#else
    return path[0] == '/';
#endif
}

/* Set resource_dir from the resource location. A URI of another scheme (or none) leaves
 * no resource directory, as relative terrain files then say; a malformed file URI is
 * an error, since a wrongly decoded directory would fail later and less clearly. */
static int set_resource_dir(Instance *in, const char *uri)
{
    switch (resource_uri_to_path(uri, in->callbacks.allocateMemory, &in->resource_dir)) {
    case RESOURCE_URI_OK:
    case RESOURCE_URI_NOT_FILE:
        return 1;
    case RESOURCE_URI_MALFORMED:
        log_message(in, fmi2Error, LOG_ERROR, "fmi2Instantiate: resource location '%s' is not a "
                    "valid file URI: each '%%' must be followed by two hex digits (not %%00); "
                    "escape a literal '%%' as %%25", uri);
        return 0;
    default:
        return 0;
    }
}

/* Whether path names the loaded table, unchanged on disk since it was parsed: one stat()
 * per start, so the 20 runs of a design point parse the table once. */
static int table_is_current(Instance *in, const char *path)
{
    TerrainFileStamp now;
    return in->table_path && strcmp(in->table_path, path) == 0
           && terrain_file_stamp(path, &now) == 0 && terrain_file_stamps_equal(&now, &in->table_stamp);
}

/* Load the table that terrain_file names, unless it is the one already loaded. */
static fmi2Status load_terrain(Instance *in)
{
    const char *name = in->terrain_file;
    if (name[0] == '\0') {
        in->s.sim.table = NULL;
        return fmi2OK;
    }
    if (!is_absolute_path(name) && !in->resource_dir) {
        log_message(in, fmi2Error, LOG_ERROR, "terrain_file '%s' is relative but the FMU was "
                    "instantiated without a resource location; give an absolute path", name);
        return fmi2Error;
    }
    const size_t size = strlen(name) + (in->resource_dir ? strlen(in->resource_dir) : 0) + 2;
    char *path = in->callbacks.allocateMemory(size, 1);
    if (!path) return fmi2Error;
    if (is_absolute_path(name)) snprintf(path, size, "%s", name);
    else snprintf(path, size, "%s/%s", in->resource_dir, name);

    if (table_is_current(in, path)) {
        release(in, path);
    } else {
        char problem[1024];
        terrain_table_free(&in->table, in->callbacks.freeMemory);
        release(in, in->table_path);
        in->table_path = NULL;
        if (terrain_table_load(&in->table, path, in->callbacks.allocateMemory,
                               in->callbacks.freeMemory, &in->table_stamp, problem, sizeof problem)) {
            log_message(in, fmi2Error, LOG_ERROR, "%s", problem);
            release(in, path);
            in->s.sim.table = NULL;
            return fmi2Error;
        }
        in->table_path = path;
        in->warned_table_end = 0;
    }
    in->s.sim.table = &in->table;
    in->s.sim.table_cursor = 0;
    return fmi2OK;
}

/* Compute the initial state for the current parameters, once per parameter change. */
static fmi2Status ensure_started(Instance *in)
{
    if (in->s.started) return fmi2OK;
    if (load_terrain(in) != fmi2OK) return fmi2Error;
    const char *problem = simulation_start(&in->s.sim, in->s.start_time);
    if (problem) {
        log_message(in, fmi2Error, LOG_ERROR, "cannot start: %s", problem);
        return fmi2Error;
    }
    in->s.started = 1;
    return fmi2OK;
}

/* Start values of everything a user can set. */
static fmi2Status set_start_values(Instance *in)
{
    memset(&in->s, 0, sizeof in->s);
    parameters_set_defaults(&in->s.sim.p);
#define DEFAULT_EXPERIMENT(start, stop, tolerance, step) in->s.sim.rtol = tolerance; in->s.start_time = start;
#define REAL_INPUT(name, vr, start, unit, description) in->s.sim.y_ground = start;
#include "variables.def"
    in->s.phase = PHASE_INSTANTIATED;
    release(in, in->terrain_file);
    in->terrain_file = NULL;
#define STRING_PARAMETER(field, vr, start, description) in->field = copy_string(in, start);
#include "variables.def"
    return in->terrain_file ? fmi2OK : fmi2Error;
}

/* ---- Life cycle -------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    const char *name = instanceName ? instanceName : "";
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, QUARTERBIKE_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              fmuType != fmi2CoSimulation
                                  ? "QuarterBike supports Co-Simulation only"
                                  : "GUID does not match this binary's modelDescription.xml");
        return NULL;
    }
    Instance *in = functions->allocateMemory(1, sizeof(Instance));
    if (!in) return NULL;
    in->callbacks = *functions;
    for (int i = 0; i < LOG_CATEGORIES; i++) in->log_enabled[i] = loggingOn ? 1 : 0;
    in->name = copy_string(in, name);
    if (!in->name || !set_resource_dir(in, fmuResourceLocation) || set_start_values(in) != fmi2OK) {
        fmi2FreeInstance(in);
        return NULL;
    }
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (!in) return;
    terrain_table_free(&in->table, in->callbacks.freeMemory);
    release(in, in->table_path);
    release(in, in->terrain_file);
    release(in, in->resource_dir);
    release(in, in->name);
    in->callbacks.freeMemory(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    const size_t nvr = nCategories;
    ENTER("fmi2SetDebugLogging", ANY_PHASE, categories);
    if (nCategories == 0) {
        for (int i = 0; i < LOG_CATEGORIES; i++) in->log_enabled[i] = loggingOn ? 1 : 0;
        return fmi2OK;
    }
    for (size_t k = 0; k < nCategories; k++) {
        int found = 0;
        for (int i = 0; i < LOG_CATEGORIES; i++) {
            if (categories[k] && strcmp(categories[k], category_names[i]) == 0) {
                in->log_enabled[i] = loggingOn ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            log_message(in, fmi2Error, LOG_ERROR, "fmi2SetDebugLogging: unknown category '%s'",
                        categories[k] ? categories[k] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    const size_t nvr = 0;
    ENTER("fmi2SetupExperiment", PHASE_INSTANTIATED, NULL);
    (void)stopTimeDefined;
    (void)stopTime;
    if (toleranceDefined && !(isfinite(tolerance) && tolerance > 0.0 && tolerance < 1.0)) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2SetupExperiment: tolerance %g must be in (0, 1)", tolerance);
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2SetupExperiment: start time must be finite");
        return fmi2Error;
    }
    if (toleranceDefined) in->s.sim.rtol = tolerance;
    in->s.start_time = startTime;
    in->s.started = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    const size_t nvr = 0;
    ENTER("fmi2EnterInitializationMode", PHASE_INSTANTIATED, NULL);
    in->s.phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    const size_t nvr = 0;
    ENTER("fmi2ExitInitializationMode", PHASE_INITIALIZATION, NULL);
    if (ensure_started(in) != fmi2OK) {
        in->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    in->s.phase = PHASE_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    const size_t nvr = 0;
    ENTER("fmi2Terminate", PHASE_STEP_COMPLETE | PHASE_STEP_FAILED, NULL);
    in->s.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    const size_t nvr = 0;
    ENTER("fmi2Reset", ANY_PHASE, NULL);
    return set_start_values(in);
}

/* ---- Variable access --------------------------------------------------------------- */

static fmi2Status set_real_parameter(Instance *in, const char *name, Bound bound, double *field,
                                     double value)
{
    if (!isfinite(value) || !within_bound(value, bound)) {
        log_message(in, fmi2Error, LOG_ERROR, "parameter %s = %g rejected: it must be %s",
                    name, value, bound_text(bound));
        return fmi2Error;
    }
    *field = value;
    in->s.started = 0;
    return fmi2OK;
}

static fmi2Status set_ground_input(Instance *in, double value)
{
    if (!isfinite(value)) {
        log_message(in, fmi2Error, LOG_ERROR, "input y_ground = %g rejected: it must be finite", value);
        return fmi2Error;
    }
    simulation_set_ground_input(&in->s.sim, value);
    if (in->s.phase & BEFORE_START) in->s.started = 0;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    ENTER("fmi2SetReal", BEFORE_START | PHASE_STEP_COMPLETE, vr, value);
    for (size_t i = 0; i < nvr; i++) {
        fmi2Status status;
        switch (vr[i]) {
#define REAL_PARAMETER(name, ref, start, unit, bound, description)                         \
        case ref:                                                                            \
            if (bad_phase(in, "fmi2SetReal of parameter " #name, BEFORE_START)) return fmi2Error; \
            status = set_real_parameter(in, #name, bound, &in->s.sim.p.name, value[i]);      \
            break;
#define REAL_INPUT(name, ref, start, unit, description) \
        case ref: status = set_ground_input(in, value[i]); break;
#include "variables.def"
        default: return unknown_reference(in, "fmi2SetReal", vr[i]);
        }
        if (status != fmi2OK) return status;
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    ENTER("fmi2GetReal", AFTER_INSTANTIATION, vr, value);
    if (in->s.phase == PHASE_INITIALIZATION && ensure_started(in) != fmi2OK) return fmi2Error;
    Outputs out;
    if (in->s.started) simulation_outputs(&in->s.sim, &out);
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
#define REAL_PARAMETER(name, ref, start, unit, bound, description) \
        case ref: value[i] = in->s.sim.p.name; break;
#define REAL_INPUT(name, ref, start, unit, description) \
        case ref: value[i] = in->s.sim.y_ground; break;
#define REAL_OUTPUT(name, ref, unit, description) \
        case ref: value[i] = in->s.started ? out.name : NAN; break;
#include "variables.def"
        default: return unknown_reference(in, "fmi2GetReal", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    ENTER("fmi2SetInteger", BEFORE_START, vr, value);
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
#define INTEGER_PARAMETER(name, ref, start, min, max, description)                              \
        case ref:                                                                                 \
            if (value[i] < (min) || value[i] > (max)) {                                           \
                log_message(in, fmi2Error, LOG_ERROR, "parameter %s = %d rejected: allowed %d to %d", \
                            #name, (int)value[i], (int)(min), (int)(max));                         \
                return fmi2Error;                                                                 \
            }                                                                                     \
            in->s.sim.p.name = value[i];                                                          \
            break;
#include "variables.def"
        default: return unknown_reference(in, "fmi2SetInteger", vr[i]);
        }
        in->s.started = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    ENTER("fmi2GetInteger", AFTER_INSTANTIATION, vr, value);
    if (in->s.phase == PHASE_INITIALIZATION && ensure_started(in) != fmi2OK) return fmi2Error;
    Outputs out;
    if (in->s.started) simulation_outputs(&in->s.sim, &out);
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
#define INTEGER_PARAMETER(name, ref, start, min, max, description) \
        case ref: value[i] = in->s.sim.p.name; break;
#define INTEGER_OUTPUT(name, ref, description) \
        case ref: value[i] = in->s.started ? (fmi2Integer)out.name : 0; break;
#include "variables.def"
        default: return unknown_reference(in, "fmi2GetInteger", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    ENTER("fmi2SetBoolean", ANY_PHASE, vr, value);
    return nvr ? unknown_reference(in, "fmi2SetBoolean", vr[0]) : fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    ENTER("fmi2GetBoolean", AFTER_INSTANTIATION, vr, value);
    return nvr ? unknown_reference(in, "fmi2GetBoolean", vr[0]) : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ENTER("fmi2SetString", BEFORE_START, vr, value);
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
#define STRING_PARAMETER(field, ref, start, description)                                    \
        case ref: {                                                                         \
            char *copy = copy_string(in, value[i] ? value[i] : "");                        \
            if (!copy) return fmi2Error;                                                    \
            release(in, in->field);                                                         \
            in->field = copy;                                                               \
            break;                                                                          \
        }
#include "variables.def"
        default: return unknown_reference(in, "fmi2SetString", vr[i]);
        }
        in->s.started = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER("fmi2GetString", AFTER_INSTANTIATION, vr, value);
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
#define STRING_PARAMETER(field, ref, start, description) case ref: value[i] = in->field; break;
#include "variables.def"
        default: return unknown_reference(in, "fmi2GetString", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    ENTER("fmi2SetRealInputDerivatives", BEFORE_START | PHASE_STEP_COMPLETE, vr, order, value);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_y_ground) return unknown_reference(in, "fmi2SetRealInputDerivatives", vr[i]);
        if (order[i] < 1 || !isfinite(value[i])) {
            log_message(in, fmi2Error, LOG_ERROR, "fmi2SetRealInputDerivatives: order %d value %g "
                        "rejected (order >= 1, finite value)", (int)order[i], value[i]);
            return fmi2Error;
        }
        /* The input is interpolated linearly: higher derivatives are not used. */
        if (order[i] == 1) simulation_set_ground_slope(&in->s.sim, value[i]);
    }
    if (in->s.phase & BEFORE_START) in->s.started = 0;
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    ENTER("fmi2GetRealOutputDerivatives", AFTER_INSTANTIATION, vr, order, value);
    if (nvr == 0) return fmi2OK;
    log_message(in, fmi2Error, LOG_ERROR, "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    const size_t nvr = 0;
    ENTER("fmi2GetDirectionalDerivative", ANY_PHASE, NULL);
    log_message(in, fmi2Error, LOG_ERROR, "directional derivatives are not provided");
    return fmi2Error;
}

/* ---- Stepping ---------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    const size_t nvr = 0;
    ENTER("fmi2DoStep", PHASE_STEP_COMPLETE, NULL);
    Simulation *sim = &in->s.sim;
    const double t = sim->solver.t;
    if (!isfinite(communicationStepSize) || communicationStepSize <= 0.0) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2DoStep: step size %g must be finite and > 0",
                    communicationStepSize);
        return fmi2Error;
    }
    if (!(fabs(currentCommunicationPoint - t) <= 1e-9 * fmax(1.0, fabs(t)))) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2DoStep: communication point %.17g differs from "
                    "the FMU's time %.17g", currentCommunicationPoint, t);
        return fmi2Error;
    }
    const double t_end = currentCommunicationPoint + communicationStepSize;
    if (sim->table && t_end > in->table.time[in->table.n - 1] && !in->warned_table_end) {
        log_message(in, fmi2Warning, LOG_WARNING, "simulation passes the end of terrain table '%s' "
                    "(%g s): the last height is held", in->table_path, in->table.time[in->table.n - 1]);
        in->warned_table_end = 1;
    }
    const Dopri5Status status = simulation_advance(sim, t_end);
    if (status != DOPRI5_OK) {
        in->s.phase = PHASE_STEP_FAILED;
        log_message(in, fmi2Discard, LOG_DISCARD, "integration stopped at t = %.9g s of %.9g s: %s "
                    "(%ld steps accepted, %ld rejected)", sim->solver.t, t_end,
                    dopri5_status_message(status), sim->solver.n_accepted, sim->solver.n_rejected);
        return fmi2Discard;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    const size_t nvr = 0;
    ENTER("fmi2CancelStep", ANY_PHASE, NULL);
    log_message(in, fmi2Error, LOG_ERROR, "fmi2CancelStep: doStep never runs asynchronously");
    return fmi2Error;
}

/* ---- Status ------------------------------------------------------------------------ */

static fmi2Status status_unavailable(Instance *in, const char *function)
{
    log_message(in, fmi2Discard, LOG_DISCARD, "%s: this status is not available", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    const size_t nvr = 1;
    ENTER("fmi2GetStatus", AFTER_INSTANTIATION, value);
    if (s != fmi2DoStepStatus) return status_unavailable(in, "fmi2GetStatus");
    *value = in->s.phase == PHASE_STEP_FAILED ? fmi2Discard : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    const size_t nvr = 1;
    ENTER("fmi2GetRealStatus", AFTER_INSTANTIATION, value);
    if (s != fmi2LastSuccessfulTime) return status_unavailable(in, "fmi2GetRealStatus");
    *value = in->s.sim.solver.t;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    const size_t nvr = 0;
    ENTER("fmi2GetIntegerStatus", AFTER_INSTANTIATION, NULL);
    return status_unavailable(in, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    const size_t nvr = 1;
    ENTER("fmi2GetBooleanStatus", AFTER_INSTANTIATION, value);
    if (s != fmi2Terminated) return status_unavailable(in, "fmi2GetBooleanStatus");
    /* After a discarded step the slave cannot go on: it asks the master to stop. */
    *value = in->s.phase == PHASE_STEP_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    const size_t nvr = 0;
    ENTER("fmi2GetStringStatus", AFTER_INSTANTIATION, NULL);
    return status_unavailable(in, "fmi2GetStringStatus");
}

/* ---- FMU state --------------------------------------------------------------------- */
/* The format and the checks are in fmu_state.c; here the state meets the instance. */

static const TerrainTable *loaded_table(const Instance *in)
{
    return in->table_path ? &in->table : NULL;
}

static SavedState *new_state(Instance *in, const char *function)
{
    SavedState *saved = in->callbacks.allocateMemory(1, sizeof(SavedState));
    if (!saved) log_message(in, fmi2Error, LOG_ERROR, "%s: out of memory", function);
    return saved;
}

/* The host's pointer as a live state of this instance, or NULL (logged). */
static SavedState *own_state(Instance *in, const char *function, fmi2FMUstate state)
{
    SavedState *saved = state;
    if (saved->magic == FMU_STATE_MAGIC && saved->owner == in) return saved;
    log_message(in, fmi2Error, LOG_ERROR, "%s: %s", function, saved->magic == FMU_STATE_MAGIC
                ? "the FMU state belongs to another instance (serialize and deserialize it to move it)"
                : "not a live FMU state of this instance (freed, or not made by it)");
    return NULL;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    const size_t nvr = 1;
    ENTER("fmi2GetFMUstate", ANY_PHASE, state);
    SavedState *saved = *state ? own_state(in, "fmi2GetFMUstate", *state) : new_state(in, "fmi2GetFMUstate");
    if (!saved) return fmi2Error;
    fmu_state_capture(saved, &in->s, in);
    *state = saved;
    return fmi2OK;
}

/* Validated even though the FMU made it: the host holds the memory meanwhile. */
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    const size_t nvr = 1;
    ENTER("fmi2SetFMUstate", ANY_PHASE, state);
    const SavedState *saved = own_state(in, "fmi2SetFMUstate", state);
    if (!saved) return fmi2Error;
    char problem[512];
    if (fmu_state_validate(saved, problem, sizeof problem)
        || fmu_state_table_matches(&saved->table, loaded_table(in), problem, sizeof problem)) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2SetFMUstate: %s", problem);
        return fmi2Error;
    }
    in->s = saved->snapshot;
    /* The table belongs to the instance; the state only says which one it needs. */
    in->s.sim.table = saved->table.in_use ? &in->table : NULL;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    const size_t nvr = 1;
    ENTER("fmi2FreeFMUstate", ANY_PHASE, state);
    if (!*state) return fmi2OK;
    SavedState *saved = own_state(in, "fmi2FreeFMUstate", *state);
    if (!saved) return fmi2Error;
    saved->magic = 0;   /* a stale copy of the pointer is then refused, while the memory lasts */
    release(in, saved);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    const size_t nvr = 1;
    ENTER("fmi2SerializedFMUstateSize", ANY_PHASE, state, size);
    if (!own_state(in, "fmi2SerializedFMUstateSize", state)) return fmi2Error;
    *size = fmu_state_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    const size_t nvr = 1;
    ENTER("fmi2SerializeFMUstate", ANY_PHASE, state, bytes);
    const SavedState *saved = own_state(in, "fmi2SerializeFMUstate", state);
    if (!saved) return fmi2Error;
    if (size < fmu_state_serialized_size()) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2SerializeFMUstate: buffer of %zu bytes is too "
                    "small (%zu needed)", size, fmu_state_serialized_size());
        return fmi2Error;
    }
    fmu_state_serialize(saved, (uint8_t *)bytes);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    const size_t nvr = 1;
    ENTER("fmi2DeSerializeFMUstate", ANY_PHASE, bytes, state);
    SavedState decoded;
    char problem[512];
    if (fmu_state_deserialize((const uint8_t *)bytes, size, &decoded, problem, sizeof problem)) {
        log_message(in, fmi2Error, LOG_ERROR, "fmi2DeSerializeFMUstate: %s", problem);
        return fmi2Error;
    }
    SavedState *saved = *state ? own_state(in, "fmi2DeSerializeFMUstate", *state)
                               : new_state(in, "fmi2DeSerializeFMUstate");
    if (!saved) return fmi2Error;
    decoded.owner = in;
    *saved = decoded;
    *state = saved;
    return fmi2OK;
}
