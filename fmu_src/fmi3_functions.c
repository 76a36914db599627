/*
 * The FMI 3.0 layer of QuarterBike, Model Exchange and Co-Simulation in one binary: it
 * translates fmi3 types and calls into fmu_instance.h, the core that FMI 2.0 shares.
 * Variables keep their FMI 2.0 value references; FMI 3.0 adds the independent variable
 * time (variables.def INDEPENDENT). Reals are Float64, Integers Int32; the other types,
 * clocks, Scheduled Execution, Event Mode in Co-Simulation and derivatives are refused.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_instance.h"
#include "guid.h"

_Static_assert((int)fmi3OK == STATUS_OK && (int)fmi3Warning == STATUS_WARNING
               && (int)fmi3Discard == STATUS_DISCARD && (int)fmi3Error == STATUS_ERROR
               && (int)fmi3Fatal == STATUS_FATAL, "fmi3Status and Status must agree");
_Static_assert(sizeof(fmi3Int32) == sizeof(int), "Int32 must be the core's int");

#define IN ((Instance *)instance)
#define S(status) ((fmi3Status)(status))

enum {
#define INDEPENDENT(name, vr, unit, description) VR_INDEPENDENT = vr,
#include "variables.def"
};

typedef struct {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
} Fmi3Host;

/* FMI 3.0 messages are plain text: undo the core's doubling of '%' and '#'. */
static void fmi3_logger(const void *layer, const char *name, Status status, const char *category,
                        const char *message)
{
    (void)name;
    const Fmi3Host *host = layer;
    if (!host->log) return;
    char text[1024];
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 1 < sizeof text; i++) {
        text[j++] = message[i];
        if ((message[i] == '%' || message[i] == '#') && message[i + 1] == message[i]) i++;
    }
    text[j] = '\0';
    host->log(host->environment, (fmi3Status)status, category, text);
}

