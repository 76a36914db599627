/*
 * Exercises the FMU's C code through its FMI 2.0 functions, linked directly, for the
 * memory checker: many instantiate / run / fail / free cycles of Co-Simulation and Model
 * Exchange with every kind of misuse, corrupted FMU states among them, in both of
 * Co-Simulation's solver versions (solver_version 1 and 2), and rides that enter every
 * ride-event zone, so that version 2's event search (quartic.c, dense_ride.c) runs.
 * Usage: fmi_harness GOOD_TABLE BAD_TABLE CYCLES. Exit status 0 when every call
 * returned what it should.
 */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_state.h"
#include "guid.h"
#include "model_exchange.h"
#include "variables.h"

static int failures = 0;
static long messages = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env; (void)name; (void)status; (void)category; (void)message;
    messages++;
}

#define EXPECT(call, expected)                                                      \
    do {                                                                            \
        fmi2Status got = (call);                                                    \
        if (got != (expected)) {                                                    \
            fprintf(stderr, "line %d: %s returned %d, expected %d\n", __LINE__, #call, \
                    (int)got, (int)(expected));                                     \
            failures++;                                                             \
        }                                                                           \
    } while (0)

#define CHECK(condition)                                                            \
    do {                                                                            \
        if (!(condition)) {                                                         \
            fprintf(stderr, "line %d: %s is false\n", __LINE__, #condition);        \
            failures++;                                                             \
        }                                                                           \
    } while (0)

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2Component make(void)
{
    return fmi2Instantiate("harness", fmi2CoSimulation, QUARTERBIKE_GUID, "file:///nonexistent/resources",
                           &callbacks, fmi2False, fmi2True);
}

static void set_solver_version(fmi2Component c, int version)
{
    const fmi2ValueReference vr = VR_solver_version;
    const fmi2Integer value = version;
    EXPECT(fmi2SetInteger(c, &vr, 1, &value), fmi2OK);
}

static void good_run(const char *table, int version)
{
    fmi2Component c = make();
    const fmi2ValueReference file_vr = VR_terrain_file, k1_vr = VR_k1;
    const fmi2Real k1 = 5000.0;
    EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    EXPECT(fmi2SetReal(c, &k1_vr, 1, &k1), fmi2OK);
    set_solver_version(c, version);
    EXPECT(fmi2SetupExperiment(c, fmi2True, 1e-4, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 0.5, fmi2True), fmi2OK);

    fmi2FMUstate state = NULL, copy = NULL;
    size_t size = 0;
    EXPECT(fmi2GetFMUstate(c, &state), fmi2OK);
    EXPECT(fmi2SerializedFMUstateSize(c, state, &size), fmi2OK);
    fmi2Byte *bytes = malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, state, bytes, size), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size - 1, &copy), fmi2Error);
    EXPECT(fmi2DoStep(c, 0.5, 0.5, fmi2True), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, copy), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.5, 0.25, fmi2True), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &state), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &copy), fmi2OK);
    free(bytes);

    fmi2Real values[VR_COUNT];
    fmi2ValueReference outputs[] = {VR_y1, VR_a1, VR_int_gap, VR_int_a1_sq, VR_k1};
    EXPECT(fmi2GetReal(c, outputs, 5, values), fmi2OK);
    fmi2String name;
    EXPECT(fmi2GetString(c, &file_vr, 1, &name), fmi2OK);
    EXPECT(fmi2Terminate(c), fmi2OK);
    EXPECT(fmi2Reset(c), fmi2OK);                 /* keeps the parsed table for the next run */
    EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    set_solver_version(c, 3 - version);           /* and the other version after the reset */
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True), fmi2OK);
    fmi2FreeInstance(c);
}

/* ---- Rides through every ride-event zone ---------------------------------------------- */

enum { RIDE_REALS = 5, RIDE_COUNTS = 3 };
static const fmi2ValueReference ride_reals[RIDE_REALS] = {VR_rim_time, VR_bottom_time, VR_airborne_time,
                                                          VR_int_gap, VR_int_a1_sq};
static const fmi2ValueReference ride_counts[RIDE_COUNTS] = {VR_rim_strikes, VR_bottom_outs, VR_top_outs};

/* A soft, lightly damped design that strikes the rim, bottoms out, tops out and leaves the
 * ground on a rough table, in the given solver version, initialized at the FMU's default
 * tolerance. */
