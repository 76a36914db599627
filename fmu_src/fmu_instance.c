#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_instance.h"
#include "resource_uri.h"

/* ---- Instance --------------------------------------------------------------------- */

typedef enum { LOG_WARNING, LOG_DISCARD, LOG_ERROR, LOG_CATEGORIES } LogCategory;
static const char *const category_names[LOG_CATEGORIES] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError"};

struct Instance {
    Interface interface;
    InstanceLogger logger;
    AllocateZeroed allocate;
    Release release;
    void *layer;                /* the layer's data for its logger adapter */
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
};

/* ---- Logging and memory ------------------------------------------------------------ */

static LogCategory category_of(Status status)
{
    return status == STATUS_WARNING ? LOG_WARNING : status == STATUS_DISCARD ? LOG_DISCARD : LOG_ERROR;
}

/* Errors and discards always reach the logger; warnings only when logging is on. */
void instance_log(Instance *in, Status status, const char *format, ...)
{
    const LogCategory category = category_of(status);
    if (!in->logger || (category == LOG_WARNING && !in->log_enabled[category])) return;
    char text[1024], escaped[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* The message may reach a logger that reads it as a format (FMI 2.0): escape '%';
     * '#' starts a variable reference in FMI log messages: double it too. */
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '#' || text[i] == '%') escaped[j++] = text[i];
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    in->logger(in->layer, in->name, status, category_names[category], escaped);
}

static char *copy_string(Instance *in, const char *text)
{
    char *copy = in->allocate(strlen(text) + 1, 1);
    if (copy) strcpy(copy, text);
    return copy;
}

static void release(Instance *in, void *pointer)
{
    if (pointer) in->release(pointer);
}

/* ---- Checks ------------------------------------------------------------------------ */

static int bad_phase(Instance *in, const char *function, unsigned allowed)
{
    if (in->s.phase & allowed) return 0;
    instance_log(in, STATUS_ERROR, "%s must not be called in the current state (phase %d)",
                 function, (int)in->s.phase);
    return 1;
}

int instance_check(Instance *in, const char *function, unsigned allowed, size_t n,
                   const void *const *arrays, size_t count)
{
    if (!in || bad_phase(in, function, allowed)) return 1;
    for (size_t a = 0; a < count; a++)
        if (n > 0 && !arrays[a]) {
            instance_log(in, STATUS_ERROR, "%s: null array argument", function);
            return 1;
        }
    return 0;
}

/* The check with its arrays listed in place; returns STATUS_ERROR from the caller. */
#define CHECK(function, allowed, n, ...)                                                  \
    do {                                                                                  \
        const void *const arrays_[] = {__VA_ARGS__};                                      \
        if (instance_check(in, function, allowed, n, arrays_, sizeof arrays_ / sizeof arrays_[0])) \
            return STATUS_ERROR;                                                          \
    } while (0)

static Status unknown_reference(Instance *in, const char *function, uint32_t vr)
{
    instance_log(in, STATUS_ERROR, "%s: value reference %u is not a variable of this type "
                 "that may be accessed here", function, vr);
    return STATUS_ERROR;
}

Interface instance_interface(const Instance *in) { return in->interface; }

/* ---- Starting a run ---------------------------------------------------------------- */

static int is_absolute_path(const char *path)
{
#ifdef _WIN32
    return path[0] == '\\' || path[0] == '/' || (path[0] && path[1] == ':');
#else
    return path[0] == '/';
#endif
}

/* Set resource_dir from FMI 2.0's resource location (a URI). A URI of another scheme (or none) leaves
 * no resource directory, as relative terrain files then say; a malformed file URI is
 * an error, since a wrongly decoded directory would fail later and less clearly. */
