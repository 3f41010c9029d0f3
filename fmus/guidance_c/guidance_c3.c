/*
 * GuidanceC3.fmu -- GuidanceC against the FMI 3.0 headers (co-simulation, no event mode).
 *
 * The same variables (names, units, start values), table and law as GuidanceC (guidance_c.c): the law
 * is guidance_law.c and the instance, gets and sets, FMU states and the step are gc_fmu.c, compiled
 * into both FMUs, so both give the same commands at every step. This file maps the FMI 3.0 interface
 * onto them:
 *   - Float64 / Int32 / Boolean variables; value references are unique over all types:
 *     Float64 k -> k, Int32 k -> GC_NR + k, Boolean k -> GC_NR + GC_NI + k, time -> after them;
 *   - fmi3InstantiateCoSimulation (eventModeUsed must be false: hasEventMode = false), the experiment
 *     given to fmi3EnterInitializationMode, fmi3DoStep reporting no event, no early return and no
 *     termination request (the system stops on the cutoff output, as with GuidanceC);
 *   - log messages are plain text (no printf format), without the instance name.
 * Everything Event Mode, Clock, Model Exchange or Scheduled Execution returns fmi3Error with a log
 * message naming the function. No global state; the instance stays usable after errors.
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "gc_fmu.h"

/* gc_fmu's statuses are FMI 3.0's (an array of size -1 does not compile) */
typedef char gc_status_check[(int)fmi3OK == GC_OK && (int)fmi3Warning == GC_WARNING && (int)fmi3Error == GC_ERROR
                             ? 1 : -1];

typedef struct {
    gc_fmu fmu; /* first: a gc3_instance pointer is a gc_fmu pointer */
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
} gc3_instance;

static void gc3_emit(const gc_fmu *fmu, int status, const char *category, const char *message) {
    const gc3_instance *m = (const gc3_instance *)fmu;
    if (m->logger != NULL) m->logger(m->env, (fmi3Status)status, category, message);
}

static const gc_fmi FMI3 = {.prefix = "fmi3", .model = "GuidanceC3", .token = "token", .state = "FMUState",
                            .serial_magic = 0x47433346u /* "GC3F" */, .first = {0, GC_NR, GC_NR + GC_NI},
                            .time_vr = GC_NR + GC_NI + GC_NB, .type_names = NULL, .booleans = GC_BOOLEAN_BOOL,
                            .emit = gc3_emit};

#define FMU(instance) ((gc_fmu *)(instance))
#define FAIL(instance, ...) ((fmi3Status)GC_FAIL(FMU(instance), __VA_ARGS__))
#define INSTANCE(instance)                                                                                       \
    do {                                                                                                         \
        if ((instance) == NULL) return fmi3Error;                                                                \
    } while (0)

