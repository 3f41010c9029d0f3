/*
 * GuidanceC3.fmu -- GuidanceC against the FMI 3.0 headers (co-simulation, no event mode).
 *
 * The same variables (names, units, start values), table and law as GuidanceC (guidance_c.c): the law
 * is guidance_law.c, compiled into both FMUs, so both give the same commands at every step. What
 * differs is the FMI 3.0 interface:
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
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "guidance_law.h"

#define VR_INT0 GC_NR
#define VR_BOOL0 (GC_NR + GC_NI)
#define VR_TIME (GC_NR + GC_NI + GC_NB)

typedef enum { ST_INSTANTIATED = 0, ST_INIT = 1, ST_STEPPING = 2, ST_TERMINATED = 3 } gc_mode;

enum { CAT_EVENTS = 0, CAT_WARNING = 1, CAT_ERROR = 2, CAT_ALL = 3, N_CATEGORIES = 4 };
static const char *const CATEGORY_NAMES[N_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError",
                                                         "logAll"};

typedef struct {
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int logging_on;
    int categories[N_CATEGORIES];
    gc_state s;
} gc3_instance;

#define SERIAL_MAGIC 0x47433346u /* "GC3F" */
typedef struct {
    unsigned int magic;
    unsigned int size;
    char token[64];
} gc3_serial_header;

/* ---------------------------------------------------------------------------------------------- */
static void gc3_log(const gc3_instance *m, fmi3Status status, int category, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    if (m == NULL || m->logger == NULL) return;
    /* errors and warnings always reach the importer; fmi3OK messages only when logging is on */
    if (status < fmi3Warning && !(m->logging_on && (m->categories[category] || m->categories[CAT_ALL]))) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    m->logger(m->env, status, CATEGORY_NAMES[category], text);
}

#define GC3_ERROR(m, ...) (gc3_log((m), fmi3Error, CAT_ERROR, __VA_ARGS__), fmi3Error)

static void gc3_report(void *context, int is_error, const char *message) {
    const gc3_instance *m = (const gc3_instance *)context;
    if (is_error) gc3_log(m, fmi3Error, CAT_ERROR, "%s", message);
    else gc3_log(m, fmi3OK, CAT_EVENTS, "%s", message);
}

/* in initialisation mode the outputs follow the inputs (as GuidanceC: no event messages there) */
static void gc3_refresh_init(gc3_instance *m) {
    if (m->s.mode == ST_INIT) {
        int logging_on = m->logging_on;
        m->logging_on = 0;
        gc_reset_latches(&m->s);
        gc_law(&m->s, gc3_report, m);
        m->logging_on = logging_on;
    }
}

/* may a variable of this causality be set now? */
static int gc3_settable(const gc3_instance *m, const char *fn, const char *name, int causality) {
    int mode = m->s.mode;
    if (causality == GC_OUTPUT) {
        gc3_log(m, fmi3Error, CAT_ERROR, "%s: %s is an output and cannot be set", fn, name);
        return 0;
    }
    if (causality == GC_PARAMETER && mode != ST_INSTANTIATED && mode != ST_INIT) {
        gc3_log(m, fmi3Error, CAT_ERROR, "%s: %s is a fixed parameter: set it before fmi3ExitInitializationMode", fn,
                name);
        return 0;
    }
    if (mode == ST_TERMINATED) {
        gc3_log(m, fmi3Error, CAT_ERROR, "%s: %s cannot be set after fmi3Terminate", fn, name);
        return 0;
    }
    return 1;
}

/* the index of value reference vr in a type's block [first, first + count), or -1 (logged) */
static long gc3_index(const gc3_instance *m, const char *fn, fmi3ValueReference vr, unsigned first, unsigned count) {
    if (vr < first || vr >= first + count) {
        gc3_log(m, fmi3Error, CAT_ERROR, "%s: no variable of this type has value reference %u", fn, vr);
        return -1;
    }
    return (long)(vr - first);
}

#define INSTANCE(c)                                                                             \
    gc3_instance *m = (gc3_instance *)(c);                                                      \
    if (m == NULL) return fmi3Error

#define ARRAYS(fn, nvr, nValues, vr, values)                                                    \
    if ((nvr) == 0) return fmi3OK;                                                              \
    if ((vr) == NULL || (values) == NULL) return GC3_ERROR(m, fn ": NULL array");             \
    if ((nValues) != (nvr)) return GC3_ERROR(m, fn ": nValues = %zu, expected %zu (scalars)", (size_t)(nValues), (size_t)(nvr))