static int set_resource_dir(Instance *in, const char *uri)
{
    switch (resource_uri_to_path(uri, in->allocate, &in->resource_dir)) {
    case RESOURCE_URI_OK:
    case RESOURCE_URI_NOT_FILE:
        return 1;
    case RESOURCE_URI_MALFORMED:
        instance_log(in, STATUS_ERROR, "fmi2Instantiate: resource location '%s' is not a valid "
                     "file URI: each '%%' must be followed by two hex digits (not %%00); "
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
static Status load_terrain(Instance *in)
{
    const char *name = in->terrain_file;
    if (name[0] == '\0') {
        in->s.sim.table = NULL;
        return STATUS_OK;
    }
    if (!is_absolute_path(name) && !in->resource_dir) {
        instance_log(in, STATUS_ERROR, "terrain_file '%s' is relative but the FMU was "
                     "instantiated without a resource location; give an absolute path", name);
        return STATUS_ERROR;
    }
    const size_t size = strlen(name) + (in->resource_dir ? strlen(in->resource_dir) : 0) + 2;
    char *path = in->allocate(size, 1);
    if (!path) return STATUS_ERROR;
    if (is_absolute_path(name)) snprintf(path, size, "%s", name);
    else snprintf(path, size, "%s/%s", in->resource_dir, name);

    if (table_is_current(in, path)) {
        release(in, path);
    } else {
        char problem[1024];
        terrain_table_free(&in->table, in->release);
        release(in, in->table_path);
        in->table_path = NULL;
        if (terrain_table_load(&in->table, path, in->allocate, in->release, &in->table_stamp,
                               problem, sizeof problem)) {
            instance_log(in, STATUS_ERROR, "%s", problem);
            release(in, path);
            in->s.sim.table = NULL;
            return STATUS_ERROR;
        }
        in->table_path = path;
        in->warned_table_end = 0;
    }
    in->s.sim.table = &in->table;
    in->s.sim.table_cursor = 0;
    return STATUS_OK;
}

/* The ground under Model Exchange's time and its slope (slope may be NULL): the table, or
 * the input as last set (the host sets it for each time it evaluates; its slope is unknown,
 * taken as 0). */
static double me_ground_and_slope(Instance *in, double *slope)
{
    Simulation *sim = &in->s.sim;
    if (slope) *slope = 0.0;
    return sim->table ? terrain_table_height(sim->table, in->s.me.time, &sim->table_cursor, slope)
                      : sim->y_ground;
}

static double me_ground(Instance *in)
{
    return me_ground_and_slope(in, NULL);
}

/* Compute the initial state for the current parameters, once per parameter change; both
 * interfaces start from the same point. */
static Status ensure_started(Instance *in)
{
    if (in->s.started) return STATUS_OK;
    if (load_terrain(in) != STATUS_OK) return STATUS_ERROR;
    Simulation *sim = &in->s.sim;
    const char *problem = simulation_start(sim, in->s.start_time);
    if (problem) {
        instance_log(in, STATUS_ERROR, "cannot start: %s", problem);
        return STATUS_ERROR;
    }
    const double yg = simulation_ground(sim, in->s.start_time, NULL);
    me_start(&in->s.me, &sim->p, in->s.start_time, sim->solver.y, yg);
    in->s.started = 1;
    return STATUS_OK;
}

/* Start values of everything a user can set. */
static Status set_start_values(Instance *in)
{
    memset(&in->s, 0, sizeof in->s);
    in->s.interface = in->interface;
    parameters_set_defaults(&in->s.sim.p);
#define DEFAULT_EXPERIMENT(start, stop, tolerance, step) in->s.sim.rtol = tolerance; in->s.start_time = start;
#define REAL_INPUT(name, vr, start, unit, description) in->s.sim.y_ground = start;
#include "variables.def"
    in->s.phase = PHASE_INSTANTIATED;
    release(in, in->terrain_file);
    in->terrain_file = NULL;
#define STRING_PARAMETER(field, vr, start, description) in->field = copy_string(in, start);
#include "variables.def"
    return in->terrain_file ? STATUS_OK : STATUS_ERROR;
}

/* ---- Life cycle -------------------------------------------------------------------- */

/* FMI 3.0 names the directory itself, with a trailing separator that paths here add. */
static int set_resource_path(Instance *in, const char *path)
{
    if (!path || !path[0]) return 1;
    in->resource_dir = copy_string(in, path);
    if (!in->resource_dir) return 0;
    size_t n = strlen(in->resource_dir);
    while (n > 1 && (in->resource_dir[n - 1] == '/' || in->resource_dir[n - 1] == '\\'))
        in->resource_dir[--n] = '\0';
    return 1;
}

Instance *instance_new(Interface interface, const char *name, const char *resource,
                       int resource_is_path, int logging_on, InstanceLogger logger,
                       AllocateZeroed allocate, Release release_memory, const void *layer_data,
                       size_t layer_size)
{
    if (!allocate || !release_memory) return NULL;
    Instance *in = allocate(1, sizeof(Instance));
    if (!in) return NULL;
    in->interface = interface;
    in->allocate = allocate;
    in->release = release_memory;
    in->layer = allocate(1, layer_size ? layer_size : 1);
    if (in->layer && layer_size) memcpy(in->layer, layer_data, layer_size);
    if (in->layer) in->logger = logger;
    for (int i = 0; i < LOG_CATEGORIES; i++) in->log_enabled[i] = logging_on ? 1 : 0;
    in->name = copy_string(in, name ? name : "");
    /* In this order, so that a message about the resources has a logger and a name. */
    if (!in->layer || !in->name
        || !(resource_is_path ? set_resource_path(in, resource) : set_resource_dir(in, resource))
        || set_start_values(in) != STATUS_OK) {
        instance_free(in);
        return NULL;
    }
    return in;
}

void instance_free(Instance *in)
{
    if (!in) return;
    terrain_table_free(&in->table, in->release);
    release(in, in->table_path);
    release(in, in->terrain_file);
    release(in, in->resource_dir);
    release(in, in->name);
    release(in, in->layer);
    in->release(in);
}

Status instance_set_debug_logging(Instance *in, const char *function, int logging_on,
                                  size_t n, const char *const categories[])
{
    CHECK(function, ANY_PHASE, n, categories);
    if (n == 0) {
        for (int i = 0; i < LOG_CATEGORIES; i++) in->log_enabled[i] = logging_on ? 1 : 0;
        return STATUS_OK;
    }
    for (size_t k = 0; k < n; k++) {
        int found = 0;
        for (int i = 0; i < LOG_CATEGORIES; i++) {
            if (categories[k] && strcmp(categories[k], category_names[i]) == 0) {
                in->log_enabled[i] = logging_on ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            instance_log(in, STATUS_ERROR, "%s: unknown category '%s'", function,
                         categories[k] ? categories[k] : "(null)");
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

Status instance_setup(Instance *in, const char *function, int tolerance_defined, double tolerance,
                      double start_time, int stop_time_defined, double stop_time)
{
    CHECK(function, PHASE_INSTANTIATED, 0, NULL);
    if (tolerance_defined && !(isfinite(tolerance) && tolerance > 0.0 && tolerance < 1.0)) {
        instance_log(in, STATUS_ERROR, "%s: tolerance %g must be in (0, 1)", function, tolerance);
        return STATUS_ERROR;
    }
    if (!isfinite(start_time)) {
        instance_log(in, STATUS_ERROR, "%s: start time must be finite", function);
        return STATUS_ERROR;
    }
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time)) {
        instance_log(in, STATUS_ERROR, "%s: stop time %.17g must be finite and not before the "
                     "start time %.17g", function, stop_time, start_time);
        return STATUS_ERROR;
    }
    if (tolerance_defined) in->s.sim.rtol = tolerance;
    in->s.start_time = start_time;
    in->s.stop_time_defined = stop_time_defined != 0;
    in->s.stop_time = stop_time_defined ? stop_time : 0.0;
    in->s.started = 0;
    return STATUS_OK;
}

Status instance_enter_initialization(Instance *in, const char *function)
{
    CHECK(function, PHASE_INSTANTIATED, 0, NULL);
    in->s.phase = PHASE_INITIALIZATION;
    return STATUS_OK;
}

/* Co-Simulation steps from here; Model Exchange starts with its initial event update. */
Status instance_exit_initialization(Instance *in, const char *function)
{
    CHECK(function, PHASE_INITIALIZATION, 0, NULL);
    if (ensure_started(in) != STATUS_OK) {
        in->s.phase = PHASE_ERROR;
        return STATUS_ERROR;
    }
    in->s.phase = in->interface == INTERFACE_MODEL_EXCHANGE ? PHASE_EVENT_MODE : PHASE_STEP_COMPLETE;
    return STATUS_OK;
}

Status instance_terminate(Instance *in, const char *function)
{
    CHECK(function, CO_SIMULATION_PHASES | MODEL_EXCHANGE_PHASES, 0, NULL);
    in->s.phase = PHASE_TERMINATED;
    return STATUS_OK;
}

Status instance_reset(Instance *in, const char *function)
{
    CHECK(function, ANY_PHASE, 0, NULL);
    return set_start_values(in);
}

/* ---- Variable access --------------------------------------------------------------- */

#define INPUT_PHASES (BEFORE_START | PHASE_STEP_COMPLETE | MODEL_EXCHANGE_PHASES)

static Status set_real_parameter(Instance *in, const char *name, Bound bound, double *field,
                                 double value)
{
    if (!isfinite(value) || !within_bound(value, bound)) {
        instance_log(in, STATUS_ERROR, "parameter %s = %g rejected: it must be %s",
                     name, value, bound_text(bound));
        return STATUS_ERROR;
    }
    *field = value;
    in->s.started = 0;
    return STATUS_OK;
}

/* Parameters are fixed: settable before the run starts only. */
static int parameter_locked(Instance *in, const char *function, const char *name)
{
    char what[128];
    snprintf(what, sizeof what, "%s of parameter %s", function, name);
    return bad_phase(in, what, BEFORE_START);
}

static Status set_ground_input(Instance *in, double value)
{
    if (!isfinite(value)) {
        instance_log(in, STATUS_ERROR, "input y_ground = %g rejected: it must be finite", value);
        return STATUS_ERROR;
    }
    simulation_set_ground_input(&in->s.sim, value);
    if (in->s.phase & BEFORE_START) in->s.started = 0;
    return STATUS_OK;
}

Status instance_set_reals(Instance *in, const char *function, const uint32_t vr[], size_t n,
                          const double value[])
{
    CHECK(function, INPUT_PHASES, n, vr, value);
    for (size_t i = 0; i < n; i++) {
        Status status;
        switch (vr[i]) {
#define REAL_PARAMETER(name, ref, start, unit, bound, description)                         \
        case ref:                                                                            \
            if (parameter_locked(in, function, #name)) return STATUS_ERROR;                  \
            status = set_real_parameter(in, #name, bound, &in->s.sim.p.name, value[i]);      \
            break;
#define REAL_INPUT(name, ref, start, unit, description) \
        case ref: status = set_ground_input(in, value[i]); break;
#include "variables.def"
        default: return unknown_reference(in, function, vr[i]);
        }
        if (status != STATUS_OK) return status;
    }
    return STATUS_OK;
}

/* Every output at the current time, as the instance's interface computes it. */
static void current_outputs(Instance *in, Outputs *out)
{
    if (in->interface == INTERFACE_MODEL_EXCHANGE) {
        me_outputs(&in->s.sim.p, &in->s.me, me_ground(in), out);
    } else {
        simulation_outputs(&in->s.sim, out);
        outputs_derive(out, out->x1, out->x2);
    }
}

/* Outputs are known from the start on: in Initialization Mode a read starts the run. */
static Status outputs_if_started(Instance *in, Outputs *out)
{
    if (in->s.phase == PHASE_INITIALIZATION && ensure_started(in) != STATUS_OK) return STATUS_ERROR;
    if (in->s.started) current_outputs(in, out);
    return STATUS_OK;
}

Status instance_get_reals(Instance *in, const char *function, const uint32_t vr[], size_t n,
                          double value[])
{
    CHECK(function, AFTER_INSTANTIATION, n, vr, value);
    Outputs out;
    if (outputs_if_started(in, &out) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
#define REAL_PARAMETER(name, ref, start, unit, bound, description) \
        case ref: value[i] = in->s.sim.p.name; break;
#define REAL_INPUT(name, ref, start, unit, description) \
        case ref: value[i] = in->s.sim.y_ground; break;
#define REAL_OUTPUT(name, ref, unit, description) \
        case ref: value[i] = in->s.started ? out.name : NAN; break;
#include "variables.def"
        default: return unknown_reference(in, function, vr[i]);
        }
    }
    return STATUS_OK;
}

Status instance_set_integers(Instance *in, const char *function, const uint32_t vr[], size_t n,
                             const int value[])
{
    CHECK(function, BEFORE_START, n, vr, value);
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
#define INTEGER_PARAMETER(name, ref, start, min, max, description)                              \
        case ref:                                                                                 \
            if (value[i] < (min) || value[i] > (max)) {                                           \
                instance_log(in, STATUS_ERROR, "parameter %s = %d rejected: allowed %d to %d",   \
                             #name, value[i], (int)(min), (int)(max));                            \
                return STATUS_ERROR;                                                              \
            }                                                                                     \
            in->s.sim.p.name = value[i];                                                          \
            break;
#include "variables.def"
        default: return unknown_reference(in, function, vr[i]);
        }
        in->s.started = 0;
    }
    return STATUS_OK;
}

Status instance_get_integers(Instance *in, const char *function, const uint32_t vr[], size_t n,
                             int value[])
{
    CHECK(function, AFTER_INSTANTIATION, n, vr, value);
    Outputs out;
    if (outputs_if_started(in, &out) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
#define INTEGER_PARAMETER(name, ref, start, min, max, description) \
        case ref: value[i] = in->s.sim.p.name; break;
#define INTEGER_OUTPUT(name, ref, description) \
        case ref: value[i] = in->s.started ? (int)out.name : 0; break;
#include "variables.def"
        default: return unknown_reference(in, function, vr[i]);
        }
    }
    return STATUS_OK;
}

Status instance_set_strings(Instance *in, const char *function, const uint32_t vr[], size_t n,
                            const char *const value[])
{
    CHECK(function, BEFORE_START, n, vr, value);
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
#define STRING_PARAMETER(field, ref, start, description)                                    \
        case ref: {                                                                         \
            char *copy = copy_string(in, value[i] ? value[i] : "");                        \
            if (!copy) return STATUS_ERROR;                                                 \
            release(in, in->field);                                                         \
            in->field = copy;                                                               \
            break;                                                                          \
        }
#include "variables.def"
        default: return unknown_reference(in, function, vr[i]);
        }
        in->s.started = 0;
    }
    return STATUS_OK;
}

Status instance_get_strings(Instance *in, const char *function, const uint32_t vr[], size_t n,
                            const char *value[])
{
    CHECK(function, AFTER_INSTANTIATION, n, vr, value);
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
#define STRING_PARAMETER(field, ref, start, description) case ref: value[i] = in->field; break;
#include "variables.def"
        default: return unknown_reference(in, function, vr[i]);
        }
    }
    return STATUS_OK;
}

Status instance_no_variables(Instance *in, const char *function, unsigned allowed,
                             const uint32_t vr[], size_t n, const void *values)
{
    CHECK(function, allowed, n, vr, values);
    return n ? unknown_reference(in, function, vr[0]) : STATUS_OK;
}

Status instance_set_input_slopes(Instance *in, const char *function, const uint32_t vr[],
                                 size_t n, const int order[], const double value[])
{
    if (instance_co_simulation_only(in, function)) return STATUS_ERROR;
    CHECK(function, BEFORE_START | PHASE_STEP_COMPLETE, n, vr, order, value);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_y_ground) return unknown_reference(in, function, vr[i]);
        if (order[i] < 1 || !isfinite(value[i])) {
            instance_log(in, STATUS_ERROR, "%s: order %d value %g rejected (order >= 1, finite "
                         "value)", function, order[i], value[i]);
            return STATUS_ERROR;
        }
        /* The input is interpolated linearly: higher derivatives are not used. */
        if (order[i] == 1) simulation_set_ground_slope(&in->s.sim, value[i]);
    }
    if (in->s.phase & BEFORE_START) in->s.started = 0;
    return STATUS_OK;
}