static fmi2Component soft_ride(const char *table, int version)
{
    fmi2Component c = make();
    const fmi2ValueReference design_vr[] = {VR_k1, VR_k2, VR_b_RH, VR_b_RL, VR_b_CL, VR_b_CH};
    const fmi2Real design[] = {2500.0, 3000.0, 200.0, 200.0, 200.0, 200.0};
    const fmi2ValueReference file_vr = VR_terrain_file;
    EXPECT(fmi2SetReal(c, design_vr, 6, design), fmi2OK);
    set_solver_version(c, version);
    if (table) EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    return c;
}

/* One communication step of a ride: the zone times (and, in version 2, whose integrals
 * cannot decrease, the objective integrals) are no less than before. */
static void ride_step(fmi2Component c, int version, double t, double h, fmi2Real before[RIDE_REALS])
{
    fmi2Real now[RIDE_REALS];
    EXPECT(fmi2DoStep(c, t, h, fmi2True), fmi2OK);
    EXPECT(fmi2GetReal(c, ride_reals, RIDE_REALS, now), fmi2OK);
    for (int i = 0; i < RIDE_REALS; i++) {
        if (i < 3 || version == 2) CHECK(now[i] >= before[i]);
        before[i] = now[i];
    }
    CHECK(now[0] + now[2] <= (t + h) * (1.0 + 1e-12));     /* on the rim and airborne are disjoint */
}

/* The counts of the ride: each zone entered at least once. */
static void entered_every_zone(fmi2Component c)
{
    fmi2Integer counts[RIDE_COUNTS];
    fmi2Real reals[RIDE_REALS];
    EXPECT(fmi2GetInteger(c, ride_counts, RIDE_COUNTS, counts), fmi2OK);
    EXPECT(fmi2GetReal(c, ride_reals, RIDE_REALS, reals), fmi2OK);
    CHECK(counts[0] > 0 && counts[1] > 0 && counts[2] > 0);
    CHECK(reals[0] > 0.0 && reals[1] > 0.0 && reals[2] > 0.0 && reals[3] > 0.0);
}

/* The soft design on the table in 10 ms steps, and on the y_ground input, a swell given
 * with its slope at each step; then a state saved mid-ride continues bit for bit. */
static void event_rides(const char *table, int version)
{
    fmi2Real before[RIDE_REALS] = {0.0, 0.0, 0.0, 0.0, 0.0};
    fmi2Component c = soft_ride(table, version);
    for (int k = 0; k < 150; k++) ride_step(c, version, k * 0.01, 0.01, before);
    entered_every_zone(c);

    fmi2FMUstate state = NULL;
    fmi2Real first[RIDE_REALS], again[RIDE_REALS];
    EXPECT(fmi2GetFMUstate(c, &state), fmi2OK);
    EXPECT(fmi2DoStep(c, 1.5, 0.5, fmi2True), fmi2OK);
    EXPECT(fmi2GetReal(c, ride_reals, RIDE_REALS, first), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, state), fmi2OK);
    EXPECT(fmi2DoStep(c, 1.5, 0.5, fmi2True), fmi2OK);
    EXPECT(fmi2GetReal(c, ride_reals, RIDE_REALS, again), fmi2OK);
    CHECK(memcmp(first, again, sizeof first) == 0);
    EXPECT(fmi2FreeFMUstate(c, &state), fmi2OK);
    fmi2FreeInstance(c);

    memset(before, 0, sizeof before);
    c = soft_ride(NULL, version);
    const fmi2ValueReference ground_vr = VR_y_ground;
    const fmi2Integer order = 1;
    for (int k = 0; k < 150; k++) {
        const double t = k * 0.01, w = 2.0 * 3.14159265358979 * 3.0;
        const fmi2Real ground = 0.04 * sin(w * t) + 0.04 * (sin(7.3 * w * t) > 0.9), slope = 0.04 * w * cos(w * t);
        EXPECT(fmi2SetReal(c, &ground_vr, 1, &ground), fmi2OK);
        EXPECT(fmi2SetRealInputDerivatives(c, &ground_vr, 1, &order, &slope), fmi2OK);
        ride_step(c, version, t, 0.01, before);
    }
    entered_every_zone(c);
    fmi2FreeInstance(c);
}

