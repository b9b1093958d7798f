/*
 * fmi3.c - the FMI 3.0 API (Model Exchange and Co-Simulation) of the shared framework.
 *
 * One source, both standards: this file includes fmi2.c and implements every FMI 3.0
 * function on top of its functions, so the state machine, the argument checks and the
 * model interface (model.h) are those of the FMI 2.0 build (the FMI 3.0 binary exports
 * the FMI 2.0 functions as well: the standard's fmi2Functions.h adds no prefix). An FMI 3.0 build compiles fmi3.c and the model's model.c; an FMI 2.0
 * build compiles fmi2.c and model.c. Float64 maps to Real, Int32 to Integer, Int64 to
 * Integer (the FMI 3.0 access of Enumeration variables), Boolean to Boolean; the models
 * have no variables of the other FMI 3.0 types, no clocks, no
 * Scheduled Execution and no Event Mode in Co-Simulation.
 */
#include "fmi2.c"

#include <stdint.h>

#include "fmi3Functions.h"

#define LOG_MESSAGE_SIZE 1024

typedef struct {
    fmi2Component inner;                /* the FMI 2.0 instance doing the work */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logMessage;  /* may be NULL */
} Instance3;

/* The FMI 2.0 logger of the inner instance: format, then hand to the FMI 3.0 callback. */
static void logger2(fmi2ComponentEnvironment environment, fmi2String instanceName, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    const Instance3 *w = (const Instance3 *)environment;
    char text[LOG_MESSAGE_SIZE];
    va_list args;

    (void)instanceName;
    if (w == NULL || w->logMessage == NULL) {
        return;
    }
    va_start(args, message);
    vsnprintf(text, sizeof(text), message, args);
    va_end(args);
    w->logMessage(w->environment, (fmi3Status)status, category, text);
}

static void log3(const Instance3 *w, const char *format, ...) MODEL_PRINTF_FORMAT(2, 3);

static void log3(const Instance3 *w, const char *format, ...)
{
    char text[LOG_MESSAGE_SIZE];
    va_list args;

    if (w == NULL || w->logMessage == NULL) {
        return;
    }
    va_start(args, format);
    vsnprintf(text, sizeof(text), format, args);
    va_end(args);
    w->logMessage(w->environment, fmi3Error, "logStatusError", text);
}

#define W ((Instance3 *)instance)
#define INNER (instance == NULL ? NULL : W->inner)