Status instance_unsupported(Instance *in, const char *function, const char *what)
{
    CHECK(function, ANY_PHASE, 0, NULL);
    instance_log(in, STATUS_ERROR, "%s: %s", function, what);
    return STATUS_ERROR;
}

/* ---- Stop time ---------------------------------------------------------------------- */

/* How far past a defined stop time a step may end or a time be set, relative to the stop
 * time's magnitude (at least 1 s). Masters reach the stop time by summing communication
 * steps, which rounds: n steps of h end within about n ulp of n * h, so 10,000 steps of
 * 1 ms land within 2e-11 s of 10 s. 1e-8 relative (1e-7 s at 10 s) covers 10^7 such
 * steps and fmpy's own test of the stop time (math.isclose, relative 1e-9), yet is far
 * below any step a master means to take past the end. The FMI Reference FMUs allow
 * the same kind of slack (their EPSILON). */
#define STOP_TIME_EPSILON 1e-8

static int past_stop_time(const Instance *in, double time)
{
    return in->s.stop_time_defined
        && time > in->s.stop_time + STOP_TIME_EPSILON * fmax(1.0, fabs(in->s.stop_time));
}

static Status refuse_past_stop_time(Instance *in, const char *function, const char *what, double time)
{
    instance_log(in, STATUS_ERROR, "%s: %s %.17g s is past the stop time %.17g s that the "
                 "experiment defined", function, what, time, in->s.stop_time);
    return STATUS_ERROR;
}