/* ---------------------------------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return (fmi3Status)gc_set_debug_logging(FMU(instance), "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    gc3_instance probe, *m;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    memset(&probe, 0, sizeof probe);
    probe.fmu.fmi = &FMI3;
    probe.logger = logMessage;
    probe.env = instanceEnvironment;
    if (!gc_name_ok(&probe.fmu, "fmi3InstantiateCoSimulation", instanceName)) return NULL;
    if (!gc_token_ok(&probe.fmu, "fmi3InstantiateCoSimulation", "instantiationToken", instantiationToken))
        return NULL;
    if (eventModeUsed) {
        gc_log(&probe.fmu, GC_ERROR, GC_CAT_ERROR, "fmi3InstantiateCoSimulation: GuidanceC3 has no event mode "
               "(hasEventMode = false): instantiate with eventModeUsed = false");
        return NULL;
    }
    m = (gc3_instance *)calloc(1, sizeof *m);
    if (m == NULL) {
        gc_log(&probe.fmu, GC_ERROR, GC_CAT_ERROR, "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    m->logger = logMessage;
    m->env = instanceEnvironment;
    gc_initialize(&m->fmu, &FMI3, loggingOn);
    gc_log(&m->fmu, GC_OK, GC_CAT_EVENTS, "instantiated GuidanceC3 %s (%d table knots, token %s)", instanceName, GC_N,
           GC_GUID);
    return m;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE(instance);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (FMU(instance)->s.mode != GC_INSTANTIATED)
        return FAIL(instance, "fmi3EnterInitializationMode: only allowed once after instantiation/fmi3Reset");
    if (!isfinite(startTime)) return FAIL(instance, "fmi3EnterInitializationMode: startTime is not finite");
    FMU(instance)->s.time = startTime;
    FMU(instance)->s.mode = GC_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)gc_exit_initialization_mode(FMU(instance), "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)gc_terminate(FMU(instance), "fmi3Terminate"); }
fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)gc_reset(FMU(instance)); }

/* ---------------------------------------------------------------------------------------------- */
/* the types GuidanceC3 has variables of */
#define VARIABLES(fn, access, type, ctype, constness)                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,     \
                  constness ctype values[], size_t nValues) {                                                     \
        return (fmi3Status)access(FMU(instance), #fn, type, valueReferences, nValueReferences, values, nValues);  \
    }
VARIABLES(fmi3GetFloat64, gc_get, GC_REAL, fmi3Float64, )
VARIABLES(fmi3GetInt32, gc_get, GC_INTEGER, fmi3Int32, )
VARIABLES(fmi3GetBoolean, gc_get, GC_BOOLEAN, fmi3Boolean, )
VARIABLES(fmi3SetFloat64, gc_set, GC_REAL, fmi3Float64, const)
VARIABLES(fmi3SetInt32, gc_set, GC_INTEGER, fmi3Int32, const)
VARIABLES(fmi3SetBoolean, gc_set, GC_BOOLEAN, fmi3Boolean, const)

/* types GuidanceC3 has no variables of */
#define NO_VARIABLES(fn, ctype, constness)                                                                         \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,     \
                  constness ctype values[], size_t nValues) {                                                     \
        INSTANCE(instance);                                                                                        \
        (void)values; (void)nValues;                                                                               \
        if (nValueReferences == 0) return fmi3OK;                                                                  \
        return FAIL(instance, #fn ": GuidanceC3 has no variable of this type (value reference %u)",                 \
                         valueReferences ? valueReferences[0] : 0u);                                               \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3GetString, fmi3String, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    INSTANCE(instance);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences == 0 ? fmi3OK : FAIL(instance, "fmi3GetBinary: GuidanceC3 has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    INSTANCE(instance);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences == 0 ? fmi3OK : FAIL(instance, "fmi3SetBinary: GuidanceC3 has no Binary variables");
}

/* ---------------------------------------------------------------------------------------------- */
/* FMU state: plain data, copied and serialised (canGetAndSetFMUState, canSerializeFMUState) */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)gc_get_state(FMU(instance), "fmi3GetFMUState", FMUState);
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)gc_set_state(FMU(instance), "fmi3SetFMUState", FMUState);
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)gc_free_state(FMU(instance), FMUState);
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    return (fmi3Status)gc_serialized_state_size(FMU(instance), "fmi3SerializedFMUStateSize", size);
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return (fmi3Status)gc_serialize_state(FMU(instance), "fmi3SerializeFMUState", FMUState, serializedState, size);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)gc_deserialize_state(FMU(instance), "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---------------------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    INSTANCE(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    status = (fmi3Status)gc_do_step(FMU(instance), "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (lastSuccessfulTime) *lastSuccessfulTime = FMU(instance)->s.time; /* unchanged after an error */
    return status;
}