static fmi3Instance instantiate(fmi3String instanceName, fmi2Type type, fmi3String token,
                                fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback logMessage)
{
    Instance3 *w = (Instance3 *)calloc(1, sizeof(Instance3));
    fmi2CallbackFunctions callbacks;

    if (w == NULL) {
        return NULL;
    }
    w->environment = environment;
    w->logMessage = logMessage;
    memset(&callbacks, 0, sizeof(callbacks));
    callbacks.logger = logger2;
    callbacks.componentEnvironment = w;
    w->inner = fmi2Instantiate(instanceName, type, token, resourcePath, &callbacks,
                               visible ? fmi2True : fmi2False, loggingOn ? fmi2True : fmi2False);
    if (w->inner == NULL) {
        free(w);
        return NULL;
    }
    return w;
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return (fmi3Status)fmi2SetDebugLogging(INNER, loggingOn ? fmi2True : fmi2False, nCategories,
                                           categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    return instantiate(instanceName, fmi2ModelExchange, instantiationToken, resourcePath, visible,
                       loggingOn, instanceEnvironment, logMessage);
}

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
    Instance3 probe;

    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    probe.environment = instanceEnvironment;
    probe.logMessage = logMessage;
    if (eventModeUsed) {
        log3(&probe, "fmi3InstantiateCoSimulation: eventModeUsed is not supported "
             "(hasEventMode=\"false\" in modelDescription.xml)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log3(&probe, "fmi3InstantiateCoSimulation: intermediate variables are not supported");
        return NULL;
    }
    return instantiate(instanceName, fmi2CoSimulation, instantiationToken, resourcePath, visible,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    Instance3 probe;

    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    probe.environment = instanceEnvironment;
    probe.logMessage = logMessage;
    log3(&probe, "fmi3InstantiateScheduledExecution: Scheduled Execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance == NULL) {
        return;
    }
    fmi2FreeInstance(W->inner);
    free(W);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    fmi2Status status = fmi2SetupExperiment(INNER, toleranceDefined ? fmi2True : fmi2False, tolerance,
                                            startTime, stopTimeDefined ? fmi2True : fmi2False, stopTime);

    return (fmi3Status)(status > fmi2Warning ? status : fmi2EnterInitializationMode(INNER));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return (fmi3Status)fmi2ExitInitializationMode(INNER);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return (fmi3Status)fmi2EnterEventMode(INNER);
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return (fmi3Status)fmi2Terminate(INNER);
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return (fmi3Status)fmi2Reset(INNER);
}

/* ---------------------------------------------------------------- getting and setting */

static int wrongValueCount(fmi3Instance instance, const char *function, size_t nvr, size_t nValues)
{
    if (nvr != nValues) {
        log3(W, "%s: nValues = %lu must equal nValueReferences = %lu (all variables are scalars)",
             function, (unsigned long)nValues, (unsigned long)nvr);
        return 1;
    }
    return 0;
}

/* A type the models do not use: only the empty call is valid. */
static fmi3Status noVariables3(fmi3Instance instance, const char *function,
                               const fmi3ValueReference vr[], size_t nvr)
{
    if (instance == NULL) {
        return fmi3Error;
    }
    if (nvr == 0) {
        return fmi3OK;
    }
    log3(W, "%s: unknown value reference %u (%s has no variables of this type)", function,
         vr == NULL ? 0u : vr[0], MODEL_IDENTIFIER);
    return fmi3Error;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    if (instance == NULL || wrongValueCount(instance, "fmi3GetFloat64", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2GetReal(INNER, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    if (instance == NULL || wrongValueCount(instance, "fmi3SetFloat64", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2SetReal(INNER, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    if (instance == NULL || wrongValueCount(instance, "fmi3GetInt32", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2GetInteger(INNER, valueReferences, nValueReferences, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    if (instance == NULL || wrongValueCount(instance, "fmi3SetInt32", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2SetInteger(INNER, valueReferences, nValueReferences,
                                      (const fmi2Integer *)values);
}

/* fmi3Boolean (bool) and fmi2Boolean (int) differ in size, so do fmi3Int64 and fmi2Integer:
 * convert in chunks. Int64 is how FMI 3.0 reads and writes Enumeration variables, which
 * the FMI 2.0 framework keeps as Integer. */
#define CHUNK 64

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int64 values[], size_t nValues)
{
    fmi2Integer buffer[CHUNK] = {0};
    fmi2Status status = fmi2OK, part;
    size_t i, k, n;

    if (instance == NULL || wrongValueCount(instance, "fmi3GetInt64", nValueReferences, nValues)) {
        return fmi3Error;
    }
    if (nValueReferences == 0) {
        return (fmi3Status)fmi2GetInteger(INNER, valueReferences, 0, buffer);
    }
    for (i = 0; i < nValueReferences; i += n) {
        n = nValueReferences - i < CHUNK ? nValueReferences - i : CHUNK;
        part = fmi2GetInteger(INNER, valueReferences + i, n, buffer);
        if (part > fmi2Warning) {
            return (fmi3Status)part;
        }
        status = part > status ? part : status;
        for (k = 0; k < n; k++) {
            values[i + k] = buffer[k];
        }
    }
    return (fmi3Status)status;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int64 values[], size_t nValues)
{
    fmi2Integer buffer[CHUNK] = {0};
    fmi2Status status = fmi2OK, part;
    size_t i, k, n;

    if (instance == NULL || wrongValueCount(instance, "fmi3SetInt64", nValueReferences, nValues)) {
        return fmi3Error;
    }
    if (nValueReferences == 0) {
        return (fmi3Status)fmi2SetInteger(INNER, valueReferences, 0, buffer);
    }
    for (i = 0; i < nValueReferences; i += n) {
        n = nValueReferences - i < CHUNK ? nValueReferences - i : CHUNK;
        for (k = 0; k < n; k++) {
            if (values[i + k] < INT32_MIN || values[i + k] > INT32_MAX) {
                log3(W, "fmi3SetInt64: value %lld of value reference %u is out of range",
                     (long long)values[i + k], valueReferences[i + k]);
                return fmi3Error;
            }
            buffer[k] = (fmi2Integer)values[i + k];
        }
        part = fmi2SetInteger(INNER, valueReferences + i, n, buffer);
        if (part > fmi2Warning) {
            return (fmi3Status)part;
        }
        status = part > status ? part : status;
    }
    return (fmi3Status)status;
}
fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    fmi2Boolean buffer[CHUNK] = {0};
    fmi2Status status = fmi2OK, part;
    size_t i, k, n;

    if (instance == NULL || wrongValueCount(instance, "fmi3GetBoolean", nValueReferences, nValues)) {
        return fmi3Error;
    }
    if (nValueReferences == 0) {
        return (fmi3Status)fmi2GetBoolean(INNER, valueReferences, 0, buffer);
    }
    for (i = 0; i < nValueReferences; i += n) {
        n = nValueReferences - i < CHUNK ? nValueReferences - i : CHUNK;
        part = fmi2GetBoolean(INNER, valueReferences + i, n, buffer);
        if (part > fmi2Warning) {
            return (fmi3Status)part;
        }
        status = part > status ? part : status;
        for (k = 0; k < n; k++) {
            values[i + k] = buffer[k] != fmi2False;
        }
    }
    return (fmi3Status)status;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    fmi2Boolean buffer[CHUNK] = {0};
    fmi2Status status = fmi2OK, part;
    size_t i, k, n;

    if (instance == NULL || wrongValueCount(instance, "fmi3SetBoolean", nValueReferences, nValues)) {
        return fmi3Error;
    }
    if (nValueReferences == 0) {
        return (fmi3Status)fmi2SetBoolean(INNER, valueReferences, 0, buffer);
    }
    for (i = 0; i < nValueReferences; i += n) {
        n = nValueReferences - i < CHUNK ? nValueReferences - i : CHUNK;
        for (k = 0; k < n; k++) {
            buffer[k] = values[i + k] ? fmi2True : fmi2False;
        }
        part = fmi2SetBoolean(INNER, valueReferences + i, n, buffer);
        if (part > fmi2Warning) {
            return (fmi3Status)part;
        }
        status = part > status ? part : status;
    }
    return (fmi3Status)status;
}

#define NO_VARIABLES_GET(Type)                                                                    \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],  \
                             size_t nValueReferences, fmi3##Type values[], size_t nValues)       \
    {                                                                                            \
        (void)values;                                                                            \
        (void)nValues;                                                                           \
        return noVariables3(instance, "fmi3Get" #Type, valueReferences, nValueReferences);       \
    }

#define NO_VARIABLES_SET(Type)                                                                    \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],  \
                             size_t nValueReferences, const fmi3##Type values[], size_t nValues) \
    {                                                                                            \
        (void)values;                                                                            \
        (void)nValues;                                                                           \
        return noVariables3(instance, "fmi3Set" #Type, valueReferences, nValueReferences);       \
    }

NO_VARIABLES_GET(Float32)
NO_VARIABLES_GET(Int8)
NO_VARIABLES_GET(UInt8)
NO_VARIABLES_GET(Int16)
NO_VARIABLES_GET(UInt16)
NO_VARIABLES_GET(UInt32)
NO_VARIABLES_GET(UInt64)
NO_VARIABLES_GET(String)
NO_VARIABLES_SET(Float32)
NO_VARIABLES_SET(Int8)
NO_VARIABLES_SET(UInt8)
NO_VARIABLES_SET(Int16)
NO_VARIABLES_SET(UInt16)
NO_VARIABLES_SET(UInt32)
NO_VARIABLES_SET(UInt64)
NO_VARIABLES_SET(String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return noVariables3(instance, "fmi3GetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return noVariables3(instance, "fmi3SetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)values;
    return noVariables3(instance, "fmi3GetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)values;
    return noVariables3(instance, "fmi3SetClock", valueReferences, nValueReferences);
}

/* ---------------------------------------------------------------- unsupported capabilities */

static fmi3Status unsupported3(fmi3Instance instance, const char *function, const char *capability)
{
    if (instance != NULL) {
        log3(W, "%s is not supported (%s in modelDescription.xml)", function, capability);
    }
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return unsupported3(instance, "fmi3GetNumberOfVariableDependencies", "the ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported3(instance, "fmi3GetVariableDependencies", "the ModelStructure");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return unsupported3(instance, "fmi3GetFMUState", "canGetAndSetFMUState=\"false\"");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    (void)FMUState;
    return unsupported3(instance, "fmi3SetFMUState", "canGetAndSetFMUState=\"false\"");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return unsupported3(instance, "fmi3FreeFMUState", "canGetAndSetFMUState=\"false\"");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    (void)size;
    return unsupported3(instance, "fmi3SerializedFMUStateSize", "canSerializeFMUState=\"false\"");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return unsupported3(instance, "fmi3SerializeFMUState", "canSerializeFMUState=\"false\"");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return unsupported3(instance, "fmi3DeserializeFMUState", "canSerializeFMUState=\"false\"");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported3(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives=\"false\"");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported3(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=\"false\"");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported3(instance, "fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported3(instance, "fmi3ExitConfigurationMode", "no structural parameters");
}

static fmi3Status clockArguments(const void *a, const void *b, const void *c)
{
    (void)a;
    (void)b;
    (void)c;
    return fmi3OK;
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    clockArguments(intervals, qualifiers, NULL);
    return noVariables3(instance, "fmi3GetIntervalDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    clockArguments(counters, resolutions, qualifiers);
    return noVariables3(instance, "fmi3GetIntervalFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    clockArguments(shifts, NULL, NULL);
    return noVariables3(instance, "fmi3GetShiftDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    clockArguments(counters, resolutions, NULL);
    return noVariables3(instance, "fmi3GetShiftFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    clockArguments(intervals, NULL, NULL);
    return noVariables3(instance, "fmi3SetIntervalDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    clockArguments(counters, resolutions, NULL);
    return noVariables3(instance, "fmi3SetIntervalFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    clockArguments(shifts, NULL, NULL);
    return noVariables3(instance, "fmi3SetShiftDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    clockArguments(counters, resolutions, NULL);
    return noVariables3(instance, "fmi3SetShiftFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return unsupported3(instance, "fmi3EvaluateDiscreteStates", "no clocks");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return unsupported3(instance, "fmi3ActivateModelPartition", "no Scheduled Execution");
}

/* ---------------------------------------------------------------- Model Exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    fmi2EventInfo info;
    fmi2Status status = fmi2NewDiscreteStates(INNER, &info);

    if (status > fmi2Warning) {
        return (fmi3Status)status;
    }
    /* every output argument is optional in FMI 3.0 */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = info.newDiscreteStatesNeeded != fmi2False;
    if (terminateSimulation) *terminateSimulation = info.terminateSimulation != fmi2False;
    if (nominalsOfContinuousStatesChanged)
        *nominalsOfContinuousStatesChanged = info.nominalsOfContinuousStatesChanged != fmi2False;
    if (valuesOfContinuousStatesChanged)
        *valuesOfContinuousStatesChanged = info.valuesOfContinuousStatesChanged != fmi2False;
    if (nextEventTimeDefined) *nextEventTimeDefined = info.nextEventTimeDefined != fmi2False;
    if (nextEventTime) *nextEventTime = info.nextEventTime;
    return (fmi3Status)status;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return (fmi3Status)fmi2EnterContinuousTimeMode(INNER);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    fmi2Boolean enter = fmi2False, terminate = fmi2False;
    fmi2Status status = fmi2CompletedIntegratorStep(INNER, noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False,
                                                    &enter, &terminate);

    if (enterEventMode) *enterEventMode = enter != fmi2False;
    if (terminateSimulation) *terminateSimulation = terminate != fmi2False;
    return (fmi3Status)status;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    return (fmi3Status)fmi2SetTime(INNER, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    return (fmi3Status)fmi2SetContinuousStates(INNER, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    return (fmi3Status)fmi2GetDerivatives(INNER, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    return (fmi3Status)fmi2GetEventIndicators(INNER, eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    return (fmi3Status)fmi2GetContinuousStates(INNER, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    return (fmi3Status)fmi2GetNominalsOfContinuousStates(INNER, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    if (instance == NULL || nEventIndicators == NULL) {
        return fmi3Error;
    }
    *nEventIndicators = NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    if (instance == NULL || nContinuousStates == NULL) {
        return fmi3Error;
    }
    *nContinuousStates = NX;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return unsupported3(instance, "fmi3EnterStepMode", "hasEventMode=\"false\"");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported3(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=\"0\"");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    fmi2Status status = fmi2DoStep(INNER, currentCommunicationPoint, communicationStepSize,
                                   noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);

    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) {
        *lastSuccessfulTime = status <= fmi2Warning ? currentCommunicationPoint + communicationStepSize
                                                    : currentCommunicationPoint;
    }
    return (fmi3Status)status;
}