/* ---- Life cycle -------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

static fmi3Instance instantiate(Interface interface, fmi3String name, fmi3String token,
                                fmi3String resourcePath, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback log)
{
    if (!token || strcmp(token, QUARTERBIKE_GUID) != 0) {
        if (log) log(environment, fmi3Error, "logStatusError",
                     "instantiationToken does not match this binary's modelDescription.xml");
        return NULL;
    }
    const Fmi3Host host = {log, environment};
    return instance_new(interface, name, resourcePath, 1, loggingOn, fmi3_logger, calloc, free, &host, sizeof host);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)visible;
    return instantiate(INTERFACE_MODEL_EXCHANGE, instanceName, instantiationToken, resourcePath,
                       loggingOn, instanceEnvironment, logMessage);
}

/* Event Mode and early return are optional: a host that asks for them is refused. */
fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)visible; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    (void)earlyReturnAllowed;   /* never returns early, which is always allowed */
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   "Event Mode and intermediate variables are not supported in Co-Simulation");
        return NULL;
    }
    return instantiate(INTERFACE_CO_SIMULATION, instanceName, instantiationToken, resourcePath,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "Scheduled Execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { instance_free(IN); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return S(instance_set_debug_logging(IN, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

/* FMI 2.0's fmi2SetupExperiment and fmi2EnterInitializationMode in one. */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    const char *function = "fmi3EnterInitializationMode";
    const Status status = instance_setup(IN, function, toleranceDefined, tolerance, startTime,
                                         stopTimeDefined, stopTime);
    return S(status != STATUS_OK ? status : instance_enter_initialization(IN, function));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return S(instance_exit_initialization(IN, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return S(instance_enter_event_mode(IN, "fmi3EnterEventMode"));
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return S(instance_terminate(IN, "fmi3Terminate")); }
fmi3Status fmi3Reset(fmi3Instance instance) { return S(instance_reset(IN, "fmi3Reset")); }

/* ---- Variable access --------------------------------------------------------------- */

/* Every variable is a scalar: one value per value reference. */
static int bad_value_count(fmi3Instance instance, const char *function, size_t nvr, size_t nValues)
{
    if (!IN || nvr == nValues) return 0;
    instance_log(IN, STATUS_ERROR, "%s: %zu values for %zu value references (all variables are "
                 "scalars)", function, nValues, nvr);
    return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    const char *function = "fmi3GetFloat64";
    if (bad_value_count(instance, function, nvr, nValues)) return fmi3Error;
    if (instance_check(IN, function, AFTER_INSTANTIATION, nvr, (const void *const[]){vr, values}, 2))
        return fmi3Error;
    /* time is FMI 3.0's alone: the core reads the rest one by one around it. */
    for (size_t i = 0; i < nvr; i++) {
        const Status status = vr[i] == VR_INDEPENDENT
            ? instance_last_successful_time(IN, function, &values[i])
            : instance_get_reals(IN, function, &vr[i], 1, &values[i]);
        if (status != STATUS_OK) return S(status);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3SetFloat64", nvr, nValues)) return fmi3Error;
    return S(instance_set_reals(IN, "fmi3SetFloat64", vr, nvr, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3GetInt32", nvr, nValues)) return fmi3Error;
    return S(instance_get_integers(IN, "fmi3GetInt32", vr, nvr, (int *)values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3SetInt32", nvr, nValues)) return fmi3Error;
    return S(instance_set_integers(IN, "fmi3SetInt32", vr, nvr, (const int *)values));
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3GetString", nvr, nValues)) return fmi3Error;
    return S(instance_get_strings(IN, "fmi3GetString", vr, nvr, values));
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3SetString", nvr, nValues)) return fmi3Error;
    return S(instance_set_strings(IN, "fmi3SetString", vr, nvr, values));
}

/* Types the model has no variables of: every value reference is unknown. */
#define NO_VARIABLES(type, getter, setter)                                                       \
    fmi3Status getter(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,           \
                      type values[], size_t nValues)                                              \
    {                                                                                             \
        if (bad_value_count(instance, #getter, nvr, nValues)) return fmi3Error;                   \
        return S(instance_no_variables(IN, #getter, AFTER_INSTANTIATION, vr, nvr, values));       \
    }                                                                                             \
    fmi3Status setter(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,           \
                      const type values[], size_t nValues)                                        \
    {                                                                                             \
        if (bad_value_count(instance, #setter, nvr, nValues)) return fmi3Error;                   \
        return S(instance_no_variables(IN, #setter, ANY_PHASE, vr, nvr, values));                 \
    }

NO_VARIABLES(fmi3Float32, fmi3GetFloat32, fmi3SetFloat32)
NO_VARIABLES(fmi3Int8, fmi3GetInt8, fmi3SetInt8)
NO_VARIABLES(fmi3UInt8, fmi3GetUInt8, fmi3SetUInt8)
NO_VARIABLES(fmi3Int16, fmi3GetInt16, fmi3SetInt16)
NO_VARIABLES(fmi3UInt16, fmi3GetUInt16, fmi3SetUInt16)
NO_VARIABLES(fmi3UInt32, fmi3GetUInt32, fmi3SetUInt32)
NO_VARIABLES(fmi3Int64, fmi3GetInt64, fmi3SetInt64)
NO_VARIABLES(fmi3UInt64, fmi3GetUInt64, fmi3SetUInt64)
NO_VARIABLES(fmi3Boolean, fmi3GetBoolean, fmi3SetBoolean)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3GetBinary", nvr, nValues)) return fmi3Error;
    (void)valueSizes;
    return S(instance_no_variables(IN, "fmi3GetBinary", AFTER_INSTANTIATION, vr, nvr, values));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    if (bad_value_count(instance, "fmi3SetBinary", nvr, nValues)) return fmi3Error;
    (void)valueSizes;
    return S(instance_no_variables(IN, "fmi3SetBinary", ANY_PHASE, vr, nvr, values));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    return S(instance_no_variables(IN, "fmi3GetClock", AFTER_INSTANTIATION, vr, nvr, values));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    return S(instance_no_variables(IN, "fmi3SetClock", ANY_PHASE, vr, nvr, values));
}

/* ---- What the model does not provide ------------------------------------------------ */

#define UNSUPPORTED(function, what) S(instance_unsupported(IN, function, what))

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return UNSUPPORTED("fmi3GetNumberOfVariableDependencies", "dependencies are not provided");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return UNSUPPORTED("fmi3GetVariableDependencies", "dependencies are not provided");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return UNSUPPORTED("fmi3GetDirectionalDerivative", "directional derivatives are not provided");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return UNSUPPORTED("fmi3GetAdjointDerivative", "adjoint derivatives are not provided");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return UNSUPPORTED("fmi3EnterConfigurationMode", "there are no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return UNSUPPORTED("fmi3ExitConfigurationMode", "there are no structural parameters");
}

#define NO_CLOCKS "the model has no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return UNSUPPORTED("fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return UNSUPPORTED("fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return UNSUPPORTED("fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return UNSUPPORTED("fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return UNSUPPORTED("fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return UNSUPPORTED("fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return UNSUPPORTED("fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return UNSUPPORTED("fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return UNSUPPORTED("fmi3EvaluateDiscreteStates", "there are no clocked partitions");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return UNSUPPORTED("fmi3ActivateModelPartition", NO_CLOCKS);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    if (instance_co_simulation_only(IN, "fmi3EnterStepMode")) return fmi3Error;
    return UNSUPPORTED("fmi3EnterStepMode", "Co-Simulation runs without Event Mode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    if (instance_co_simulation_only(IN, "fmi3GetOutputDerivatives")) return fmi3Error;
    return UNSUPPORTED("fmi3GetOutputDerivatives", "output derivatives are not provided");
}

/* ---- Model Exchange ---------------------------------------------------------------- */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    const void *const flags[] = {discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged,
                                 valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime};
    if (instance_check(IN, "fmi3UpdateDiscreteStates", PHASE_EVENT_MODE, 1, flags, 6)) return fmi3Error;
    /* One update converges: nothing but the mode changes, and there are no time events. */
    *discreteStatesNeedUpdate = *terminateSimulation = *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return S(instance_update_discrete_states(IN, "fmi3UpdateDiscreteStates"));
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return S(instance_enter_continuous_time_mode(IN, "fmi3EnterContinuousTimeMode"));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_check(IN, "fmi3CompletedIntegratorStep", PHASE_CONTINUOUS_TIME, 1,
                       (const void *const[]){enterEventMode, terminateSimulation}, 2)) return fmi3Error;
    int step_event = 0;
    const Status status = instance_completed_integrator_step(IN, "fmi3CompletedIntegratorStep", &step_event);
    *enterEventMode = step_event != 0;
    *terminateSimulation = fmi3False;
    return S(status);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return S(instance_set_time(IN, "fmi3SetTime", time)); }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    return S(instance_set_states(IN, "fmi3SetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    return S(instance_get_derivatives(IN, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    return S(instance_get_event_indicators(IN, "fmi3GetEventIndicators", eventIndicators, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    return S(instance_get_states(IN, "fmi3GetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    return S(instance_get_nominals(IN, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates));
}

static fmi3Status count(fmi3Instance instance, const char *function, size_t *n, size_t value)
{
    if (instance_check(IN, function, ANY_PHASE, 1, (const void *const[]){n}, 1)) return fmi3Error;
    *n = value;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    return count(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators, EVENT_INDICATORS);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    return count(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates, ME_STATES);
}

/* ---- Co-Simulation ----------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    const void *const outputs[] = {eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime};
    if (instance_co_simulation_only(IN, "fmi3DoStep")) return fmi3Error;
    if (instance_check(IN, "fmi3DoStep", PHASE_STEP_COMPLETE, 1, outputs, 4)) return fmi3Error;
    const Status status = instance_do_step(IN, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = *earlyReturn = fmi3False;
    /* After a discarded step the FMU cannot go on: it asks the importer to stop. */
    *terminateSimulation = instance_step_failed(IN);
    instance_last_successful_time(IN, "fmi3DoStep", lastSuccessfulTime);
    return S(status);
}

/* ---- FMU state --------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return S(instance_get_state(IN, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return S(instance_set_state(IN, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return S(instance_free_state(IN, "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    return S(instance_state_size(IN, "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    return S(instance_serialize_state(IN, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return S(instance_deserialize_state(IN, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}