/* ---------------------------------------------------------------------------------------------- */
/* not provided: model exchange, scheduled execution, event mode, clocks, configuration, derivatives */
#define UNSUPPORTED(fn, why, ...)                                                                                  \
    fmi3Status fn(fmi3Instance instance, __VA_ARGS__) {                                                            \
        INSTANCE(instance);                                                                                        \
        return FAIL(instance, #fn " is not supported: " why);                                                       \
    }
#define NO_EVENTS "GuidanceC3 has no event mode (hasEventMode = false)"
#define NO_CLOCKS "GuidanceC3 has no clocks"
#define CS_ONLY "GuidanceC3 is a co-simulation FMU"

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateModelExchange: " CS_ONLY " (no model exchange)");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateScheduledExecution: " CS_ONLY " (no scheduled execution)");
    return NULL;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE(instance);
    return FAIL(instance, "fmi3EnterEventMode is not supported: " NO_EVENTS);
}
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE(instance);
    return FAIL(instance, "fmi3EnterStepMode is not supported: " NO_EVENTS);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    INSTANCE(instance);
    return FAIL(instance, "fmi3EvaluateDiscreteStates is not supported: " NO_EVENTS);
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    INSTANCE(instance);
    return FAIL(instance, "fmi3EnterConfigurationMode is not supported: GuidanceC3 has no structural parameters");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    INSTANCE(instance);
    return FAIL(instance, "fmi3ExitConfigurationMode is not supported: GuidanceC3 has no structural parameters");
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE(instance);
    return FAIL(instance, "fmi3EnterContinuousTimeMode is not supported: " CS_ONLY);
}

UNSUPPORTED(fmi3UpdateDiscreteStates, NO_EVENTS, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *c, fmi3Boolean *d,
            fmi3Boolean *e, fmi3Float64 *f)
UNSUPPORTED(fmi3GetClock, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, fmi3Clock values[])
UNSUPPORTED(fmi3SetClock, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, const fmi3Clock values[])
UNSUPPORTED(fmi3GetIntervalDecimal, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, fmi3Float64 intervals[],
            fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetIntervalFraction, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, fmi3UInt64 counters[],
            fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetShiftDecimal, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, fmi3Float64 shifts[])
UNSUPPORTED(fmi3GetShiftFraction, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, fmi3UInt64 counters[],
            fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetIntervalDecimal, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, const fmi3Float64 intervals[])
UNSUPPORTED(fmi3SetIntervalFraction, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetShiftDecimal, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, const fmi3Float64 shifts[])
UNSUPPORTED(fmi3SetShiftFraction, NO_CLOCKS, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3ActivateModelPartition, NO_CLOCKS, fmi3ValueReference clockReference, fmi3Float64 activationTime)
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, "no dependency information", fmi3ValueReference vr, size_t *n)
UNSUPPORTED(fmi3GetVariableDependencies, "no dependency information", fmi3ValueReference dependent,
            size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
            size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies)
UNSUPPORTED(fmi3GetDirectionalDerivative, "no directional derivatives", const fmi3ValueReference unknowns[],
            size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
            size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED(fmi3GetAdjointDerivative, "no adjoint derivatives", const fmi3ValueReference unknowns[],
            size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
            size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder = 0", const fmi3ValueReference vr[], size_t n,
            const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
UNSUPPORTED(fmi3CompletedIntegratorStep, CS_ONLY, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
            fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
UNSUPPORTED(fmi3SetTime, CS_ONLY, fmi3Float64 time)
UNSUPPORTED(fmi3SetContinuousStates, CS_ONLY, const fmi3Float64 x[], size_t n)
UNSUPPORTED(fmi3GetContinuousStateDerivatives, CS_ONLY, fmi3Float64 derivatives[], size_t n)
UNSUPPORTED(fmi3GetEventIndicators, CS_ONLY, fmi3Float64 eventIndicators[], size_t n)
UNSUPPORTED(fmi3GetContinuousStates, CS_ONLY, fmi3Float64 x[], size_t n)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates, CS_ONLY, fmi3Float64 nominals[], size_t n)
UNSUPPORTED(fmi3GetNumberOfEventIndicators, CS_ONLY, size_t *n)
UNSUPPORTED(fmi3GetNumberOfContinuousStates, CS_ONLY, size_t *n)