/* ---- Co-Simulation ----------------------------------------------------------------- */

/* Asked before the phase, so that the message names the real mistake (a Model Exchange
 * instance is never in a Co-Simulation phase). A null instance is left to CHECK. */
int instance_co_simulation_only(Instance *in, const char *function)
{
    if (!in || in->interface == INTERFACE_CO_SIMULATION) return 0;
    instance_log(in, STATUS_ERROR, "%s: a Co-Simulation function, but this instance is Model "
                 "Exchange", function);
    return 1;
}

Status instance_do_step(Instance *in, const char *function, double current_time, double step)
{
    if (instance_co_simulation_only(in, function)) return STATUS_ERROR;
    CHECK(function, PHASE_STEP_COMPLETE, 0, NULL);
    Simulation *sim = &in->s.sim;
    const double t = sim->solver.t;
    if (!isfinite(step) || step <= 0.0) {
        instance_log(in, STATUS_ERROR, "%s: step size %g must be finite and > 0", function, step);
        return STATUS_ERROR;
    }
    if (!(fabs(current_time - t) <= 1e-9 * fmax(1.0, fabs(t)))) {
        instance_log(in, STATUS_ERROR, "%s: communication point %.17g differs from the FMU's "
                     "time %.17g", function, current_time, t);
        return STATUS_ERROR;
    }
    const double t_end = current_time + step;
    if (past_stop_time(in, t_end)) return refuse_past_stop_time(in, function, "the step ends at", t_end);
    if (sim->table && t_end > in->table.time[in->table.n - 1] && !in->warned_table_end) {
        instance_log(in, STATUS_WARNING, "simulation passes the end of terrain table '%s' "
                     "(%g s): the last height is held", in->table_path, in->table.time[in->table.n - 1]);
        in->warned_table_end = 1;
    }
    const Dopri5Status status = simulation_advance(sim, t_end);
    if (status != DOPRI5_OK) {
        in->s.phase = PHASE_STEP_FAILED;
        instance_log(in, STATUS_DISCARD, "integration stopped at t = %.9g s of %.9g s: %s "
                     "(%ld steps accepted, %ld rejected)", sim->solver.t, t_end,
                     dopri5_status_message(status), sim->solver.n_accepted, sim->solver.n_rejected);
        return STATUS_DISCARD;
    }
    return STATUS_OK;
}

