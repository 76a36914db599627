#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_state.h"
#include "guid.h"

/* ---- Byte form ---------------------------------------------------------------------
 * Little-endian, every field written one by one (no struct images, no pointers):
 * magic, format version, total size, the build's GUID, the fields, then an FNV-1a 64
 * checksum of all bytes before it. */

static const uint8_t STATE_MAGIC[8] = {'Q', 'B', 'F', 'M', 'U', 'S', 'T', 0};
enum { FORMAT_VERSION = 5, GUID_FIELD = 40, CHECKSUM_SIZE = 8 };
_Static_assert(sizeof QUARTERBIKE_GUID <= GUID_FIELD, "the GUID must fit its field");

/* One codec walks the fields for both directions, so writer and reader cannot disagree
 * on the layout. Writing with out == NULL only counts the bytes. */
typedef struct {
    uint8_t *out;
    const uint8_t *in;
    size_t at, size;
    int overrun;
} Codec;

static void codec_bytes(Codec *c, void *field, size_t count)
{
    if (c->in) {
        if (c->at + count > c->size) {
            c->overrun = 1;
            return;
        }
        memcpy(field, c->in + c->at, count);
    } else if (c->out) {
        memcpy(c->out + c->at, field, count);
    }
    c->at += count;
}

static void codec_u64(Codec *c, uint64_t *value)
{
    uint8_t b[8];
    for (int i = 0; i < 8; i++) b[i] = (uint8_t)(*value >> (8 * i));
    codec_bytes(c, b, sizeof b);
    if (!c->in || c->overrun) return;
    *value = 0;
    for (int i = 0; i < 8; i++) *value |= (uint64_t)b[i] << (8 * i);
}

