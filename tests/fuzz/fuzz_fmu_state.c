/*
 * Fuzz target: deserializing and setting an FMU state, then running the restored state,
 * through FMI 2.0 and FMI 3.0, Co-Simulation and Model Exchange. Serialized states go
 * stale whenever the sources (and so the GUID) change, so the target makes valid states
 * itself and the first input byte picks what to do with one:
 *   bits 0-1  0  raw:     the rest of the input is the whole serialized buffer
 *             1  patch:   (offset, byte) pairs overwrite or xor the valid buffer, checksum kept
 *             2  patch:   the same, then the checksum is recomputed, to reach the field checks
 *             3  special: (offset, choice) pairs write an 8-byte edge value (NaN, inf, -1, ...), resealed
 *   bit 4     Model Exchange instead of Co-Simulation (the instance and its valid state)
 *   bit 5     FMI 3.0 instead of FMI 2.0
 *   bit 6     solver version 1 instead of 2 (Co-Simulation's numerics, a parameter of the state)
 * Whatever the input, the instance must come out usable: Reset and a new run succeed.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "fmu_state.h"
#include "guid.h"
#include "variables.h"

enum { MODE_RAW, MODE_PATCH, MODE_PATCH_RESEALED, MODE_SPECIAL, MODES };
enum { MAX_STATE = 1024, MAX_STEPS_IN_FUZZING = 300 };

static void violated(const char *rule)
{
    fprintf(stderr, "fuzz_fmu_state: %s\n", rule);
    abort();
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env; (void)name; (void)status; (void)category;
    if (!message || !message[0]) violated("empty log message");
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)status; (void)category;
    if (!message || !message[0]) violated("empty log message");
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

/* Which FMI version, interface and solver version an input exercises. */
typedef struct {
    int fmi3, model_exchange, version1;
} Face;

enum { FACES = 8 };
static int face_index(Face f) { return f.version1 * 4 + f.fmi3 * 2 + f.model_exchange; }

static void *instantiate(Face f)
{
    void *c;
    if (f.fmi3)
        c = f.model_exchange
            ? fmi3InstantiateModelExchange("fuzz", QUARTERBIKE_GUID, NULL, fmi3False, fmi3False, NULL, logger3)
            : fmi3InstantiateCoSimulation("fuzz", QUARTERBIKE_GUID, NULL, fmi3False, fmi3False, fmi3False,
                                          fmi3False, NULL, 0, NULL, logger3, NULL);
    else
        c = fmi2Instantiate("fuzz", f.model_exchange ? fmi2ModelExchange : fmi2CoSimulation,
                            QUARTERBIKE_GUID, NULL, &callbacks, fmi2False, fmi2False);
    if (!c) violated("instantiation failed");
    return c;
}

static void free_instance(Face f, void *c)
{
    if (f.fmi3) fmi3FreeInstance(c);
    else fmi2FreeInstance(c);
}

static int reset(Face f, void *c)
{
    return (f.fmi3 ? (int)fmi3Reset(c) : (int)fmi2Reset(c)) == 0;
}

/* The host's side of one Model Exchange event: the update, then Continuous-Time Mode. */
static int me_event(Face f, void *c)
{
    if (f.fmi3) {
        fmi3Boolean a, b, d, e, g;
        fmi3Float64 next;
        return fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &g, &next) == fmi3OK
            && fmi3EnterContinuousTimeMode(c) == fmi3OK;
    }
    fmi2EventInfo info;
    return fmi2NewDiscreteStates(c, &info) == fmi2OK && fmi2EnterContinuousTimeMode(c) == fmi2OK;
}

/* Model Exchange: a few explicit Euler steps of h from time t. Any status is allowed when
 * strict is 0 (a restored state may be unphysical); 1 if every call succeeded. */
static int me_steps(Face f, void *c, double t, double h, int steps)
{
    double x[ME_STATES], der[ME_STATES], z[EVENT_INDICATORS];
    int ok = 1;
    for (int k = 0; k < steps; k++) {
        if (f.fmi3) {
            fmi3Boolean enter, terminate;
            ok &= fmi3GetContinuousStates(c, x, ME_STATES) == fmi3OK
                && fmi3GetContinuousStateDerivatives(c, der, ME_STATES) == fmi3OK;
            for (int i = 0; i < ME_STATES; i++) x[i] += h * der[i];
            ok &= fmi3SetTime(c, t + (k + 1) * h) == fmi3OK && fmi3SetContinuousStates(c, x, ME_STATES) == fmi3OK
                && fmi3CompletedIntegratorStep(c, fmi3True, &enter, &terminate) == fmi3OK
                && fmi3GetEventIndicators(c, z, EVENT_INDICATORS) == fmi3OK;
        } else {
            fmi2Boolean enter, terminate;
            ok &= fmi2GetContinuousStates(c, x, ME_STATES) == fmi2OK
                && fmi2GetDerivatives(c, der, ME_STATES) == fmi2OK;
            for (int i = 0; i < ME_STATES; i++) x[i] += h * der[i];
            ok &= fmi2SetTime(c, t + (k + 1) * h) == fmi2OK && fmi2SetContinuousStates(c, x, ME_STATES) == fmi2OK
                && fmi2CompletedIntegratorStep(c, fmi2True, &enter, &terminate) == fmi2OK
                && fmi2GetEventIndicators(c, z, EVENT_INDICATORS) == fmi2OK;
        }
    }
    ok &= (f.fmi3 ? (int)fmi3EnterEventMode(c) : (int)fmi2EnterEventMode(c)) == 0 && me_event(f, c);
    return ok;
}

