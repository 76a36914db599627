/*
 * Fuzz target: fmi2DeSerializeFMUstate and fmi2SetFMUstate, then running the restored
 * state. Serialized states go stale whenever the sources (and so the GUID) change, so the
 * target makes a valid state itself and the first input byte picks what to do with it:
 *   0  raw:     the rest of the input is the whole serialized buffer
 *   1  patch:   (offset, byte) pairs overwrite or xor the valid buffer, checksum kept
 *   2  patch:   the same, then the checksum is recomputed, to reach the field checks
 *   3  special: (offset, choice) pairs write an 8-byte edge value (NaN, inf, -1, ...), resealed
 * Whatever the input, the instance must come out usable: Reset and a new run succeed.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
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

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2Component instantiate(void)
{
    fmi2Component c = fmi2Instantiate("fuzz", fmi2CoSimulation, QUARTERBIKE_GUID, NULL, &callbacks,
                                      fmi2False, fmi2False);
    if (!c) violated("instantiation failed");
    return c;
}

/* A short run on the y_ground input (no terrain table); 1 if every call succeeded. */
static int short_run(fmi2Component c)
{
    const fmi2ValueReference ground_vr = VR_y_ground;
    const fmi2Real ground = 0.01, slope = -0.3;
    const fmi2Integer order = 1;
    return fmi2SetReal(c, &ground_vr, 1, &ground) == fmi2OK
        && fmi2SetupExperiment(c, fmi2True, 1e-4, 0.0, fmi2False, 0.0) == fmi2OK
        && fmi2EnterInitializationMode(c) == fmi2OK
        && fmi2ExitInitializationMode(c) == fmi2OK
        && fmi2SetRealInputDerivatives(c, &ground_vr, 1, &order, &slope) == fmi2OK
        && fmi2DoStep(c, 0.0, 0.02, fmi2True) == fmi2OK;
}

/* The valid serialized state every mode starts from, made once per process. */
static uint8_t valid[MAX_STATE];
static size_t valid_size;

static void make_valid_state(void)
{
    fmi2Component c = instantiate();
    if (!short_run(c)) violated("the reference run failed");
    fmi2FMUstate state = NULL;
    if (fmi2GetFMUstate(c, &state) != fmi2OK || fmi2SerializedFMUstateSize(c, state, &valid_size) != fmi2OK
        || valid_size > MAX_STATE || fmi2SerializeFMUstate(c, state, (fmi2Byte *)valid, valid_size) != fmi2OK)
        violated("the reference state could not be serialized");
    fmi2FreeFMUstate(c, &state);
    if (fmi2DeSerializeFMUstate(c, (const fmi2Byte *)valid, valid_size, &state) != fmi2OK)
        violated("the reference state is refused");
    fmi2FreeFMUstate(c, &state);
    fmi2FreeInstance(c);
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
    const uint64_t integers[] = {0, 1, 2, 6, 4, 0xFFFFFFFFu, 0x7FFFFFFFu, 0x80000000u, UINT64_MAX,
                                 UINT64_C(1) << 63};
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
static const uint8_t *state_bytes(const uint8_t *data, size_t size, uint8_t *scratch, size_t *out_size)
{
    const int mode = data[0] % MODES;
    if (mode == MODE_RAW) {
        *out_size = size - 1;
        return data + 1;
    }
    memcpy(scratch, valid, valid_size);
    *out_size = valid_size;
    if (mode == MODE_SPECIAL) apply_specials(scratch, data + 1, size - 1);
    else apply_patches(scratch, data + 1, size - 1);
    if (mode != MODE_PATCH) fmu_state_reseal(scratch, valid_size);
    return scratch;
}

/* Set an accepted state and use it: any status is fine, a crash or leak is not. */
static void run_restored(fmi2Component c, fmi2FMUstate state)
{
    SavedState *saved = state;
    /* Valid but slow settings (a tiny abs_tol, a huge max_steps) would only burn time. */
    if (saved->snapshot.sim.p.max_steps > MAX_STEPS_IN_FUZZING)
        saved->snapshot.sim.p.max_steps = MAX_STEPS_IN_FUZZING;
    if (fmi2SetFMUstate(c, state) != fmi2OK) return;
    fmi2Real time = 0.0, values[VR_COUNT];
    fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &time);
    fmi2DoStep(c, time, 0.01, fmi2True);
    const fmi2ValueReference outputs[] = {
#define REAL_OUTPUT(name, vr, unit, description) vr,
#include "variables.def"
    };
    fmi2GetReal(c, outputs, sizeof outputs / sizeof outputs[0], values);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!valid_size) make_valid_state();
    if (size == 0) return 0;
    uint8_t scratch[MAX_STATE];
    size_t state_size;
    const uint8_t *bytes = state_bytes(data, size, scratch, &state_size);

    fmi2Component c = instantiate();
    fmi2FMUstate state = NULL;
    if (fmi2DeSerializeFMUstate(c, (const fmi2Byte *)bytes, state_size, &state) == fmi2OK) {
        if (!state) violated("deserialize succeeded without a state");
        run_restored(c, state);
    } else if (state) {
        violated("a refused state was allocated");
    }
    if (fmi2Reset(c) != fmi2OK) violated("Reset failed after a restore: the instance is bricked");
    if (!short_run(c)) violated("a new run failed after Reset");
    if (fmi2FreeFMUstate(c, &state) != fmi2OK || state) violated("the state could not be freed");
    fmi2FreeInstance(c);
    return 0;
}