static void codec_u32(Codec *c, uint32_t *value)
{
    uint64_t wide = *value;
    uint8_t b[4];
    for (int i = 0; i < 4; i++) b[i] = (uint8_t)(wide >> (8 * i));
    codec_bytes(c, b, sizeof b);
    if (!c->in || c->overrun) return;
    *value = (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

/* Signed values travel as two's complement of their unsigned form. */
static int64_t as_signed64(uint64_t u)
{
    return u <= INT64_MAX ? (int64_t)u : -(int64_t)(~u) - 1;
}

static int32_t as_signed32(uint32_t u)
{
    return u <= INT32_MAX ? (int32_t)u : -(int32_t)(~u) - 1;
}

static void codec_int(Codec *c, int *value)
{
    uint32_t u = (uint32_t)*value;
    codec_u32(c, &u);
    if (c->in) *value = as_signed32(u);
}

static void codec_long(Codec *c, long *value)
{
    uint64_t u = (uint64_t)(int64_t)*value;
    codec_u64(c, &u);
    /* A count beyond long's range cannot be valid: make it negative, which validation refuses. */
    if (c->in) *value = (as_signed64(u) > LONG_MAX || as_signed64(u) < LONG_MIN) ? -1 : (long)as_signed64(u);
}

static void codec_flag(Codec *c, int *value)
{
    uint8_t b = (uint8_t)*value;
    codec_bytes(c, &b, 1);
    if (c->in) *value = b;
}

static void codec_size(Codec *c, size_t *value)
{
    uint64_t u = *value;
    codec_u64(c, &u);
    if (c->in) {
        if (u > SIZE_MAX) c->overrun = 1;
        else *value = (size_t)u;
    }
}

static void codec_double(Codec *c, double *value)
{
    uint64_t bits;
    memcpy(&bits, value, sizeof bits);
    codec_u64(c, &bits);
    if (c->in) memcpy(value, &bits, sizeof bits);
}

static void codec_doubles(Codec *c, double *values, int count)
{
    for (int i = 0; i < count; i++) codec_double(c, &values[i]);
}

static void codec_parameters(Codec *c, Parameters *p)
{
#define REAL_PARAMETER(name, vr, start, unit, bound, description) codec_double(c, &p->name);
#define INTEGER_PARAMETER(name, vr, start, min, max, description) codec_int(c, &p->name);
#include "variables.def"
}

/* Only the SIMULATION_STATES components are stored: a state of another dimension is
 * invalid, so the stored n never decides how much is read. */
static void codec_solver(Codec *c, Dopri5 *solver)
{
    codec_int(c, &solver->n);
    codec_int(c, &solver->n_controlled);
    codec_double(c, &solver->t);
    codec_doubles(c, solver->y, SIMULATION_STATES);
    codec_double(c, &solver->h);
    codec_doubles(c, solver->f0, SIMULATION_STATES);
    codec_flag(c, &solver->f0_valid);
    codec_double(c, &solver->previous_error);
    codec_long(c, &solver->n_accepted);
    codec_long(c, &solver->n_rejected);
}

static void codec_events(Codec *c, RideEvents *ev)
{
    codec_double(c, &ev->rim_time);
    codec_double(c, &ev->bottom_time);
    codec_double(c, &ev->airborne_time);
    codec_long(c, &ev->rim_strikes);
    codec_long(c, &ev->bottom_outs);
    codec_long(c, &ev->top_outs);
    codec_double(c, &ev->min_x1);
    codec_double(c, &ev->min_x2);
    codec_double(c, &ev->t);
    codec_double(c, &ev->x1);
    codec_double(c, &ev->x2);
}

/* Model Exchange's part, after all of Co-Simulation's so that those offsets stay put. */
static void codec_model_exchange(Codec *c, Snapshot *s)
{
    uint32_t interface = (uint32_t)s->interface;
    codec_u32(c, &interface);
    if (c->in) s->interface = (Interface)interface;
    codec_double(c, &s->me.time);
    codec_doubles(c, s->me.x, ME_STATES);
    codec_events(c, &s->me.events);
}

/* Added in format version 5, after all older fields so that their offsets stay put. */
static void codec_stop_time_and_file(Codec *c, SavedState *saved)
{
    codec_flag(c, &saved->snapshot.stop_time_defined);
    codec_double(c, &saved->snapshot.stop_time);
    codec_u64(c, &saved->table.name_hash);
}

static void codec_fields(Codec *c, SavedState *saved)
{
    Snapshot *s = &saved->snapshot;
    uint32_t phase = (uint32_t)s->phase;
    codec_u32(c, &phase);
    if (c->in) s->phase = (Phase)phase;
    codec_flag(c, &s->started);
    codec_double(c, &s->start_time);
    codec_parameters(c, &s->sim.p);
    codec_double(c, &s->sim.rtol);
    codec_flag(c, &saved->table.in_use);
    codec_u64(c, &saved->table.rows);
    codec_u64(c, &saved->table.checksum);
    codec_size(c, &s->sim.table_cursor);
    codec_double(c, &s->sim.y_ground);
    codec_double(c, &s->sim.y_ground_slope);
    codec_double(c, &s->sim.input_time);
    codec_solver(c, &s->sim.solver);
    codec_events(c, &s->sim.events);
    codec_double(c, &s->sim.int_gap);
    codec_double(c, &s->sim.int_a1_sq);
    codec_model_exchange(c, s);
    codec_stop_time_and_file(c, saved);
}

static void codec_header(Codec *c, uint32_t *version, uint32_t *size, char guid[GUID_FIELD])
{
    uint8_t magic[sizeof STATE_MAGIC];
    memcpy(magic, STATE_MAGIC, sizeof magic);
    codec_bytes(c, magic, sizeof magic);
    codec_u32(c, version);
    codec_u32(c, size);
    codec_bytes(c, guid, GUID_FIELD);
}

enum { MAGIC_AT = 0, VERSION_AT = 8, SIZE_AT = 12, GUID_AT = 16, HEADER_SIZE = 16 + GUID_FIELD };

static uint64_t fnv1a64(const uint8_t *bytes, size_t size)
{
    uint64_t hash = UINT64_C(0xcbf29ce484222325);
    for (size_t i = 0; i < size; i++) {
        hash ^= bytes[i];
        hash *= UINT64_C(0x100000001b3);
    }
    return hash;
}

size_t fmu_state_serialized_size(void)
{
    SavedState zero;
    memset(&zero, 0, sizeof zero);
    Codec c = {0};
    c.at = HEADER_SIZE;
    codec_fields(&c, &zero);
    return c.at + CHECKSUM_SIZE;
}

void fmu_state_reseal(uint8_t *bytes, size_t size)
{
    if (size < CHECKSUM_SIZE) return;
    uint64_t checksum = fnv1a64(bytes, size - CHECKSUM_SIZE);
    Codec c = {.out = bytes, .at = size - CHECKSUM_SIZE};
    codec_u64(&c, &checksum);
}

void fmu_state_serialize(const SavedState *saved, uint8_t *bytes)
{
    const size_t size = fmu_state_serialized_size();
    uint32_t version = FORMAT_VERSION, size32 = (uint32_t)size;
    char guid[GUID_FIELD] = {0};
    memcpy(guid, QUARTERBIKE_GUID, sizeof QUARTERBIKE_GUID);
    SavedState copy = *saved;   /* the codec takes non-const fields for both directions */
    Codec c = {.out = bytes};
    codec_header(&c, &version, &size32, guid);
    codec_fields(&c, &copy);
    fmu_state_reseal(bytes, size);
}

/* ---- Validation --------------------------------------------------------------------- */

static int fail(char *problem, size_t problem_size, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    vsnprintf(problem, problem_size, format, args);
    va_end(args);
    return 1;
}

static int check_phase(const Snapshot *s, char *problem, size_t size)
{
    const unsigned phase = (unsigned)s->phase;
    if (phase == 0 || (phase & (phase - 1)) != 0 || (phase & ~(unsigned)ANY_PHASE) != 0)
        return fail(problem, size, "phase field %u is not one FMI state", phase);
    if (s->started != 0 && s->started != 1)
        return fail(problem, size, "started flag %d is not 0 or 1", s->started);
    if (!s->started && (phase & (CO_SIMULATION_PHASES | MODEL_EXCHANGE_PHASES | PHASE_TERMINATED)))
        return fail(problem, size, "phase %u needs a started run but the state has none", phase);
    if (s->interface != INTERFACE_CO_SIMULATION && s->interface != INTERFACE_MODEL_EXCHANGE)
        return fail(problem, size, "interface field %d is neither Co-Simulation nor Model Exchange",
                    (int)s->interface);
    const unsigned foreign = s->interface == INTERFACE_CO_SIMULATION ? MODEL_EXCHANGE_PHASES
                                                                     : CO_SIMULATION_PHASES;
    if (phase & foreign)
        return fail(problem, size, "phase %u does not belong to the state's interface", phase);
    if (!isfinite(s->start_time)) return fail(problem, size, "start time is not finite");
    if (s->stop_time_defined != 0 && s->stop_time_defined != 1)
        return fail(problem, size, "stop time flag %d is not 0 or 1", s->stop_time_defined);
    if (s->stop_time_defined ? !(isfinite(s->stop_time) && s->stop_time >= s->start_time)
                             : s->stop_time != 0.0)
        return fail(problem, size, "stop time %g is not finite and >= the start time (or 0 when "
                    "undefined)", s->stop_time);
    return 0;
}

/* Counters are signed: one beyond the ceiling would overflow as the run counts on. */
static int counter_ok(long count)
{
    return count >= 0 && (long long)count <= FMU_STATE_COUNTER_CEILING;
}

static int check_counts(const char *what, const RideEvents *ev, char *problem, size_t size)
{
    if (counter_ok(ev->rim_strikes) && counter_ok(ev->bottom_outs) && counter_ok(ev->top_outs)) return 0;
    return fail(problem, size, "%s %ld/%ld/%ld are not within 0 to %lld", what, ev->rim_strikes,
                ev->bottom_outs, ev->top_outs, FMU_STATE_COUNTER_CEILING);
}

/* The bounds fmi2SetReal and fmi2SetInteger enforce, from the same variables.def. */
static int check_parameters(const Parameters *p, char *problem, size_t size)
{
#define REAL_PARAMETER(name, vr, start, unit, bound, description)                          \
    if (!isfinite(p->name) || !within_bound(p->name, bound))                                \
        return fail(problem, size, "parameter " #name " = %g is not %s", p->name, bound_text(bound));
#define INTEGER_PARAMETER(name, vr, start, min, max, description)                          \
    if (p->name < (min) || p->name > (max))                                                 \
        return fail(problem, size, "parameter " #name " = %d is outside %d to %d", p->name,   \
                    (int)(min), (int)(max));
#include "variables.def"
    return 0;
}

static int check_doubles_finite(const char *name, const double *values, int count, char *problem,
                                size_t size)
{
    for (int i = 0; i < count; i++)
        if (!isfinite(values[i])) return fail(problem, size, "%s[%d] is not finite", name, i);
    return 0;
}

static int check_solver(const Dopri5 *d, int solver_version, int started, char *problem, size_t size)
{
    const int states = simulation_states(solver_version);
    const int full = d->n == states && d->n_controlled == MECHANICAL_STATES;
    /* Before the first start the solver is still all zero. */
    const int blank = !started && d->n == 0 && d->n_controlled == 0;
    if (!full && !blank)
        return fail(problem, size, "integrator dimensions %d/%d, expected %d/%d for solver version %d", d->n,
                    d->n_controlled, states, MECHANICAL_STATES, solver_version);
    if (!isfinite(d->t)) return fail(problem, size, "integrator time is not finite");
    if (check_doubles_finite("state", d->y, SIMULATION_STATES, problem, size)) return 1;
    if (check_doubles_finite("derivative", d->f0, SIMULATION_STATES, problem, size)) return 1;
    if (!(isfinite(d->h) && d->h >= 0.0))
        return fail(problem, size, "integrator step %g is not finite and >= 0", d->h);
    if (d->f0_valid != 0 && d->f0_valid != 1)
        return fail(problem, size, "derivative flag %d is not 0 or 1", d->f0_valid);
    /* Zero only in a blank solver, which the next start initializes. */
    if (!(isfinite(d->previous_error) && (d->previous_error > 0.0 || (blank && d->previous_error == 0.0))))
        return fail(problem, size, "integrator error memory %g is not finite and > 0", d->previous_error);
    if (!counter_ok(d->n_accepted) || !counter_ok(d->n_rejected))
        return fail(problem, size, "step counters %ld/%ld are not within 0 to %lld", d->n_accepted,
                    d->n_rejected, FMU_STATE_COUNTER_CEILING);
    return 0;
}

/* Accumulated times cannot exceed the run so far; the slack covers the rounding of
 * summing step lengths (relative 1e-6 is far above it after any number of steps). */
static int check_event_times(const RideEvents *ev, const Snapshot *s, char *problem, size_t size)
{
    const double times[] = {ev->rim_time, ev->bottom_time, ev->airborne_time};
    const char *const names[] = {"rim time", "bottom-out time", "airborne time"};
    const double elapsed = s->sim.solver.t - s->start_time;
    /* Before a start the events are stale and the start resets them: only the form counts. */
    const double most = s->started ? elapsed + 1e-6 * fabs(elapsed) + 1e-9 : INFINITY;
    for (int i = 0; i < 3; i++)
        if (!(isfinite(times[i]) && times[i] >= 0.0 && times[i] <= most))
            return fail(problem, size, "%s %g is not finite, >= 0 and within the run so far (%g s)",
                        names[i], times[i], elapsed);
    return 0;
}

static int check_events(const RideEvents *ev, const Snapshot *s, char *problem, size_t size)
{
    if (check_event_times(ev, s, problem, size) || check_counts("event counts", ev, problem, size)) return 1;
    const double points[] = {ev->min_x1, ev->min_x2, ev->t, ev->x1, ev->x2};
    const char *const names[] = {"smallest x1", "smallest x2", "event time", "x1 of the last step",
                                 "x2 of the last step"};
    for (int i = 0; i < 5; i++)
        if (!isfinite(points[i])) return fail(problem, size, "%s is not finite", names[i]);
    /* The events follow the integrator point by point. */
    if (s->started && ev->t != s->sim.solver.t)
        return fail(problem, size, "event time %.17g is not the integrator time %.17g", ev->t,
                    s->sim.solver.t);
    return 0;
}

static int check_simulation(const SavedState *saved, char *problem, size_t size)
{
    const Simulation *sim = &saved->snapshot.sim;
    if (!(isfinite(sim->rtol) && sim->rtol > 0.0 && sim->rtol < 1.0))
        return fail(problem, size, "relative tolerance %g is not in (0, 1)", sim->rtol);
    if (!isfinite(sim->y_ground) || !isfinite(sim->y_ground_slope) || !isfinite(sim->input_time))
        return fail(problem, size, "ground input is not finite");
    const TableIdentity *table = &saved->table;
    if (table->in_use != 0 && table->in_use != 1)
        return fail(problem, size, "table flag %d is not 0 or 1", table->in_use);
    if (table->in_use && !(table->rows >= 2 && sim->table_cursor < table->rows))
        return fail(problem, size, "table cursor %zu is not below the table's %llu rows",
                    sim->table_cursor, (unsigned long long)table->rows);
    /* Version 2's integrals only grow; version 1 keeps its integrals in the solver (and these 0). */
    if (!(isfinite(sim->int_gap) && sim->int_gap >= 0.0 && isfinite(sim->int_a1_sq) && sim->int_a1_sq >= 0.0))
        return fail(problem, size, "objective integrals %g/%g are not finite and >= 0", sim->int_gap,
                    sim->int_a1_sq);
    return check_solver(&sim->solver, sim->p.solver_version, saved->snapshot.started, problem, size)
        || check_events(&sim->events, &saved->snapshot, problem, size);
}

/* The host sets Model Exchange's states and time at will: only their form can be checked.
 * The event times are the host's states too, so they are not bounded by the run. */
static int check_model_exchange(const MeRun *me, char *problem, size_t size)
{
    if (!isfinite(me->time)) return fail(problem, size, "Model Exchange time is not finite");
    if (check_doubles_finite("Model Exchange state", me->x, ME_STATES, problem, size)) return 1;
    const RideEvents *ev = &me->events;
    if (check_counts("Model Exchange event counts", ev, problem, size)) return 1;
    const double points[] = {ev->min_x1, ev->min_x2, ev->t, ev->x1, ev->x2, ev->rim_time,
                             ev->bottom_time, ev->airborne_time};
    for (int i = 0; i < 8; i++)
        if (!isfinite(points[i])) return fail(problem, size, "Model Exchange event field %d is not finite", i);
    return 0;
}

int fmu_state_validate(const SavedState *saved, char *problem, size_t problem_size)
{
    if (saved->snapshot.sim.table) return fail(problem, problem_size, "table pointer is set");
    return check_phase(&saved->snapshot, problem, problem_size)
        || check_parameters(&saved->snapshot.sim.p, problem, problem_size)
        || check_simulation(saved, problem, problem_size)
        || check_model_exchange(&saved->snapshot.me, problem, problem_size);
}

static void describe_table(const TerrainTable *table, char *text, size_t size)
{
    if (table) snprintf(text, size, "a table of %zu rows (checksum %016llx)", table->n,
                        (unsigned long long)table->checksum);
    else snprintf(text, size, "no table loaded");
}

static uint64_t name_hash(const char *terrain_file)
{
    return fnv1a64((const uint8_t *)terrain_file, strlen(terrain_file));
}

/* The contents first (the table the ride needs), then the name (what terrain_file reports
 * and what the next start loads): restoring a state does not set terrain_file, since the
 * state holds the table's identity, not the table, so the two must already agree. */
int fmu_state_table_matches(const TableIdentity *saved, const TerrainTable *loaded,
                            const char *terrain_file, char *problem, size_t problem_size)
{
    if (saved->in_use && !(loaded && loaded->n == saved->rows && loaded->checksum == saved->checksum)) {
        char here[96];
        describe_table(loaded, here, sizeof here);
        return fail(problem, problem_size, "the state was saved with a terrain table of %llu rows "
                    "(checksum %016llx) but this instance has %s", (unsigned long long)saved->rows,
                    (unsigned long long)saved->checksum, here);
    }
    if (saved->name_hash != name_hash(terrain_file))
        return fail(problem, problem_size, "the state was saved with another terrain_file than this "
                    "instance's '%s': set terrain_file back to the table the state was made on "
                    "(a state names its table, it does not carry it)", terrain_file);
    return 0;
}

void fmu_state_capture(SavedState *saved, const Snapshot *snapshot, const char *terrain_file,
                       const void *owner)
{
    memset(saved, 0, sizeof *saved);
    saved->magic = FMU_STATE_MAGIC;
    saved->owner = owner;
    saved->snapshot = *snapshot;
    saved->snapshot.sim.table = NULL;
    const TerrainTable *table = snapshot->sim.table;
    saved->table.in_use = table != NULL;
    saved->table.rows = table ? table->n : 0;
    saved->table.checksum = table ? table->checksum : 0;
    saved->table.name_hash = name_hash(terrain_file);
}

/* ---- Decoding ------------------------------------------------------------------------ */

static uint32_t read_u32_at(const uint8_t *bytes, size_t at)
{
    uint32_t value = 0;
    Codec c = {.in = bytes, .at = at, .size = at + 4};
    codec_u32(&c, &value);
    return value;
}

static uint64_t read_u64_at(const uint8_t *bytes, size_t at)
{
    uint64_t value = 0;
    Codec c = {.in = bytes, .at = at, .size = at + 8};
    codec_u64(&c, &value);
    return value;
}

/* A foreign field, fit for a log message: stops at NUL, non-printable bytes become '?'. */
static void printable_copy(char *text, const uint8_t *bytes, size_t count)
{
    size_t i = 0;
    for (; i < count && bytes[i]; i++) text[i] = bytes[i] >= 0x20 && bytes[i] < 0x7f ? (char)bytes[i] : '?';
    text[i] = '\0';
}

/* Magic, version, size, checksum and GUID, in that order, so the message names the first
 * thing wrong. */
static int check_header(const uint8_t *bytes, size_t size, char *problem, size_t problem_size)
{
    const size_t expected = fmu_state_serialized_size();
    if (size < HEADER_SIZE + CHECKSUM_SIZE || memcmp(bytes + MAGIC_AT, STATE_MAGIC, sizeof STATE_MAGIC) != 0)
        return fail(problem, problem_size, "not a state serialized by this FMU build (no QuarterBike "
                    "state header in %zu bytes)", size);
    const uint32_t version = read_u32_at(bytes, VERSION_AT);
    if (version != FORMAT_VERSION)
        return fail(problem, problem_size, "state format version %u, this build reads version %d",
                    version, FORMAT_VERSION);
    const uint32_t declared = read_u32_at(bytes, SIZE_AT);
    if (declared != size)
        return fail(problem, problem_size, "the state says it is %u bytes but %zu were given "
                    "(truncated or padded)", declared, size);
    if (read_u64_at(bytes, size - CHECKSUM_SIZE) != fnv1a64(bytes, size - CHECKSUM_SIZE))
        return fail(problem, problem_size, "checksum mismatch: the serialized state is corrupted");
    char guid[GUID_FIELD] = {0};
    memcpy(guid, QUARTERBIKE_GUID, sizeof QUARTERBIKE_GUID);
    if (memcmp(bytes + GUID_AT, guid, GUID_FIELD) != 0) {
        char theirs[GUID_FIELD + 1];
        printable_copy(theirs, bytes + GUID_AT, GUID_FIELD);
        return fail(problem, problem_size, "the state was saved by another build of the FMU "
                    "(GUID %s), this one is %s", theirs, QUARTERBIKE_GUID);
    }
    if (size != expected)
        return fail(problem, problem_size, "state of %zu bytes, this build's states are %zu", size, expected);
    return 0;
}

int fmu_state_deserialize(const uint8_t *bytes, size_t size, SavedState *saved,
                          char *problem, size_t problem_size)
{
    if (check_header(bytes, size, problem, problem_size)) return 1;
    SavedState decoded;
    memset(&decoded, 0, sizeof decoded);
    Codec c = {.in = bytes, .at = HEADER_SIZE, .size = size - CHECKSUM_SIZE};
    codec_fields(&c, &decoded);
    if (c.overrun || c.at != size - CHECKSUM_SIZE)
        return fail(problem, problem_size, "malformed state fields");
    if (fmu_state_validate(&decoded, problem, problem_size)) return 1;
    decoded.magic = FMU_STATE_MAGIC;
    *saved = decoded;
    return 0;
}