/* A short run on the y_ground input (no terrain table), in the face's solver version; 1 if
 * every call succeeded. */
static int short_run(Face f, void *c)
{
    const fmi2ValueReference ground_vr = VR_y_ground, version_vr = VR_solver_version;
    const double ground = 0.01, slope = -0.3;
    const fmi2Integer order = 1, version = f.version1 ? 1 : 2;
    const fmi3Int32 version3 = version;
    int ok;
    if (f.fmi3)
        ok = fmi3SetInt32(c, &version_vr, 1, &version3, 1) == fmi3OK
            && fmi3SetFloat64(c, &ground_vr, 1, &ground, 1) == fmi3OK
            && fmi3EnterInitializationMode(c, fmi3True, 1e-4, 0.0, fmi3False, 0.0) == fmi3OK
            && fmi3ExitInitializationMode(c) == fmi3OK;
    else
        ok = fmi2SetInteger(c, &version_vr, 1, &version) == fmi2OK
            && fmi2SetReal(c, &ground_vr, 1, &ground) == fmi2OK
            && fmi2SetupExperiment(c, fmi2True, 1e-4, 0.0, fmi2False, 0.0) == fmi2OK
            && fmi2EnterInitializationMode(c) == fmi2OK
            && fmi2ExitInitializationMode(c) == fmi2OK;
    if (!ok) return 0;
    if (f.model_exchange) return me_event(f, c) && me_steps(f, c, 0.0, 1e-3, 20);
    if (f.fmi3) {
        fmi3Boolean event, terminate, early;
        double reached;
        return fmi3DoStep(c, 0.0, 0.02, fmi3True, &event, &terminate, &early, &reached) == fmi3OK;
    }
    return fmi2SetRealInputDerivatives(c, &ground_vr, 1, &order, &slope) == fmi2OK
        && fmi2DoStep(c, 0.0, 0.02, fmi2True) == fmi2OK;
}

static int get_state(Face f, void *c, void **state)
{
    return (f.fmi3 ? (int)fmi3GetFMUState(c, state) : (int)fmi2GetFMUstate(c, state)) == 0;
}

static int free_state(Face f, void *c, void **state)
{
    return (f.fmi3 ? (int)fmi3FreeFMUState(c, state) : (int)fmi2FreeFMUstate(c, state)) == 0;
}

static int set_state(Face f, void *c, void *state)
{
    return (f.fmi3 ? (int)fmi3SetFMUState(c, state) : (int)fmi2SetFMUstate(c, state)) == 0;
}

static int deserialize(Face f, void *c, const uint8_t *bytes, size_t size, void **state)
{
    return (f.fmi3 ? (int)fmi3DeserializeFMUState(c, bytes, size, state)
                   : (int)fmi2DeSerializeFMUstate(c, (const fmi2Byte *)bytes, size, state)) == 0;
}

static int serialize(Face f, void *c, void *state, uint8_t *bytes, size_t size, size_t *out_size)
{
    if (f.fmi3)
        return fmi3SerializedFMUStateSize(c, state, out_size) == fmi3OK && *out_size <= size
            && fmi3SerializeFMUState(c, state, bytes, *out_size) == fmi3OK;
    return fmi2SerializedFMUstateSize(c, state, out_size) == fmi2OK && *out_size <= size
        && fmi2SerializeFMUstate(c, state, (fmi2Byte *)bytes, *out_size) == fmi2OK;
}

/* The valid serialized state of each face that every mode starts from, made once per
 * process. The size is the same for all. */
static uint8_t valid[FACES][MAX_STATE];
static size_t valid_size;
static int made[FACES];

static void make_valid_state(Face f)
{
    void *c = instantiate(f), *state = NULL;
    if (!short_run(f, c)) violated("the reference run failed");
    size_t size = 0;
    if (!get_state(f, c, &state) || !serialize(f, c, state, valid[face_index(f)], MAX_STATE, &size))
        violated("the reference state could not be serialized");
    if (valid_size && size != valid_size) violated("states of two faces differ in size");
    valid_size = size;
    free_state(f, c, &state);
    if (!deserialize(f, c, valid[face_index(f)], valid_size, &state)) violated("the reference state is refused");
    free_state(f, c, &state);
    free_instance(f, c);
    made[face_index(f)] = 1;
}

static size_t offset_from(const uint8_t *pair)
{
    return ((size_t)pair[0] << 8 | pair[1]) % valid_size;
}