static void failing_runs(const char *good_table, const char *bad_table)
{
    fmi2Component c = make();
    const fmi2ValueReference file_vr = VR_terrain_file, steps_vr = VR_max_steps, m1_vr = VR_m1,
                             unknown = 12345, slope_vr = VR_y_ground;
    const fmi2Real negative = -1.0, slope = 0.3;
    const fmi2Integer few = 5, order = 1;
    fmi2Real value;

    EXPECT(fmi2DoStep(c, 0.0, 1.0, fmi2True), fmi2Error);           /* wrong state */
    EXPECT(fmi2SetReal(c, &m1_vr, 1, &negative), fmi2Error);        /* unphysical */
    EXPECT(fmi2SetReal(c, &unknown, 1, &negative), fmi2Error);      /* unknown reference */
    EXPECT(fmi2SetReal(c, NULL, 1, &negative), fmi2Error);          /* null pointer */
    EXPECT(fmi2SetReal(NULL, &m1_vr, 1, &negative), fmi2Error);
    EXPECT(fmi2SetRealInputDerivatives(c, &slope_vr, 1, &order, &slope), fmi2OK);
    EXPECT(fmi2SetString(c, &file_vr, 1, &bad_table), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2Error);               /* malformed table */
    EXPECT(fmi2Reset(c), fmi2OK);
    EXPECT(fmi2SetString(c, &file_vr, 1, &good_table), fmi2OK);
    EXPECT(fmi2SetInteger(c, &steps_vr, 1, &few), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2GetReal(c, &unknown, 1, &value), fmi2Error);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 10.0, fmi2True), fmi2Discard);        /* max_steps */
    EXPECT(fmi2DoStep(c, 0.0, 10.0, fmi2True), fmi2Error);          /* after the discard */
    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &value), fmi2OK);
    EXPECT(fmi2CancelStep(c), fmi2Error);
    EXPECT(fmi2GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, NULL), fmi2Error);
    fmi2FreeInstance(c);

    /* Refused instantiations allocate nothing that outlives them. */
    if (fmi2Instantiate("x", (fmi2Type)7, QUARTERBIKE_GUID, NULL, &callbacks, 0, 0)) failures++;
    if (fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", NULL, &callbacks, 0, 0)) failures++;
    if (fmi2Instantiate("x", fmi2CoSimulation, QUARTERBIKE_GUID, NULL, NULL, 0, 0)) failures++;
    if (fmi2Instantiate("x", fmi2CoSimulation, QUARTERBIKE_GUID, "file:///x/%2", &callbacks, 0, 0))
        failures++;                                                 /* malformed resource URI */
    fmi2FreeInstance(NULL);
}

/* An instance on the y_ground input with a slope, stepped to 0.1 s. */
static fmi2Component running_on_input(int version)
{
    fmi2Component c = make();
    const fmi2ValueReference ground_vr = VR_y_ground;
    const fmi2Real slope = 0.2;
    const fmi2Integer order = 1;
    set_solver_version(c, version);
    EXPECT(fmi2SetupExperiment(c, fmi2True, 1e-4, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2SetRealInputDerivatives(c, &ground_vr, 1, &order, &slope), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True), fmi2OK);
    return c;
}

/* Use a restored state as its interface does: any status is fine, a crash or a leak is not. */
static void use_restored(fmi2Component c, Interface interface)
{
    fmi2Real time, der[ME_STATES], z[EVENT_INDICATORS];
    fmi2EventInfo info;
    if (interface == INTERFACE_CO_SIMULATION) {
        EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &time), fmi2OK);
        fmi2DoStep(c, time, 0.01, fmi2True);   /* may discard: the flip can be unphysical */
    } else {
        EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &time), fmi2Error);  /* CS only */
    }
    fmi2GetDerivatives(c, der, ME_STATES);  /* Model Exchange states; errors elsewhere */
    fmi2GetEventIndicators(c, z, EVENT_INDICATORS);
    fmi2NewDiscreteStates(c, &info);
}

/* Serialized states with every single bit flipped: refused, and nothing allocated. Flipped
 * and resealed, they reach the field checks: a state accepted there must run safely. */