Status instance_last_successful_time(Instance *in, const char *function, double *time)
{
    CHECK(function, AFTER_INSTANTIATION, 1, time);
    *time = in->interface == INTERFACE_MODEL_EXCHANGE ? in->s.me.time : in->s.sim.solver.t;
    return STATUS_OK;
}

int instance_step_failed(const Instance *in)
{
    return in->s.phase == PHASE_STEP_FAILED;
}

/* ---- Model Exchange ---------------------------------------------------------------- */

/* Where the host may read states, derivatives and indicators. */
#define ME_READ_PHASES (PHASE_INITIALIZATION | MODEL_EXCHANGE_PHASES | PHASE_TERMINATED | PHASE_ERROR)

/* The Model Exchange functions of a Co-Simulation instance are refused (in Initialization
 * Mode the phase alone cannot tell). */
static int model_exchange_only(Instance *in, const char *function)
{
    if (in->interface == INTERFACE_MODEL_EXCHANGE) return 0;
    instance_log(in, STATUS_ERROR, "%s: a Model Exchange function, but this instance is "
                 "Co-Simulation", function);
    return 1;
}

static int wrong_count(Instance *in, const char *function, size_t n, size_t expected)
{
    if (n == expected) return 0;
    instance_log(in, STATUS_ERROR, "%s: %zu values given, the model has %zu", function, n, expected);
    return 1;
}

