/*
 * Exercises the FMU's C code through its FMI 2.0 functions, linked directly, for the
 * memory checker: many instantiate / run / fail / free cycles with every kind of misuse.
 * Usage: fmi_harness GOOD_TABLE BAD_TABLE CYCLES. Exit status 0 when every call
 * returned what it should.
 */
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "guid.h"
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

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2Component make(void)
{
    return fmi2Instantiate("harness", fmi2CoSimulation, QUARTERBIKE_GUID, "file:///nonexistent/resources",
                           &callbacks, fmi2False, fmi2True);
}

static void good_run(const char *table)
{
    fmi2Component c = make();
    const fmi2ValueReference file_vr = VR_terrain_file, k1_vr = VR_k1;
    const fmi2Real k1 = 5000.0;
    EXPECT(fmi2SetString(c, &file_vr, 1, &table), fmi2OK);
    EXPECT(fmi2SetReal(c, &k1_vr, 1, &k1), fmi2OK);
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
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True), fmi2OK);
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
    if (fmi2Instantiate("x", fmi2ModelExchange, QUARTERBIKE_GUID, NULL, &callbacks, 0, 0)) failures++;
    if (fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", NULL, &callbacks, 0, 0)) failures++;
    if (fmi2Instantiate("x", fmi2CoSimulation, QUARTERBIKE_GUID, NULL, NULL, 0, 0)) failures++;
    fmi2FreeInstance(NULL);
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s GOOD_TABLE BAD_TABLE CYCLES\n", argv[0]);
        return 2;
    }
    const int cycles = atoi(argv[3]);
    for (int i = 0; i < cycles; i++) {
        good_run(argv[1]);
        failing_runs(argv[1], argv[2]);
    }
    /* Two instances alive at once. */
    fmi2Component a = make(), b = make();
    fmi2FreeInstance(b);
    fmi2FreeInstance(a);
    printf("%d cycles, %ld log messages, %d unexpected results\n", cycles, messages, failures);
    return failures ? 1 : 0;
}