static void flipped_serialized_states(fmi2Component c, fmi2FMUstate good, Interface interface)
{
    size_t size = 0;
    EXPECT(fmi2SerializedFMUstateSize(c, good, &size), fmi2OK);
    fmi2Byte *bytes = malloc(size), *corrupt = malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, good, bytes, size - 1), fmi2Error);
    EXPECT(fmi2SerializeFMUstate(c, good, bytes, size), fmi2OK);
    fmi2FMUstate bad = NULL;
    for (size_t i = 0; i < size; i++) {
        for (int bit = 0; bit < 8; bit++) {
            memcpy(corrupt, bytes, size);
            corrupt[i] = (fmi2Byte)(corrupt[i] ^ (1 << bit));
            EXPECT(fmi2DeSerializeFMUstate(c, corrupt, size, &bad), fmi2Error);
            fmu_state_reseal((uint8_t *)corrupt, size);
            if (fmi2DeSerializeFMUstate(c, corrupt, size, &bad) == fmi2OK) {
                /* A flip may be a valid but slow setting (tiny abs_tol, huge max_steps). */
                SavedState *accepted = bad;
                if (accepted->snapshot.sim.p.max_steps > 500) accepted->snapshot.sim.p.max_steps = 500;
                /* The interface field may flip to the other one, and terrain_file's hash to
                 * another name's, which this instance refuses. */
                const SavedState *reference = good;
                if (accepted->snapshot.interface == interface
                    && accepted->table.name_hash == reference->table.name_hash) {
                    EXPECT(fmi2SetFMUstate(c, bad), fmi2OK);
                    use_restored(c, interface);
                } else {
                    EXPECT(fmi2SetFMUstate(c, bad), fmi2Error);
                }
                EXPECT(fmi2SetFMUstate(c, good), fmi2OK);
            }
        }
    }
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &bad), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &bad), fmi2OK);
    free(corrupt);
    free(bytes);
}

/* The host may overwrite the state it holds: each kind of damage is refused on set. */
static void damaged_in_memory_states(fmi2Component c, fmi2Component other)
{
    fmi2FMUstate copy = NULL;
    EXPECT(fmi2GetFMUstate(c, &copy), fmi2OK);
    SavedState *saved = copy;
    saved->snapshot.sim.solver.n = 100;
    EXPECT(fmi2SetFMUstate(c, copy), fmi2Error);
    EXPECT(fmi2GetFMUstate(c, &copy), fmi2OK);
    saved->snapshot.phase = 0;
    EXPECT(fmi2SetFMUstate(c, copy), fmi2Error);
    EXPECT(fmi2GetFMUstate(c, &copy), fmi2OK);
    saved->snapshot.sim.solver.y[0] = NAN;
    EXPECT(fmi2SetFMUstate(c, copy), fmi2Error);
    EXPECT(fmi2GetFMUstate(c, &copy), fmi2OK);
    saved->snapshot.sim.table_cursor = 7;
    saved->table.in_use = 1;
    saved->table.rows = 10;
    EXPECT(fmi2SetFMUstate(c, copy), fmi2Error);   /* no table loaded here */
    EXPECT(fmi2SetFMUstate(other, copy), fmi2Error);
    EXPECT(fmi2FreeFMUstate(other, &copy), fmi2Error);
    saved->magic = 0;
    EXPECT(fmi2SetFMUstate(c, copy), fmi2Error);
    EXPECT(fmi2FreeFMUstate(c, &copy), fmi2Error);
    EXPECT(fmi2GetFMUstate(c, &copy), fmi2Error);
    saved->magic = FMU_STATE_MAGIC;
    EXPECT(fmi2FreeFMUstate(c, &copy), fmi2OK);
    if (copy) failures++;
}

static void corrupted_states(const char *good_table, int version)
{
    fmi2Component c = running_on_input(version), other = running_on_input(version);
    fmi2FMUstate good = NULL;
    EXPECT(fmi2GetFMUstate(c, &good), fmi2OK);
    flipped_serialized_states(c, good, INTERFACE_CO_SIMULATION);
    damaged_in_memory_states(c, other);

    /* A state with a table, refused where none is loaded. */
    fmi2Component tabled = make();
    const fmi2ValueReference file_vr = VR_terrain_file;
    EXPECT(fmi2SetString(tabled, &file_vr, 1, &good_table), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(tabled), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(tabled), fmi2OK);
    fmi2FMUstate with_table = NULL, moved = NULL;
    EXPECT(fmi2GetFMUstate(tabled, &with_table), fmi2OK);
    fmi2Byte bytes[4096];
    size_t size = 0;
    EXPECT(fmi2SerializedFMUstateSize(tabled, with_table, &size), fmi2OK);
    EXPECT(fmi2SerializeFMUstate(tabled, with_table, bytes, sizeof bytes), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &moved), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, moved), fmi2Error);
    EXPECT(fmi2FreeFMUstate(c, &moved), fmi2OK);
    EXPECT(fmi2FreeFMUstate(tabled, &with_table), fmi2OK);
    fmi2FreeInstance(tabled);

    /* After all that the instance is whole: restore, step, reset. */
    EXPECT(fmi2SetFMUstate(c, good), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.1, 0.1, fmi2True), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &good), fmi2OK);
    EXPECT(fmi2Reset(c), fmi2OK);
    fmi2FreeInstance(other);
    fmi2FreeInstance(c);
}