/* The entry of the functions that read the state vector: a started ME run, n values. */
static Status me_enter(Instance *in, const char *function, const double *values, size_t n,
                       size_t expected)
{
    CHECK(function, ME_READ_PHASES, 1, values);
    if (model_exchange_only(in, function) || wrong_count(in, function, n, expected)) return STATUS_ERROR;
    return ensure_started(in);
}

Status instance_set_time(Instance *in, const char *function, double time)
{
    CHECK(function, MODEL_EXCHANGE_PHASES, 0, NULL);
    if (!isfinite(time)) {
        instance_log(in, STATUS_ERROR, "%s: time %g must be finite", function, time);
        return STATUS_ERROR;
    }
    if (past_stop_time(in, time)) return refuse_past_stop_time(in, function, "time", time);
    in->s.me.time = time;
    return STATUS_OK;
}

Status instance_set_states(Instance *in, const char *function, const double x[], size_t n)
{
    CHECK(function, PHASE_CONTINUOUS_TIME, 1, x);
    if (wrong_count(in, function, n, ME_STATES)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) {
            instance_log(in, STATUS_ERROR, "%s: state %zu = %g is not finite", function, i, x[i]);
            return STATUS_ERROR;
        }
    memcpy(in->s.me.x, x, n * sizeof x[0]);
    return STATUS_OK;
}