/* Bit 7 of the first offset byte picks xor over overwrite. */
static void apply_patches(uint8_t *bytes, const uint8_t *data, size_t size)
{
    for (size_t i = 0; i + 3 <= size; i += 3) {
        const size_t at = offset_from(data + i);
        if (data[i] & 0x80) bytes[at] ^= data[i + 2];
        else bytes[at] = data[i + 2];
    }
}

static void apply_specials(uint8_t *bytes, const uint8_t *data, size_t size)
{
    const double doubles[] = {0.0, -0.0, 1.0, -1.0, NAN, INFINITY, -INFINITY, 1.7976931348623157e308,
                              2.2250738585072014e-308, 4.9e-324, 1e-15, 0.5};
    /* Counters are signed 64-bit in the state: their extremes (INT64_MIN = 1 << 63, -1 =
     * UINT64_MAX, INT64_MAX and its neighbours) and the ceiling 2^53 the FMU allows. */
    const uint64_t integers[] = {0, 1, 2, 6, 4, 0xFFFFFFFFu, 0x7FFFFFFFu, 0x80000000u, UINT64_MAX,
                                 UINT64_C(1) << 63, INT64_MAX, INT64_MAX - 1, (UINT64_C(1) << 63) + 1,
                                 UINT64_C(1) << 53, (UINT64_C(1) << 53) + 1};
    const size_t n_doubles = sizeof doubles / sizeof doubles[0];
    for (size_t i = 0; i + 3 <= size; i += 3) {
        const size_t at = offset_from(data + i);
        const size_t choice = data[i + 2] % (n_doubles + sizeof integers / sizeof integers[0]);
        uint64_t bits;
        if (choice < n_doubles) memcpy(&bits, &doubles[choice], sizeof bits);
        else bits = integers[choice - n_doubles];
        for (size_t k = 0; k < 8 && at + k < valid_size; k++) bytes[at + k] = (uint8_t)(bits >> (8 * k));
    }
}

/* The serialized buffer this input stands for; its size in *size. */
static const uint8_t *state_bytes(Face f, const uint8_t *data, size_t size, uint8_t *scratch,
                                  size_t *out_size)
{
    const int mode = data[0] % MODES;
    if (mode == MODE_RAW) {
        *out_size = size - 1;
        return data + 1;
    }
    memcpy(scratch, valid[face_index(f)], valid_size);
    *out_size = valid_size;
    if (mode == MODE_SPECIAL) apply_specials(scratch, data + 1, size - 1);
    else apply_patches(scratch, data + 1, size - 1);
    if (mode != MODE_PATCH) fmu_state_reseal(scratch, valid_size);
    return scratch;
}

/* Set an accepted state and use it: any status is fine, a crash or leak is not. */
static void run_restored(Face f, void *c, void *state)
{
    SavedState *saved = state;
    /* Valid but slow settings (a tiny abs_tol, a huge max_steps) would only burn time. */
    if (saved->snapshot.sim.p.max_steps > MAX_STEPS_IN_FUZZING)
        saved->snapshot.sim.p.max_steps = MAX_STEPS_IN_FUZZING;
    if (!set_state(f, c, state)) return;
    double time = 0.0, values[VR_COUNT];
    const fmi2ValueReference outputs[] = {
#define REAL_OUTPUT(name, vr, unit, description) vr,
#include "variables.def"
    };
    const size_t n = sizeof outputs / sizeof outputs[0];
    if (f.model_exchange) {
        me_event(f, c);      /* if restored in Event Mode */
        time = saved->snapshot.me.time;
        me_steps(f, c, time, 1e-3, 3);
    } else if (f.fmi3) {
        fmi3Boolean event, terminate, early;
        time = saved->snapshot.sim.solver.t;
        fmi3DoStep(c, time, 0.01, fmi3True, &event, &terminate, &early, &time);
    } else {
        fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &time);
        fmi2DoStep(c, time, 0.01, fmi2True);
    }
    if (f.fmi3) fmi3GetFloat64(c, outputs, n, values, n);
    else fmi2GetReal(c, outputs, n, values);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size == 0) return 0;
    const Face f = {(data[0] >> 5) & 1, (data[0] >> 4) & 1, (data[0] >> 6) & 1};
    if (!made[face_index(f)]) make_valid_state(f);
    uint8_t scratch[MAX_STATE];
    size_t state_size;
    const uint8_t *bytes = state_bytes(f, data, size, scratch, &state_size);

    void *c = instantiate(f), *state = NULL;
    if (deserialize(f, c, bytes, state_size, &state)) {
        if (!state) violated("deserialize succeeded without a state");
        run_restored(f, c, state);
    } else if (state) {
        violated("a refused state was allocated");
    }
    if (!reset(f, c)) violated("Reset failed after a restore: the instance is bricked");
    if (!short_run(f, c)) violated("a new run failed after Reset");
    if (!free_state(f, c, &state) || state) violated("the state could not be freed");
    free_instance(f, c);
    return 0;
}