/* Parameters too large for double precision, and steps below the integrator's floor. */
static void extreme_runs(void)
{
    fmi2Component c = make();
    const fmi2ValueReference vr[] = {VR_spring_length, VR_tire_thickness}, mode_vr = VR_start_mode;
    const fmi2Real huge[] = {1e308, 1e308};
    const fmi2Integer unloaded = 1;
    EXPECT(fmi2SetReal(c, vr, 2, huge), fmi2OK);
    EXPECT(fmi2SetInteger(c, &mode_vr, 1, &unloaded), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2Error);
    EXPECT(fmi2Reset(c), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 1e-15, fmi2True), fmi2OK);
    EXPECT(fmi2DoStep(c, 1e-15, 0.1, fmi2True), fmi2OK);
    fmi2FreeInstance(c);
}

/* ---- What a strict importer relies on ----------------------------------------------- */

/* A defined stop time: steps summed up to it succeed (within the rounding of the sum),
 * a step past it is an Error and leaves the instance usable; a stop time before the start
 * is refused. */
static void stop_time_in_co_simulation(void)
{
    fmi2Component c = make();
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 1.0, fmi2True, 0.5), fmi2Error);
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, NAN), fmi2Error);
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 1.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    double t = 0.0;
    for (int k = 0; k < 10; k++, t += 0.1) EXPECT(fmi2DoStep(c, t, 0.1, fmi2True), fmi2OK);
    CHECK(t != 1.0);                               /* the sum of ten 0.1 s steps rounds */
    const long before = messages;
    EXPECT(fmi2DoStep(c, t, 1e-3, fmi2True), fmi2Error);
    CHECK(messages == before + 1);
    EXPECT(fmi2DoStep(c, t, 1.0 - t, fmi2True), fmi2OK);      /* the rest, to the stop time */
    fmi2Real time;
    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &time), fmi2OK);
    CHECK(time == 1.0);
    fmi2FreeInstance(c);
}

/* Counters at the edge of their type, in a state made by this instance: refused. */
static void counters_at_their_limit(void)
{
    fmi2Component c = running_on_input(2);
    fmi2FMUstate state = NULL;
    EXPECT(fmi2GetFMUstate(c, &state), fmi2OK);
    SavedState *saved = state;
    long *const counters[] = {&saved->snapshot.sim.solver.n_accepted, &saved->snapshot.sim.solver.n_rejected,
                              &saved->snapshot.sim.events.rim_strikes, &saved->snapshot.sim.events.top_outs,
                              &saved->snapshot.me.events.bottom_outs};
    for (size_t i = 0; i < sizeof counters / sizeof counters[0]; i++) {
        const long kept = *counters[i];
        *counters[i] = LONG_MAX;
        EXPECT(fmi2SetFMUstate(c, state), fmi2Error);
        *counters[i] = LONG_MIN;
        EXPECT(fmi2SetFMUstate(c, state), fmi2Error);
        *counters[i] = kept;
    }
    EXPECT(fmi2SetFMUstate(c, state), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.1, 0.1, fmi2True), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &state), fmi2OK);
    fmi2FreeInstance(c);
}

/* A state names the terrain_file it was made with: restored after terrain_file names
 * another table, it is refused (the instance still holds the old table, not yet replaced);
 * with the name set back it is restored. */