/* ---------------------------------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    size_t j;
    int k;
    INSTANCE(instance);
    m->logging_on = loggingOn ? 1 : 0;
    if (nCategories == 0) {
        for (k = 0; k < N_CATEGORIES; k++) m->categories[k] = m->logging_on;
        return fmi3OK;
    }
    if (categories == NULL) return GC3_ERROR(m, "fmi3SetDebugLogging: categories is NULL");
    for (j = 0; j < nCategories; j++) {
        int found = 0;
        for (k = 0; k < N_CATEGORIES; k++) {
            if (categories[j] != NULL && strcmp(categories[j], CATEGORY_NAMES[k]) == 0) {
                m->categories[k] = m->logging_on;
                found = 1;
            }
        }
        if (!found)
            return GC3_ERROR(m, "fmi3SetDebugLogging: unknown log category '%s'", categories[j] ? categories[j] : "(null)");
    }
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    gc3_instance probe, *m;
    int k;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    memset(&probe, 0, sizeof probe);
    probe.logger = logMessage;
    probe.env = instanceEnvironment;
    if (instanceName == NULL || instanceName[0] == '\0') {
        gc3_log(&probe, fmi3Error, CAT_ERROR, "fmi3InstantiateCoSimulation: instanceName must be a non-empty string");
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, GC_GUID) != 0) {
        gc3_log(&probe, fmi3Error, CAT_ERROR, "fmi3InstantiateCoSimulation: instantiationToken %s does not match this "
                "binary's %s", instantiationToken ? instantiationToken : "(null)", GC_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        gc3_log(&probe, fmi3Error, CAT_ERROR, "fmi3InstantiateCoSimulation: GuidanceC3 has no event mode "
                "(hasEventMode = false): instantiate with eventModeUsed = false");
        return NULL;
    }
    m = (gc3_instance *)calloc(1, sizeof *m);
    if (m == NULL) {
        gc3_log(&probe, fmi3Error, CAT_ERROR, "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    m->logger = logMessage;
    m->env = instanceEnvironment;
    m->logging_on = loggingOn ? 1 : 0;
    for (k = 0; k < N_CATEGORIES; k++) m->categories[k] = m->logging_on;
    gc_defaults(&m->s);
    gc_reset_latches(&m->s);
    gc3_log(m, fmi3OK, CAT_EVENTS, "instantiated GuidanceC3 %s (%d table knots, token %s)", instanceName, GC_N, GC_GUID);
    return m;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE(instance);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (m->s.mode != ST_INSTANTIATED)
        return GC3_ERROR(m, "fmi3EnterInitializationMode: only allowed once after instantiation/fmi3Reset");
    if (!isfinite(startTime)) return GC3_ERROR(m, "fmi3EnterInitializationMode: startTime is not finite");
    m->s.time = startTime;
    m->s.mode = ST_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE(instance);
    if (m->s.mode != ST_INIT) return GC3_ERROR(m, "fmi3ExitInitializationMode: not in initialization mode");
    if (gc_check_parameters(&m->s, gc3_report, m)) return fmi3Error;
    gc_reset_latches(&m->s);
    gc_law(&m->s, gc3_report, m);
    m->s.mode = ST_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE(instance);
    if (m->s.mode != ST_STEPPING) return GC3_ERROR(m, "fmi3Terminate: not in step mode");
    m->s.mode = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE(instance);
    gc_defaults(&m->s);
    gc_reset_latches(&m->s);
    return fmi3OK;
}

/* ---------------------------------------------------------------------------------------------- */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    size_t j;
    INSTANCE(instance);
    ARRAYS("fmi3GetFloat64", nValueReferences, nValues, valueReferences, values);
    gc3_refresh_init(m);
    for (j = 0; j < nValueReferences; j++) {
        long k;
        if (valueReferences[j] == VR_TIME) {
            values[j] = m->s.time;
            continue;
        }
        k = gc3_index(m, "fmi3GetFloat64", valueReferences[j], 0, GC_NR);
        if (k < 0) return fmi3Error;
        values[j] = m->s.r[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
    size_t j;
    INSTANCE(instance);
    ARRAYS("fmi3GetInt32", nValueReferences, nValues, valueReferences, values);
    gc3_refresh_init(m);
    for (j = 0; j < nValueReferences; j++) {
        long k = gc3_index(m, "fmi3GetInt32", valueReferences[j], VR_INT0, GC_NI);
        if (k < 0) return fmi3Error;
        values[j] = m->s.i[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues) {
    size_t j;
    INSTANCE(instance);
    ARRAYS("fmi3GetBoolean", nValueReferences, nValues, valueReferences, values);
    gc3_refresh_init(m);
    for (j = 0; j < nValueReferences; j++) {
        long k = gc3_index(m, "fmi3GetBoolean", valueReferences[j], VR_BOOL0, GC_NB);
        if (k < 0) return fmi3Error;
        values[j] = m->s.b[k] ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    size_t j;
    INSTANCE(instance);
    ARRAYS("fmi3SetFloat64", nValueReferences, nValues, valueReferences, values);
    for (j = 0; j < nValueReferences; j++) { /* check all first: either every value is taken or none */
        long k = gc3_index(m, "fmi3SetFloat64", valueReferences[j], 0, GC_NR);
        if (k < 0) return fmi3Error;
        if (!gc3_settable(m, "fmi3SetFloat64", GC_REAL_NAMES[k], GC_REAL_CAUSALITY[k])) return fmi3Error;
        if (!isfinite(values[j]))
            return GC3_ERROR(m, "fmi3SetFloat64: %s = %g is not finite (value rejected, %s keeps %.17g)",
                             GC_REAL_NAMES[k], values[j], GC_REAL_NAMES[k], m->s.r[k]);
        if (values[j] < GC_REAL_MIN[k] || values[j] > GC_REAL_MAX[k])
            return GC3_ERROR(m, "fmi3SetFloat64: %s = %.17g is outside [%.17g, %.17g] %s (value rejected)",
                             GC_REAL_NAMES[k], values[j], GC_REAL_MIN[k], GC_REAL_MAX[k], GC_REAL_UNITS[k]);
    }
    for (j = 0; j < nValueReferences; j++) m->s.r[valueReferences[j]] = values[j];
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues) {
    size_t j;
    INSTANCE(instance);
    ARRAYS("fmi3SetInt32", nValueReferences, nValues, valueReferences, values);
    for (j = 0; j < nValueReferences; j++) {
        long k = gc3_index(m, "fmi3SetInt32", valueReferences[j], VR_INT0, GC_NI);
        if (k < 0) return fmi3Error;
        if (!gc3_settable(m, "fmi3SetInt32", GC_INTEGER_NAMES[k], GC_INTEGER_CAUSALITY[k])) return fmi3Error;
        if (k == GC_I_table_n && (values[j] < 2 || values[j] > GC_N))
            return GC3_ERROR(m, "fmi3SetInt32: table_n = %d must be in [2, %d]", (int)values[j], GC_N);
    }
    for (j = 0; j < nValueReferences; j++) m->s.i[valueReferences[j] - VR_INT0] = values[j];
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues) {
    size_t j;
    INSTANCE(instance);
    ARRAYS("fmi3SetBoolean", nValueReferences, nValues, valueReferences, values);
    for (j = 0; j < nValueReferences; j++) {
        long k = gc3_index(m, "fmi3SetBoolean", valueReferences[j], VR_BOOL0, GC_NB);
        if (k < 0) return fmi3Error;
        if (!gc3_settable(m, "fmi3SetBoolean", GC_BOOLEAN_NAMES[k], GC_BOOLEAN_CAUSALITY[k])) return fmi3Error;
    }
    for (j = 0; j < nValueReferences; j++) m->s.b[valueReferences[j] - VR_BOOL0] = values[j] ? 1 : 0;
    return fmi3OK;
}

/* types GuidanceC3 has no variables of */
#define NO_VARIABLES(fn, ctype, constness)                                                                         \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,     \
                  constness ctype values[], size_t nValues) {                                                     \
        INSTANCE(instance);                                                                                        \
        (void)values; (void)nValues;                                                                               \
        if (nValueReferences == 0) return fmi3OK;                                                                  \
        return GC3_ERROR(m, #fn ": GuidanceC3 has no variable of this type (value reference %u)",                 \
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
    return nValueReferences == 0 ? fmi3OK : GC3_ERROR(m, "fmi3GetBinary: GuidanceC3 has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    INSTANCE(instance);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences == 0 ? fmi3OK : GC3_ERROR(m, "fmi3SetBinary: GuidanceC3 has no Binary variables");
}

/* ---------------------------------------------------------------------------------------------- */
/* FMU state: plain data, copied and serialised (canGetAndSetFMUState, canSerializeFMUState) */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    gc_state *copy;
    INSTANCE(instance);
    if (FMUState == NULL) return GC3_ERROR(m, "fmi3GetFMUState: FMUState is NULL");
    copy = (gc_state *)*FMUState;
    if (copy == NULL) {
        copy = (gc_state *)calloc(1, sizeof *copy);
        if (copy == NULL) return GC3_ERROR(m, "fmi3GetFMUState: out of memory");
    }
    memcpy(copy, &m->s, sizeof *copy);
    *FMUState = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE(instance);
    if (FMUState == NULL) return GC3_ERROR(m, "fmi3SetFMUState: FMUState is NULL");
    memcpy(&m->s, FMUState, sizeof m->s);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE(instance);
    if (FMUState == NULL) return fmi3OK;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INSTANCE(instance);
    (void)FMUState;
    if (size == NULL) return GC3_ERROR(m, "fmi3SerializedFMUStateSize: size is NULL");
    *size = sizeof(gc3_serial_header) + sizeof(gc_state);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    gc3_serial_header hdr;
    INSTANCE(instance);
    if (FMUState == NULL || serializedState == NULL) return GC3_ERROR(m, "fmi3SerializeFMUState: NULL argument");
    if (size < sizeof hdr + sizeof(gc_state))
        return GC3_ERROR(m, "fmi3SerializeFMUState: buffer of %zu bytes is too small (%zu needed)", size,
                         sizeof hdr + sizeof(gc_state));
    memset(&hdr, 0, sizeof hdr);
    hdr.magic = SERIAL_MAGIC;
    hdr.size = (unsigned int)sizeof(gc_state);
    strncpy(hdr.token, GC_GUID, sizeof hdr.token - 1);
    memcpy(serializedState, &hdr, sizeof hdr);
    memcpy(serializedState + sizeof hdr, FMUState, sizeof(gc_state));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    gc3_serial_header hdr;
    gc_state *copy;
    INSTANCE(instance);
    if (serializedState == NULL || FMUState == NULL) return GC3_ERROR(m, "fmi3DeserializeFMUState: NULL argument");
    if (size != sizeof hdr + sizeof(gc_state))
        return GC3_ERROR(m, "fmi3DeserializeFMUState: %zu bytes is not a GuidanceC3 state (%zu expected)", size,
                         sizeof hdr + sizeof(gc_state));
    memcpy(&hdr, serializedState, sizeof hdr);
    if (hdr.magic != SERIAL_MAGIC || hdr.size != sizeof(gc_state) || strncmp(hdr.token, GC_GUID, sizeof hdr.token) != 0)
        return GC3_ERROR(m, "fmi3DeserializeFMUState: not a state of this GuidanceC3 build (token %s)", GC_GUID);
    copy = (gc_state *)calloc(1, sizeof *copy);
    if (copy == NULL) return GC3_ERROR(m, "fmi3DeserializeFMUState: out of memory");
    memcpy(copy, serializedState + sizeof hdr, sizeof *copy);
    if (*FMUState != NULL) free(*FMUState);
    *FMUState = copy;
    return fmi3OK;
}

/* ---------------------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    INSTANCE(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = m->s.time;
    if (m->s.mode != ST_STEPPING) return GC3_ERROR(m, "fmi3DoStep: not in step mode (call fmi3ExitInitializationMode)");
    if (!isfinite(currentCommunicationPoint) || !(communicationStepSize > 0.0) || !isfinite(communicationStepSize))
        return GC3_ERROR(m, "fmi3DoStep: invalid step t = %g, h = %g (need finite t, h > 0)", currentCommunicationPoint,
                         communicationStepSize);
    m->s.time = currentCommunicationPoint; /* the commands are for the inputs at t */
    gc_law(&m->s, gc3_report, m);
    m->s.time = currentCommunicationPoint + communicationStepSize;
    if (lastSuccessfulTime) *lastSuccessfulTime = m->s.time;
    return fmi3OK;
}

/* ---------------------------------------------------------------------------------------------- */
/* not provided: model exchange, scheduled execution, event mode, clocks, configuration, derivatives */
#define UNSUPPORTED(fn, why, ...)                                                                                  \
    fmi3Status fn(fmi3Instance instance, __VA_ARGS__) {                                                            \
        INSTANCE(instance);                                                                                        \
        return GC3_ERROR(m, #fn " is not supported: " why);                                                       \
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
    return GC3_ERROR(m, "fmi3EnterEventMode is not supported: " NO_EVENTS);
}
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE(instance);
    return GC3_ERROR(m, "fmi3EnterStepMode is not supported: " NO_EVENTS);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    INSTANCE(instance);
    return GC3_ERROR(m, "fmi3EvaluateDiscreteStates is not supported: " NO_EVENTS);
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    INSTANCE(instance);
    return GC3_ERROR(m, "fmi3EnterConfigurationMode is not supported: GuidanceC3 has no structural parameters");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    INSTANCE(instance);
    return GC3_ERROR(m, "fmi3ExitConfigurationMode is not supported: GuidanceC3 has no structural parameters");
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE(instance);
    return GC3_ERROR(m, "fmi3EnterContinuousTimeMode is not supported: " CS_ONLY);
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
