/*
 * Exercises the FMU's C code through its FMI 3.0 functions, linked directly, for the
 * memory checker: Co-Simulation and Model Exchange runs, every kind of misuse, the
 * functions for what the model does not have, and corrupted FMU states, in both of
 * Co-Simulation's solver versions (solver_version 1 and 2), and a ride through every
 * ride-event zone, so that version 2's event search (quartic.c, dense_ride.c) runs.
 * Usage: fmi3_harness GOOD_TABLE BAD_TABLE CYCLES (absolute paths). Exit status 0 when
 * every call returned what it should.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_state.h"
#include "guid.h"
#include "model_exchange.h"
#include "variables.h"

static int failures = 0;
static long messages = 0;

/* FMI 3.0 messages are plain text: the core's escapes must not reach the host. */
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)status; (void)category;
    messages++;
    if (!message || !message[0] || strstr(message, "%%")) {
        fprintf(stderr, "bad log message '%s'\n", message ? message : "(null)");
        failures++;
    }
}

#define EXPECT(call, expected)                                                      \
    do {                                                                            \
        fmi3Status got = (call);                                                    \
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

enum {
#define INDEPENDENT(name, vr, unit, description) VR_TIME = vr,
#include "variables.def"
};

static fmi3Instance make_cs(void)
{
    return fmi3InstantiateCoSimulation("harness3", QUARTERBIKE_GUID, "/nonexistent/resources/", fmi3False,
                                       fmi3True, fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
}

static fmi3Instance make_me(void)
{
    return fmi3InstantiateModelExchange("harness3-me", QUARTERBIKE_GUID, "/nonexistent/resources/",
                                        fmi3False, fmi3True, NULL, logger);
}

static void set_solver_version(fmi3Instance c, int version)
{
    const fmi3ValueReference vr = VR_solver_version;
    const fmi3Int32 value = version;
    EXPECT(fmi3SetInt32(c, &vr, 1, &value, 1), fmi3OK);
}

static fmi3Status step(fmi3Instance c, double t, double h, double *reached)
{
    fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
    const fmi3Status status = fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, reached);
    if (status != fmi3Error) CHECK(!event && !early && terminate == (status == fmi3Discard));
    return status;
}

/* Save, serialize, deserialize; restore the copy after running on: the run repeats. */
static void state_round_trip(fmi3Instance c, double t)
{
    fmi3FMUState state = NULL, copy = NULL;
    size_t size = 0;
    double reached, first, again;
    const fmi3ValueReference vr = VR_int_a1_sq;
    EXPECT(fmi3GetFMUState(c, &state), fmi3OK);
    EXPECT(fmi3SerializedFMUStateSize(c, state, &size), fmi3OK);
    fmi3Byte *bytes = malloc(size);
    EXPECT(fmi3SerializeFMUState(c, state, bytes, size), fmi3OK);
    EXPECT(fmi3DeserializeFMUState(c, bytes, size, &copy), fmi3OK);
    EXPECT(fmi3DeserializeFMUState(c, bytes, size - 1, &copy), fmi3Error);
    EXPECT(step(c, t, 0.25, &reached), fmi3OK);
    EXPECT(fmi3GetFloat64(c, &vr, 1, &first, 1), fmi3OK);
    EXPECT(fmi3SetFMUState(c, copy), fmi3OK);
    EXPECT(step(c, t, 0.25, &reached), fmi3OK);
    EXPECT(fmi3GetFloat64(c, &vr, 1, &again, 1), fmi3OK);
    CHECK(first == again);
    EXPECT(fmi3FreeFMUState(c, &state), fmi3OK);
    EXPECT(fmi3FreeFMUState(c, &copy), fmi3OK);
    CHECK(!state && !copy);
    free(bytes);
}

static void co_simulation_run(const char *table, int version)
{
    fmi3Instance c = make_cs();
    const fmi3ValueReference file_vr = VR_terrain_file, k1_vr = VR_k1, mode_vr = VR_start_mode;
    const fmi3Float64 k1 = 5000.0;
    const fmi3Int32 mode = 0;
    EXPECT(fmi3SetString(c, &file_vr, 1, &table, 1), fmi3OK);
    EXPECT(fmi3SetFloat64(c, &k1_vr, 1, &k1, 1), fmi3OK);
    EXPECT(fmi3SetInt32(c, &mode_vr, 1, &mode, 1), fmi3OK);
    set_solver_version(c, version);
    EXPECT(fmi3EnterInitializationMode(c, fmi3True, 1e-4, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    double reached = -1.0;
    EXPECT(step(c, 0.0, 0.5, &reached), fmi3OK);
    CHECK(reached == 0.5);
    state_round_trip(c, 0.5);

    const fmi3ValueReference reals[] = {VR_TIME, VR_y1, VR_int_gap, VR_int_a1_sq, VR_k1};
    fmi3Float64 values[5];
    EXPECT(fmi3GetFloat64(c, reals, 5, values, 5), fmi3OK);
    CHECK(values[0] == 0.75 && values[4] == k1);
    const fmi3ValueReference counts[] = {VR_n_steps, VR_rim_strikes};
    fmi3Int32 n[2];
    EXPECT(fmi3GetInt32(c, counts, 2, n, 2), fmi3OK);
    CHECK(n[0] > 0);
    fmi3String name = NULL;
    EXPECT(fmi3GetString(c, &file_vr, 1, &name, 1), fmi3OK);
    CHECK(name && strcmp(name, table) == 0);
    EXPECT(fmi3Terminate(c), fmi3OK);
    EXPECT(fmi3Reset(c), fmi3OK);                 /* keeps the parsed table for the next run */
    EXPECT(fmi3SetString(c, &file_vr, 1, &table, 1), fmi3OK);
    set_solver_version(c, 3 - version);           /* and the other version after the reset */
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3True, 1.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    EXPECT(step(c, 0.0, 0.1, &reached), fmi3OK);
    fmi3FreeInstance(c);
}

/* A soft, lightly damped design on the rough table in 10 ms steps, in the given solver
 * version: it enters every zone; the zone times (and in version 2 the integrals, which
 * cannot decrease) never decrease; a state saved mid-ride continues bit for bit. */
static void event_ride(const char *table, int version)
{
    fmi3Instance c = make_cs();
    const fmi3ValueReference design_vr[] = {VR_k1, VR_k2, VR_b_RH, VR_b_RL, VR_b_CL, VR_b_CH};
    const fmi3Float64 design[] = {2500.0, 3000.0, 200.0, 200.0, 200.0, 200.0};
    const fmi3ValueReference file_vr = VR_terrain_file;
    const fmi3ValueReference reals[] = {VR_rim_time, VR_bottom_time, VR_airborne_time, VR_int_gap, VR_int_a1_sq};
    const fmi3ValueReference counts_vr[] = {VR_rim_strikes, VR_bottom_outs, VR_top_outs};
    fmi3Float64 before[5] = {0.0, 0.0, 0.0, 0.0, 0.0}, now[5], again[5];
    fmi3Int32 counts[3];
    double reached;
    EXPECT(fmi3SetFloat64(c, design_vr, 6, design, 6), fmi3OK);
    EXPECT(fmi3SetString(c, &file_vr, 1, &table, 1), fmi3OK);
    set_solver_version(c, version);
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    for (int k = 0; k < 150; k++) {
        EXPECT(step(c, k * 0.01, 0.01, &reached), fmi3OK);
        EXPECT(fmi3GetFloat64(c, reals, 5, now, 5), fmi3OK);
        for (int i = 0; i < 5; i++) {
            if (i < 3 || version == 2) CHECK(now[i] >= before[i]);
            before[i] = now[i];
        }
        CHECK(now[0] + now[2] <= reached * (1.0 + 1e-12));
    }
    EXPECT(fmi3GetInt32(c, counts_vr, 3, counts, 3), fmi3OK);
    CHECK(counts[0] > 0 && counts[1] > 0 && counts[2] > 0);
    CHECK(now[0] > 0.0 && now[1] > 0.0 && now[2] > 0.0 && now[3] > 0.0);
    fmi3FMUState state = NULL;
    EXPECT(fmi3GetFMUState(c, &state), fmi3OK);
    EXPECT(step(c, 1.5, 0.5, &reached), fmi3OK);
    EXPECT(fmi3GetFloat64(c, reals, 5, now, 5), fmi3OK);
    EXPECT(fmi3SetFMUState(c, state), fmi3OK);
    EXPECT(step(c, 1.5, 0.5, &reached), fmi3OK);
    EXPECT(fmi3GetFloat64(c, reals, 5, again, 5), fmi3OK);
    CHECK(memcmp(now, again, sizeof now) == 0);
    EXPECT(fmi3FreeFMUState(c, &state), fmi3OK);
    fmi3FreeInstance(c);
}

/* ---- Model Exchange ------------------------------------------------------------------ */

static void event_update(fmi3Instance c)
{
    fmi3Boolean again = fmi3True, terminate = fmi3True, nominals = fmi3True, values = fmi3True,
                defined = fmi3True;
    fmi3Float64 next = -1.0;
    EXPECT(fmi3UpdateDiscreteStates(c, &again, &terminate, &nominals, &values, &defined, &next), fmi3OK);
    CHECK(!again && !terminate && !nominals && !values && !defined);
}

/* Forward Euler with 0.1 ms steps, an event update at each sign change of an indicator. */
static double integrate(fmi3Instance c, double t, double t_end)
{
    const double h = 1e-4;
    fmi3Float64 x[ME_STATES], der[ME_STATES], z[EVENT_INDICATORS], z_before[EVENT_INDICATORS];
    EXPECT(fmi3GetEventIndicators(c, z_before, EVENT_INDICATORS), fmi3OK);
    for (; t < t_end - 0.5 * h; t += h) {
        EXPECT(fmi3GetContinuousStates(c, x, ME_STATES), fmi3OK);
        EXPECT(fmi3GetContinuousStateDerivatives(c, der, ME_STATES), fmi3OK);
        for (int i = 0; i < ME_STATES; i++) x[i] += h * der[i];
        EXPECT(fmi3SetTime(c, t + h), fmi3OK);
        EXPECT(fmi3SetContinuousStates(c, x, ME_STATES), fmi3OK);
        fmi3Boolean enter = fmi3True, terminate = fmi3True;
        EXPECT(fmi3CompletedIntegratorStep(c, fmi3True, &enter, &terminate), fmi3OK);
        CHECK(!terminate);
        EXPECT(fmi3GetEventIndicators(c, z, EVENT_INDICATORS), fmi3OK);
        int crossed = enter;     /* a step event: the FMU saw the zones change */
        for (int i = 0; i < EVENT_INDICATORS; i++) crossed |= (z[i] > 0.0) != (z_before[i] > 0.0);
        if (crossed) {
            EXPECT(fmi3EnterEventMode(c), fmi3OK);
            event_update(c);
            EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
        }
        memcpy(z_before, z, sizeof z);
    }
    return t;
}

static fmi3Instance me_running(const char *table)
{
    fmi3Instance c = make_me();
    const fmi3ValueReference file_vr = VR_terrain_file;
    size_t n_states = 0, n_indicators = 0;
    fmi3Float64 x[ME_STATES], nominals[ME_STATES];
    EXPECT(fmi3GetNumberOfContinuousStates(c, &n_states), fmi3OK);
    EXPECT(fmi3GetNumberOfEventIndicators(c, &n_indicators), fmi3OK);
    CHECK(n_states == ME_STATES && n_indicators == EVENT_INDICATORS);
    if (table) EXPECT(fmi3SetString(c, &file_vr, 1, &table, 1), fmi3OK);
    EXPECT(fmi3GetNominalsOfContinuousStates(c, nominals, ME_STATES), fmi3OK);
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3GetContinuousStates(c, x, ME_STATES), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    event_update(c);
    EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
    return c;
}

static void model_exchange_run(const char *table)
{
    fmi3Instance c = me_running(table);
    double t = integrate(c, 0.0, 0.1);
    fmi3FMUState state = NULL;
    fmi3Float64 x_saved[ME_STATES], x_restored[ME_STATES], time = 0.0;
    const fmi3ValueReference time_vr = VR_TIME;
    EXPECT(fmi3GetFMUState(c, &state), fmi3OK);
    EXPECT(fmi3GetContinuousStates(c, x_saved, ME_STATES), fmi3OK);
    integrate(c, t, t + 0.05);
    EXPECT(fmi3SetFMUState(c, state), fmi3OK);
    EXPECT(fmi3GetContinuousStates(c, x_restored, ME_STATES), fmi3OK);
    CHECK(memcmp(x_saved, x_restored, sizeof x_saved) == 0);
    EXPECT(fmi3GetFloat64(c, &time_vr, 1, &time, 1), fmi3OK);
    CHECK(fabs(time - t) < 1e-12);
    EXPECT(fmi3FreeFMUState(c, &state), fmi3OK);
    EXPECT(fmi3Terminate(c), fmi3OK);
    EXPECT(fmi3Reset(c), fmi3OK);
    fmi3FreeInstance(c);
}

/* ---- Misuse ---------------------------------------------------------------------------- */

static void refused_instantiations(void)
{
    const fmi3ValueReference vr = VR_y1;
    CHECK(!fmi3InstantiateCoSimulation("x", "{wrong}", NULL, 0, 0, 0, 0, NULL, 0, NULL, logger, NULL));
    CHECK(!fmi3InstantiateModelExchange("x", NULL, NULL, 0, 0, NULL, logger));
    CHECK(!fmi3InstantiateCoSimulation("x", QUARTERBIKE_GUID, NULL, 0, 0, fmi3True, 0, NULL, 0, NULL,
                                       logger, NULL));                /* event mode */
    CHECK(!fmi3InstantiateCoSimulation("x", QUARTERBIKE_GUID, NULL, 0, 0, 0, 0, &vr, 1, NULL, logger, NULL));
    CHECK(!fmi3InstantiateScheduledExecution("x", QUARTERBIKE_GUID, NULL, 0, 0, NULL, logger, NULL, NULL, NULL));
    fmi3FreeInstance(NULL);
}

static void co_simulation_misuse(const char *good_table, const char *bad_table)
{
    fmi3Instance c = make_cs();
    const fmi3ValueReference file_vr = VR_terrain_file, m1_vr = VR_m1, steps_vr = VR_max_steps,
                             unknown = 12345, time_vr = VR_TIME;
    const fmi3Float64 negative = -1.0;
    const fmi3Int32 few = 5;
    fmi3Float64 value, values[2];
    fmi3Float32 single;
    fmi3Boolean flag = fmi3False;
    double reached;
    size_t n;

    EXPECT(step(c, 0.0, 1.0, &reached), fmi3Error);                              /* wrong state */
    EXPECT(fmi3SetFloat64(c, &m1_vr, 1, &negative, 1), fmi3Error);               /* unphysical */
    EXPECT(fmi3SetFloat64(c, &unknown, 1, &negative, 1), fmi3Error);
    EXPECT(fmi3SetFloat64(c, &time_vr, 1, &negative, 1), fmi3Error);             /* time is not settable */
    EXPECT(fmi3SetFloat64(c, &m1_vr, 1, values, 2), fmi3Error);                  /* scalars only */
    EXPECT(fmi3SetFloat64(c, NULL, 1, &negative, 1), fmi3Error);
    EXPECT(fmi3SetFloat64(NULL, &m1_vr, 1, &negative, 1), fmi3Error);
    EXPECT(fmi3SetFloat32(c, &m1_vr, 1, &single, 1), fmi3Error);                 /* no Float32 */
    EXPECT(fmi3SetBoolean(c, &m1_vr, 1, &flag, 1), fmi3Error);
    EXPECT(fmi3SetUInt64(c, NULL, 0, NULL, 0), fmi3OK);                          /* nothing asked */
    EXPECT(fmi3GetFloat64(c, &time_vr, 1, &value, 1), fmi3Error);                /* before init */
    EXPECT(fmi3EnterConfigurationMode(c), fmi3Error);
    EXPECT(fmi3GetNumberOfVariableDependencies(c, VR_y1, &n), fmi3Error);
    EXPECT(fmi3SetTime(c, 0.0), fmi3Error);                                      /* Model Exchange */
    EXPECT(fmi3SetString(c, &file_vr, 1, &bad_table, 1), fmi3OK);
    EXPECT(fmi3EnterInitializationMode(c, fmi3True, 2.0, 0.0, fmi3False, 0.0), fmi3Error);  /* tolerance */
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3Error);                           /* malformed table */
    EXPECT(fmi3Reset(c), fmi3OK);
    EXPECT(fmi3SetString(c, &file_vr, 1, &good_table, 1), fmi3OK);
    EXPECT(fmi3SetInt32(c, &steps_vr, 1, &few, 1), fmi3OK);
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3GetContinuousStateDerivatives(c, values, ME_STATES), fmi3Error);  /* Model Exchange */
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    EXPECT(fmi3EnterEventMode(c), fmi3Error);
    EXPECT(fmi3EnterStepMode(c), fmi3Error);
    EXPECT(step(c, 0.0, 10.0, &reached), fmi3Discard);                          /* max_steps */
    CHECK(reached > 0.0 && reached < 10.0);
    EXPECT(step(c, reached, 1.0, &reached), fmi3Error);                          /* after the discard */
    EXPECT(fmi3GetFloat64(c, &time_vr, 1, &value, 1), fmi3OK);
    EXPECT(fmi3GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, 0, NULL, 0), fmi3Error);
    EXPECT(fmi3GetOutputDerivatives(c, NULL, 0, NULL, NULL, 0), fmi3Error);
    EXPECT(fmi3GetIntervalDecimal(c, NULL, 0, NULL, NULL), fmi3Error);
    EXPECT(fmi3ActivateModelPartition(c, 0, 0.0), fmi3Error);
    EXPECT(fmi3Terminate(c), fmi3OK);
    fmi3FreeInstance(c);
}