static void state_and_table_identity(const char *table, const char *other_table)
{
    fmi2Component c = make();
    const fmi2ValueReference file_vr = VR_terrain_file;
    EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 0.2, fmi2True), fmi2OK);
    fmi2FMUstate state = NULL;
    EXPECT(fmi2GetFMUstate(c, &state), fmi2OK);
    EXPECT(fmi2Reset(c), fmi2OK);
    EXPECT(fmi2SetString(c, &file_vr, 1, &other_table), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, state), fmi2Error);
    fmi2String name = NULL;
    EXPECT(fmi2GetString(c, &file_vr, 1, &name), fmi2OK);
    CHECK(name && strcmp(name, other_table) == 0);
    EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, state), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.2, 0.1, fmi2True), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &state), fmi2OK);
    fmi2FreeInstance(c);
}

/* ---- Model Exchange ------------------------------------------------------------------ */

static fmi2Component make_me(void)
{
    return fmi2Instantiate("harness-me", fmi2ModelExchange, QUARTERBIKE_GUID, "file:///nonexistent/resources",
                           &callbacks, fmi2False, fmi2True);
}

static void event_update(fmi2Component c)
{
    fmi2EventInfo info;
    EXPECT(fmi2EnterEventMode(c), fmi2OK);
    EXPECT(fmi2NewDiscreteStates(c, &info), fmi2OK);
    if (info.newDiscreteStatesNeeded || info.terminateSimulation || info.nextEventTimeDefined) failures++;
    EXPECT(fmi2EnterContinuousTimeMode(c), fmi2OK);
}

/* A host's loop, forward Euler with 0.1 ms steps, an event update at each sign change of
 * an event indicator. Returns the time reached. */
static double integrate(fmi2Component c, double t, double t_end)
{
    const double h = 1e-4;
    fmi2Real x[ME_STATES], der[ME_STATES], z[EVENT_INDICATORS], z_before[EVENT_INDICATORS];
    EXPECT(fmi2GetEventIndicators(c, z_before, EVENT_INDICATORS), fmi2OK);
    for (; t < t_end - 0.5 * h; t += h) {
        EXPECT(fmi2GetContinuousStates(c, x, ME_STATES), fmi2OK);
        EXPECT(fmi2GetDerivatives(c, der, ME_STATES), fmi2OK);
        for (int i = 0; i < ME_STATES; i++) x[i] += h * der[i];
        EXPECT(fmi2SetTime(c, t + h), fmi2OK);
        EXPECT(fmi2SetContinuousStates(c, x, ME_STATES), fmi2OK);
        fmi2Boolean enter = fmi2True, terminate = fmi2True;
        EXPECT(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate), fmi2OK);
        if (terminate) failures++;
        EXPECT(fmi2GetEventIndicators(c, z, EVENT_INDICATORS), fmi2OK);
        int crossed = enter;     /* a step event: the FMU saw the zones change */
        for (int i = 0; i < EVENT_INDICATORS; i++) crossed |= (z[i] > 0.0) != (z_before[i] > 0.0);
        if (crossed) event_update(c);
        memcpy(z_before, z, sizeof z);
    }
    return t;
}

/* Initialized, through the initial event update, in Continuous-Time Mode at t = 0. */
static fmi2Component me_running(const char *table)
{
    fmi2Component c = make_me();
    const fmi2ValueReference file_vr = VR_terrain_file;
    fmi2Real x[ME_STATES], nominals[ME_STATES];
    if (table) EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    EXPECT(fmi2GetNominalsOfContinuousStates(c, nominals, ME_STATES), fmi2OK);
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2GetContinuousStates(c, x, ME_STATES), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    fmi2EventInfo info;
    EXPECT(fmi2NewDiscreteStates(c, &info), fmi2OK);
    EXPECT(fmi2EnterContinuousTimeMode(c), fmi2OK);
    return c;
}