Status instance_get_states(Instance *in, const char *function, double x[], size_t n)
{
    const Status status = me_enter(in, function, x, n, ME_STATES);
    if (status == STATUS_OK) memcpy(x, in->s.me.x, n * sizeof x[0]);
    return status;
}

Status instance_get_derivatives(Instance *in, const char *function, double der[], size_t n)
{
    const Status status = me_enter(in, function, der, n, ME_STATES);
    if (status == STATUS_OK) me_derivatives(&in->s.sim.p, &in->s.me, me_ground(in), der);
    return status;
}

Status instance_get_event_indicators(Instance *in, const char *function, double z[], size_t n)
{
    const Status status = me_enter(in, function, z, n, EVENT_INDICATORS);
    if (status == STATUS_OK) me_event_indicators(&in->s.sim.p, &in->s.me, me_ground(in), z);
    return status;
}

/* Unit nominals: SI magnitudes of metres, metres per second and seconds all near 1. */
Status instance_get_nominals(Instance *in, const char *function, double x[], size_t n)
{
    CHECK(function, ME_READ_PHASES | PHASE_INSTANTIATED, 1, x);
    if (model_exchange_only(in, function) || wrong_count(in, function, n, ME_STATES)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return STATUS_OK;
}

Status instance_enter_event_mode(Instance *in, const char *function)
{
    CHECK(function, PHASE_CONTINUOUS_TIME, 0, NULL);
    in->s.phase = PHASE_EVENT_MODE;
    return STATUS_OK;
}

/* The one discrete update: the zones at this point become the mode, entries are counted.
 * Nothing else changes at events, so one iteration always converges. */
Status instance_update_discrete_states(Instance *in, const char *function)
{
    CHECK(function, PHASE_EVENT_MODE, 0, NULL);
    double slope;
    const double yg = me_ground_and_slope(in, &slope);
    me_update_mode(&in->s.sim.p, &in->s.me, yg, slope);
    return STATUS_OK;
}

Status instance_enter_continuous_time_mode(Instance *in, const char *function)
{
    CHECK(function, PHASE_EVENT_MODE, 0, NULL);
    in->s.phase = PHASE_CONTINUOUS_TIME;
    return STATUS_OK;
}

Status instance_completed_integrator_step(Instance *in, const char *function, int *enter_event_mode)
{
    CHECK(function, PHASE_CONTINUOUS_TIME, 1, enter_event_mode);
    *enter_event_mode = me_observe(&in->s.sim.p, &in->s.me, me_ground(in));
    return STATUS_OK;
}

/* ---- FMU state --------------------------------------------------------------------- */
/* The format and the checks are in fmu_state.c; here the state meets the instance. */

static const TerrainTable *loaded_table(const Instance *in)
{
    return in->table_path ? &in->table : NULL;
}

static SavedState *new_state(Instance *in, const char *function)
{
    SavedState *saved = in->allocate(1, sizeof(SavedState));
    if (!saved) instance_log(in, STATUS_ERROR, "%s: out of memory", function);
    return saved;
}

/* The host's pointer as a live state of this instance, or NULL (logged). */
static SavedState *own_state(Instance *in, const char *function, void *state)
{
    SavedState *saved = state;
    if (saved->magic == FMU_STATE_MAGIC && saved->owner == in) return saved;
    instance_log(in, STATUS_ERROR, "%s: %s", function, saved->magic == FMU_STATE_MAGIC
                 ? "the FMU state belongs to another instance (serialize and deserialize it to move it)"
                 : "not a live FMU state of this instance (freed, or not made by it)");
    return NULL;
}

Status instance_get_state(Instance *in, const char *function, void **state)
{
    CHECK(function, ANY_PHASE, 1, state);
    SavedState *saved = *state ? own_state(in, function, *state) : new_state(in, function);
    if (!saved) return STATUS_ERROR;
    fmu_state_capture(saved, &in->s, in->terrain_file, in);
    *state = saved;
    return STATUS_OK;
}

static const char *interface_name(Interface interface)
{
    return interface == INTERFACE_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation";
}

/* Validated even though the FMU made it: the host holds the memory meanwhile. */
Status instance_set_state(Instance *in, const char *function, void *state)
{
    CHECK(function, ANY_PHASE, 1, state);
    const SavedState *saved = own_state(in, function, state);
    if (!saved) return STATUS_ERROR;
    char problem[512];
    if (fmu_state_validate(saved, problem, sizeof problem)
        || fmu_state_table_matches(&saved->table, loaded_table(in), in->terrain_file, problem,
                                   sizeof problem)) {
        instance_log(in, STATUS_ERROR, "%s: %s", function, problem);
        return STATUS_ERROR;
    }
    if (saved->snapshot.interface != in->interface) {
        instance_log(in, STATUS_ERROR, "%s: the state was saved by a %s instance, this one is %s",
                     function, interface_name(saved->snapshot.interface), interface_name(in->interface));
        return STATUS_ERROR;
    }
    in->s = saved->snapshot;
    /* The table belongs to the instance; the state only says which one it needs. */
    in->s.sim.table = saved->table.in_use ? &in->table : NULL;
    return STATUS_OK;
}

Status instance_free_state(Instance *in, const char *function, void **state)
{
    CHECK(function, ANY_PHASE, 1, state);
    if (!*state) return STATUS_OK;
    SavedState *saved = own_state(in, function, *state);
    if (!saved) return STATUS_ERROR;
    saved->magic = 0;   /* a stale copy of the pointer is then refused, while the memory lasts */
    release(in, saved);
    *state = NULL;
    return STATUS_OK;
}

Status instance_state_size(Instance *in, const char *function, void *state, size_t *size)
{
    CHECK(function, ANY_PHASE, 1, state, size);
    if (!own_state(in, function, state)) return STATUS_ERROR;
    *size = fmu_state_serialized_size();
    return STATUS_OK;
}

Status instance_serialize_state(Instance *in, const char *function, void *state, uint8_t bytes[],
                                size_t size)
{
    CHECK(function, ANY_PHASE, 1, state, bytes);
    const SavedState *saved = own_state(in, function, state);
    if (!saved) return STATUS_ERROR;
    if (size < fmu_state_serialized_size()) {
        instance_log(in, STATUS_ERROR, "%s: buffer of %zu bytes is too small (%zu needed)",
                     function, size, fmu_state_serialized_size());
        return STATUS_ERROR;
    }
    fmu_state_serialize(saved, bytes);
    return STATUS_OK;
}

Status instance_deserialize_state(Instance *in, const char *function, const uint8_t bytes[],
                                  size_t size, void **state)
{
    CHECK(function, ANY_PHASE, 1, bytes, state);
    SavedState decoded;
    char problem[512];
    if (fmu_state_deserialize(bytes, size, &decoded, problem, sizeof problem)) {
        instance_log(in, STATUS_ERROR, "%s: %s", function, problem);
        return STATUS_ERROR;
    }
    SavedState *saved = *state ? own_state(in, function, *state) : new_state(in, function);
    if (!saved) return STATUS_ERROR;
    decoded.owner = in;
    *saved = decoded;
    *state = saved;
    return STATUS_OK;
}