static void model_exchange_misuse(void)
{
    fmi3Instance c = make_me();
    fmi3Float64 x[ME_STATES], z[EVENT_INDICATORS];
    fmi3Boolean a, b, d, e, f;
    fmi3Float64 next;
    double reached;
    EXPECT(fmi3SetTime(c, 0.0), fmi3Error);                                      /* instantiated */
    EXPECT(fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &next), fmi3Error);
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3GetContinuousStates(c, x, ME_STATES + 1), fmi3Error);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    const long before = messages;
    EXPECT(step(c, 0.0, 0.1, &reached), fmi3Error);                              /* Co-Simulation */
    EXPECT(fmi3EnterStepMode(c), fmi3Error);
    EXPECT(fmi3GetOutputDerivatives(c, NULL, 0, NULL, NULL, 0), fmi3Error);
    CHECK(messages == before + 3);                                               /* each logged */
    EXPECT(fmi3SetContinuousStates(c, x, ME_STATES), fmi3Error);                 /* event mode */
    EXPECT(fmi3UpdateDiscreteStates(c, &a, NULL, &d, &e, &f, &next), fmi3Error);
    event_update(c);
    EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
    EXPECT(fmi3GetEventIndicators(c, z, EVENT_INDICATORS), fmi3OK);
    EXPECT(fmi3GetContinuousStates(c, x, ME_STATES), fmi3OK);
    x[0] = INFINITY;
    EXPECT(fmi3SetContinuousStates(c, x, ME_STATES), fmi3Error);
    EXPECT(fmi3CompletedIntegratorStep(c, fmi3True, NULL, NULL), fmi3Error);
    EXPECT(fmi3SetTime(c, NAN), fmi3Error);
    EXPECT(fmi3EnterContinuousTimeMode(c), fmi3Error);
    fmi3FreeInstance(c);
}