static void model_exchange_run(const char *table)
{
    fmi2Component c = me_running(table);
    double t = integrate(c, 0.0, 0.1);

    /* The FMU state in Continuous-Time Mode: save, run on, restore, run again. */
    fmi2FMUstate state = NULL, copy = NULL;
    size_t size = 0;
    EXPECT(fmi2GetFMUstate(c, &state), fmi2OK);
    EXPECT(fmi2SerializedFMUstateSize(c, state, &size), fmi2OK);
    fmi2Byte *bytes = malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, state, bytes, size), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy), fmi2OK);
    integrate(c, t, t + 0.05);
    EXPECT(fmi2SetFMUstate(c, copy), fmi2OK);
    t = integrate(c, t, t + 0.05);
    EXPECT(fmi2FreeFMUstate(c, &state), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &copy), fmi2OK);
    free(bytes);

    fmi2Real values[4];
    fmi2Integer counts[3];
    const fmi2ValueReference reals[] = {VR_int_gap, VR_int_a1_sq, VR_rim_time, VR_a1_sq};
    const fmi2ValueReference integers[] = {VR_rim_strikes, VR_bottom_outs, VR_top_outs};
    EXPECT(fmi2GetReal(c, reals, 4, values), fmi2OK);
    EXPECT(fmi2GetInteger(c, integers, 3, counts), fmi2OK);
    EXPECT(fmi2Terminate(c), fmi2OK);
    fmi2Real x[ME_STATES];
    EXPECT(fmi2GetContinuousStates(c, x, ME_STATES), fmi2OK);   /* allowed after Terminate */
    EXPECT(fmi2Reset(c), fmi2OK);
    fmi2FreeInstance(c);
}

/* A defined stop time in Model Exchange: the host integrates up to it, fmi2SetTime past
 * it is an Error, and the instance goes on from where it was. */
static void stop_time_in_model_exchange(void)
{
    fmi2Component c = make_me();
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 0.01), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    fmi2EventInfo info;
    EXPECT(fmi2NewDiscreteStates(c, &info), fmi2OK);
    EXPECT(fmi2EnterContinuousTimeMode(c), fmi2OK);
    integrate(c, 0.0, 0.01);
    EXPECT(fmi2SetTime(c, 0.0101), fmi2Error);
    EXPECT(fmi2SetTime(c, 0.01), fmi2OK);
    fmi2Real der[ME_STATES];
    EXPECT(fmi2GetDerivatives(c, der, ME_STATES), fmi2OK);
    fmi2FreeInstance(c);
}

