/*
 * The FMI 2.0 layer of QuarterBike, Co-Simulation and Model Exchange in one binary: it
 * translates fmi2 types and calls into fmu_instance.h, which holds the state machine,
 * the checks, the logging and the variables for every FMI version.
 */
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_instance.h"
#include "guid.h"

_Static_assert((int)fmi2OK == STATUS_OK && (int)fmi2Warning == STATUS_WARNING
               && (int)fmi2Discard == STATUS_DISCARD && (int)fmi2Error == STATUS_ERROR
               && (int)fmi2Fatal == STATUS_FATAL, "fmi2Status and Status must agree");
_Static_assert(sizeof(fmi2ValueReference) == sizeof(uint32_t) && sizeof(fmi2Integer) == sizeof(int)
               && sizeof(fmi2Real) == sizeof(double), "fmi2 types must be the core's");

#define IN ((Instance *)c)
#define S(status) ((fmi2Status)(status))

/* The host's callbacks, kept in the instance for the logger adapter. */
typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
} Fmi2Host;

static void fmi2_logger(const void *layer, const char *name, Status status, const char *category,
                        const char *message)
{
    const Fmi2Host *host = layer;
    /* The message is passed as the format itself (escaped by the core), so that loggers that
     * cannot read variadic arguments still see the text. */
    if (host->logger) host->logger(host->environment, name, (fmi2Status)status, category, message);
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
    const int known_type = fmuType == fmi2CoSimulation || fmuType == fmi2ModelExchange;
    if (!known_type || !fmuGUID || strcmp(fmuGUID, QUARTERBIKE_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              !known_type ? "fmuType is neither fmi2ModelExchange nor fmi2CoSimulation"
                                          : "GUID does not match this binary's modelDescription.xml");
        return NULL;
    }
    const Fmi2Host host = {functions->logger, functions->componentEnvironment};
    return instance_new(fmuType == fmi2ModelExchange ? INTERFACE_MODEL_EXCHANGE : INTERFACE_CO_SIMULATION,
                        name, fmuResourceLocation, 0, loggingOn, fmi2_logger, functions->allocateMemory,
                        functions->freeMemory, &host, sizeof host);
}

void fmi2FreeInstance(fmi2Component c) { instance_free(IN); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return S(instance_set_debug_logging(IN, "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    return S(instance_setup(IN, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime,
                            stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return S(instance_enter_initialization(IN, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return S(instance_exit_initialization(IN, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) { return S(instance_terminate(IN, "fmi2Terminate")); }
fmi2Status fmi2Reset(fmi2Component c) { return S(instance_reset(IN, "fmi2Reset")); }

/* ---- Variable access --------------------------------------------------------------- */

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return S(instance_set_reals(IN, "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return S(instance_get_reals(IN, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return S(instance_set_integers(IN, "fmi2SetInteger", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return S(instance_get_integers(IN, "fmi2GetInteger", vr, nvr, value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return S(instance_no_variables(IN, "fmi2SetBoolean", ANY_PHASE, vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return S(instance_no_variables(IN, "fmi2GetBoolean", AFTER_INSTANTIATION, vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return S(instance_set_strings(IN, "fmi2SetString", vr, nvr, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return S(instance_get_strings(IN, "fmi2GetString", vr, nvr, value));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    return S(instance_set_input_slopes(IN, "fmi2SetRealInputDerivatives", vr, nvr, order, value));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    if (instance_co_simulation_only(IN, "fmi2GetRealOutputDerivatives")) return fmi2Error;
    if (instance_check(IN, "fmi2GetRealOutputDerivatives", AFTER_INSTANTIATION, nvr,
                       (const void *const[]){vr, order, value}, 3)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return S(instance_unsupported(IN, "fmi2GetRealOutputDerivatives",
                                  "output derivatives are not provided (maxOutputDerivativeOrder = 0)"));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return S(instance_unsupported(IN, "fmi2GetDirectionalDerivative", "directional derivatives are not provided"));
}

/* ---- Co-Simulation ----------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return S(instance_do_step(IN, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    if (instance_co_simulation_only(IN, "fmi2CancelStep")) return fmi2Error;
    return S(instance_unsupported(IN, "fmi2CancelStep", "doStep never runs asynchronously"));
}

/* The fmi2Get*Status functions are Co-Simulation's: the entry check of each. */
static int status_refused(fmi2Component c, const char *function, const void *value)
{
    return instance_co_simulation_only(IN, function)
        || instance_check(IN, function, AFTER_INSTANTIATION, 1, (const void *const[]){value}, 1);
}

static fmi2Status status_unavailable(fmi2Component c, const char *function)
{
    if (instance_co_simulation_only(IN, function)
        || instance_check(IN, function, AFTER_INSTANTIATION, 0, NULL, 0)) return fmi2Error;
    instance_log(IN, STATUS_DISCARD, "%s: this status is not available", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    if (status_refused(c, "fmi2GetStatus", value)) return fmi2Error;
    if (s != fmi2DoStepStatus) return status_unavailable(c, "fmi2GetStatus");
    *value = instance_step_failed(IN) ? fmi2Discard : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (status_refused(c, "fmi2GetRealStatus", value)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return status_unavailable(c, "fmi2GetRealStatus");
    return S(instance_last_successful_time(IN, "fmi2GetRealStatus", value));
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return status_unavailable(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (status_refused(c, "fmi2GetBooleanStatus", value)) return fmi2Error;
    if (s != fmi2Terminated) return status_unavailable(c, "fmi2GetBooleanStatus");
    /* After a discarded step the slave cannot go on: it asks the master to stop. */
    *value = instance_step_failed(IN) ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return status_unavailable(c, "fmi2GetStringStatus");
}

/* ---- Model Exchange ---------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return S(instance_enter_event_mode(IN, "fmi2EnterEventMode")); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    if (instance_check(IN, "fmi2NewDiscreteStates", PHASE_EVENT_MODE, 1, (const void *const[]){info}, 1))
        return fmi2Error;
    const Status status = instance_update_discrete_states(IN, "fmi2NewDiscreteStates");
    memset(info, 0, sizeof *info);   /* converged, no termination, states unchanged, no time event */
    return S(status);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return S(instance_enter_continuous_time_mode(IN, "fmi2EnterContinuousTimeMode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_check(IN, "fmi2CompletedIntegratorStep", PHASE_CONTINUOUS_TIME, 1,
                       (const void *const[]){enterEventMode, terminateSimulation}, 2)) return fmi2Error;
    int step_event = 0;
    const Status status = instance_completed_integrator_step(IN, "fmi2CompletedIntegratorStep", &step_event);
    *enterEventMode = step_event ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;
    return S(status);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return S(instance_set_time(IN, "fmi2SetTime", time)); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    return S(instance_set_states(IN, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    return S(instance_get_derivatives(IN, "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    return S(instance_get_event_indicators(IN, "fmi2GetEventIndicators", eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    return S(instance_get_states(IN, "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    return S(instance_get_nominals(IN, "fmi2GetNominalsOfContinuousStates", x_nominal, nx));
}

/* ---- FMU state --------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return S(instance_get_state(IN, "fmi2GetFMUstate", state));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    return S(instance_set_state(IN, "fmi2SetFMUstate", state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return S(instance_free_state(IN, "fmi2FreeFMUstate", state));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    return S(instance_state_size(IN, "fmi2SerializedFMUstateSize", state, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    return S(instance_serialize_state(IN, "fmi2SerializeFMUstate", state, (uint8_t *)bytes, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    return S(instance_deserialize_state(IN, "fmi2DeSerializeFMUstate", (const uint8_t *)bytes, size, state));
}