/* A defined stop time, in both interfaces: computing up to it succeeds (within the
 * rounding of summed steps), past it is an Error that leaves the instance usable; a stop
 * time before the start is refused. */
static void stop_time(void)
{
    fmi3Instance cs = make_cs(), me = make_me();
    double reached, t = 0.0;
    EXPECT(fmi3EnterInitializationMode(cs, fmi3False, 0.0, 1.0, fmi3True, 0.5), fmi3Error);
    EXPECT(fmi3EnterInitializationMode(cs, fmi3False, 0.0, 0.0, fmi3True, 1.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(cs), fmi3OK);
    for (int k = 0; k < 10; k++, t += 0.1) EXPECT(step(cs, t, 0.1, &reached), fmi3OK);
    CHECK(t != 1.0);                               /* the sum of ten 0.1 s steps rounds */
    EXPECT(step(cs, t, 1e-3, &reached), fmi3Error);
    EXPECT(step(cs, t, 1.0 - t, &reached), fmi3OK);
    CHECK(reached == 1.0);

    EXPECT(fmi3EnterInitializationMode(me, fmi3False, 0.0, 0.0, fmi3True, 0.01), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(me), fmi3OK);
    event_update(me);
    EXPECT(fmi3EnterContinuousTimeMode(me), fmi3OK);
    integrate(me, 0.0, 0.01);
    EXPECT(fmi3SetTime(me, 0.0101), fmi3Error);
    EXPECT(fmi3SetTime(me, 0.01), fmi3OK);
    fmi3FreeInstance(cs);
    fmi3FreeInstance(me);
}

/* Serialized states with every single bit flipped: refused; resealed, they reach the field
 * checks, and a state accepted there must run safely. */
static void flipped_states(fmi3Instance c, int model_exchange)
{
    fmi3FMUState good = NULL, bad = NULL;
    size_t size = 0;
    EXPECT(fmi3GetFMUState(c, &good), fmi3OK);
    EXPECT(fmi3SerializedFMUStateSize(c, good, &size), fmi3OK);
    fmi3Byte *bytes = malloc(size), *corrupt = malloc(size);
    EXPECT(fmi3SerializeFMUState(c, good, bytes, size), fmi3OK);
    for (size_t i = 0; i < size; i++) {
        for (int bit = 0; bit < 8; bit++) {
            memcpy(corrupt, bytes, size);
            corrupt[i] = (fmi3Byte)(corrupt[i] ^ (1 << bit));
            EXPECT(fmi3DeserializeFMUState(c, corrupt, size, &bad), fmi3Error);
            fmu_state_reseal(corrupt, size);
            if (fmi3DeserializeFMUState(c, corrupt, size, &bad) != fmi3OK) continue;
            SavedState *accepted = bad;
            if (accepted->snapshot.sim.p.max_steps > 500) accepted->snapshot.sim.p.max_steps = 500;
            if (fmi3SetFMUState(c, bad) == fmi3OK) {
                fmi3Float64 time, der[ME_STATES], z[EVENT_INDICATORS];
                const fmi3ValueReference time_vr = VR_TIME;
                EXPECT(fmi3GetFloat64(c, &time_vr, 1, &time, 1), fmi3OK);
                if (model_exchange) {
                    fmi3GetContinuousStateDerivatives(c, der, ME_STATES);
                    fmi3GetEventIndicators(c, z, EVENT_INDICATORS);
                } else {
                    double reached;
                    fmi3Boolean event, terminate, early;
                    fmi3DoStep(c, time, 0.01, fmi3True, &event, &terminate, &early, &reached);
                }
            }
            EXPECT(fmi3SetFMUState(c, good), fmi3OK);
        }
    }
    EXPECT(fmi3FreeFMUState(c, &bad), fmi3OK);
    EXPECT(fmi3FreeFMUState(c, &good), fmi3OK);
    free(corrupt);
    free(bytes);
}

static void corrupted_states(const char *table, int version)
{
    fmi3Instance cs = make_cs(), me = me_running(NULL);
    const fmi3ValueReference file_vr = VR_terrain_file;
    double reached;
    set_solver_version(cs, version);
    EXPECT(fmi3SetString(cs, &file_vr, 1, &table, 1), fmi3OK);
    EXPECT(fmi3EnterInitializationMode(cs, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(cs), fmi3OK);
    EXPECT(step(cs, 0.0, 0.1, &reached), fmi3OK);
    integrate(me, 0.0, 0.02);
    flipped_states(cs, 0);
    flipped_states(me, 1);

    /* The host may overwrite the state it holds, or hand it to the other interface. */
    fmi3FMUState state = NULL;
    EXPECT(fmi3GetFMUState(me, &state), fmi3OK);
    EXPECT(fmi3SetFMUState(cs, state), fmi3Error);                  /* another instance's */
    ((SavedState *)state)->snapshot.me.x[1] = NAN;
    EXPECT(fmi3SetFMUState(me, state), fmi3Error);
    EXPECT(fmi3FreeFMUState(me, &state), fmi3OK);
    EXPECT(fmi3FreeFMUState(me, &state), fmi3OK);                   /* NULL: nothing to free */

    EXPECT(step(cs, 0.1, 0.1, &reached), fmi3OK);
    integrate(me, 0.02, 0.03);
    fmi3FreeInstance(cs);
    fmi3FreeInstance(me);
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
            co_simulation_run(argv[1], version);
            event_ride(argv[1], version);
        }
        model_exchange_run(argv[1]);
        model_exchange_run(NULL);
        refused_instantiations();
        co_simulation_misuse(argv[1], argv[2]);
        model_exchange_misuse();
        corrupted_states(argv[1], 1);
        corrupted_states(argv[1], 2);
        stop_time();
    }
    printf("%d cycles, %ld log messages, %d unexpected results\n", cycles, messages, failures);
    return failures ? 1 : 0;
}