/* Each Model Exchange function called where it must not be, or with bad arguments. */
static void model_exchange_misuse(void)
{
    fmi2Component c = make_me(), cs = make();
    fmi2Real x[ME_STATES], z[EVENT_INDICATORS];
    fmi2EventInfo info;
    fmi2Boolean enter, terminate;
    const fmi2ValueReference slope_vr = VR_y_ground;
    const fmi2Integer order = 1;
    const fmi2Real slope = 0.1;

    EXPECT(fmi2SetTime(c, 0.0), fmi2Error);                                /* instantiated */
    EXPECT(fmi2SetContinuousStates(c, x, ME_STATES), fmi2Error);
    EXPECT(fmi2GetDerivatives(c, x, ME_STATES), fmi2Error);
    EXPECT(fmi2NewDiscreteStates(c, &info), fmi2Error);
    EXPECT(fmi2EnterContinuousTimeMode(c), fmi2Error);
    EXPECT(fmi2SetRealInputDerivatives(c, &slope_vr, 1, &order, &slope), fmi2Error);  /* CS only */
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2GetContinuousStates(c, x, ME_STATES - 1), fmi2Error);       /* wrong count */
    EXPECT(fmi2GetEventIndicators(c, NULL, EVENT_INDICATORS), fmi2Error);  /* null array */
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True), fmi2Error);                  /* a CS function */
    EXPECT(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate), fmi2Error);  /* event mode */
    EXPECT(fmi2SetContinuousStates(c, x, ME_STATES), fmi2Error);
    EXPECT(fmi2EnterEventMode(c), fmi2Error);
    EXPECT(fmi2NewDiscreteStates(c, NULL), fmi2Error);
    EXPECT(fmi2NewDiscreteStates(c, &info), fmi2OK);
    EXPECT(fmi2EnterContinuousTimeMode(c), fmi2OK);
    EXPECT(fmi2GetContinuousStates(c, x, ME_STATES), fmi2OK);
    x[2] = NAN;
    EXPECT(fmi2SetContinuousStates(c, x, ME_STATES), fmi2Error);            /* not finite */
    EXPECT(fmi2SetContinuousStates(c, NULL, ME_STATES), fmi2Error);
    EXPECT(fmi2SetTime(c, INFINITY), fmi2Error);
    EXPECT(fmi2CompletedIntegratorStep(c, fmi2True, NULL, &terminate), fmi2Error);
    EXPECT(fmi2GetEventIndicators(c, z, EVENT_INDICATORS + 1), fmi2Error);

    /* The Co-Simulation functions, each refused by a Model Exchange instance. */
    fmi2Status status;
    fmi2Real real;
    fmi2Integer integer;
    fmi2Boolean boolean;
    fmi2String string;
    const long before = messages;
    EXPECT(fmi2GetStatus(c, fmi2DoStepStatus, &status), fmi2Error);
    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &real), fmi2Error);
    EXPECT(fmi2GetIntegerStatus(c, fmi2DoStepStatus, &integer), fmi2Error);
    EXPECT(fmi2GetBooleanStatus(c, fmi2Terminated, &boolean), fmi2Error);
    EXPECT(fmi2GetStringStatus(c, fmi2PendingStatus, &string), fmi2Error);
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True), fmi2Error);
    EXPECT(fmi2CancelStep(c), fmi2Error);
    EXPECT(fmi2SetRealInputDerivatives(c, &slope_vr, 1, &order, &slope), fmi2Error);
    EXPECT(fmi2GetRealOutputDerivatives(c, &slope_vr, 1, &order, &real), fmi2Error);
    CHECK(messages - before == 9);                                            /* each logged */

    /* States do not cross interfaces. */
    fmi2FMUstate me_state = NULL, cs_state = NULL, moved = NULL;
    fmi2Byte bytes[4096];
    size_t size = 0;
    EXPECT(fmi2GetFMUstate(c, &me_state), fmi2OK);
    EXPECT(fmi2SerializedFMUstateSize(c, me_state, &size), fmi2OK);
    EXPECT(fmi2SerializeFMUstate(c, me_state, bytes, sizeof bytes), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(cs, bytes, size, &moved), fmi2OK);
    EXPECT(fmi2SetFMUstate(cs, moved), fmi2Error);
    EXPECT(fmi2GetFMUstate(cs, &cs_state), fmi2OK);
    EXPECT(fmi2SerializeFMUstate(cs, cs_state, bytes, sizeof bytes), fmi2OK);
    EXPECT(fmi2FreeFMUstate(cs, &moved), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &moved), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, moved), fmi2Error);
    EXPECT(fmi2FreeFMUstate(c, &moved), fmi2OK);

    /* A Co-Simulation instance refuses the Model Exchange functions, even in Initialization Mode. */
    EXPECT(fmi2EnterInitializationMode(cs), fmi2OK);
    EXPECT(fmi2GetDerivatives(cs, x, ME_STATES), fmi2Error);
    EXPECT(fmi2GetNominalsOfContinuousStates(cs, x, ME_STATES), fmi2Error);
    EXPECT(fmi2ExitInitializationMode(cs), fmi2OK);
    EXPECT(fmi2SetTime(cs, 0.0), fmi2Error);
    EXPECT(fmi2EnterEventMode(cs), fmi2Error);
    EXPECT(fmi2FreeFMUstate(cs, &cs_state), fmi2OK);

    /* Corrupted Model Exchange states, then the instance is whole. */
    flipped_serialized_states(c, me_state, INTERFACE_MODEL_EXCHANGE);
    EXPECT(fmi2SetFMUstate(c, me_state), fmi2OK);
    integrate(c, 0.0, 0.01);
    EXPECT(fmi2FreeFMUstate(c, &me_state), fmi2OK);
    fmi2FreeInstance(cs);
    fmi2FreeInstance(c);
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s GOOD_TABLE BAD_TABLE CYCLES\n", argv[0]);
        return 2;
    }
    const int cycles = atoi(argv[3]);
    for (int i = 0; i < cycles; i++) {
        for (int version = 1; version <= 2; version++) {
            good_run(argv[1], version);
            event_rides(argv[1], version);
            corrupted_states(argv[1], version);
        }
        failing_runs(argv[1], argv[2]);
        extreme_runs();
        model_exchange_run(argv[1]);
        model_exchange_run(NULL);
        model_exchange_misuse();
        stop_time_in_co_simulation();
        stop_time_in_model_exchange();
        counters_at_their_limit();
        state_and_table_identity(argv[1], argv[2]);
    }
    /* Two instances alive at once. */
    fmi2Component a = make(), b = make();
    fmi2FreeInstance(b);
    fmi2FreeInstance(a);
    printf("%d cycles, %ld log messages, %d unexpected results\n", cycles, messages, failures);
    return failures ? 1 : 0;
}
