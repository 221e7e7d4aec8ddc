/* legcosim FMU glue: the FMI 3.0 co-simulation API on top of instance.c (see model.h).
 * Structure after the Modelica Reference-FMUs (BSD 2-Clause); independent implementation.
 * Co-simulation without event mode, intermediate update or early return.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

#define ANY_STATE (StateInstantiated | StateInitializationMode | StateStepMode | StateEventMode | StateTerminated | StateError)
#define NOT_ERROR (StateInstantiated | StateInitializationMode | StateStepMode | StateEventMode | StateTerminated)
#define SETTABLE (StateInstantiated | StateInitializationMode | StateStepMode | StateEventMode)

static void sink3(ModelInstance *m, Status status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)m->cbLogger;
    if (!logger) return;
    logger((fmi3InstanceEnvironment)m->cbEnvironment, (fmi3Status)status, category, message);
}

#define M ((ModelInstance *)instance)
#define CHECK(fname, allowed)                                                   \
    do {                                                                        \
        if (!instance) return fmi3Error;                                        \
        if (instance_check_state(M, fname, (allowed)) != OK) return fmi3Error;  \
    } while (0)
/* the argument checks of every fmi3Get/Set of values: one value per value reference, and
 * both arrays present when there are any */
#define CHECK_ARGS(fname)                                                                  \
    do {                                                                                   \
        if (nValues != nValueReferences || (nValues > 0 && (!valueReferences || !values))) { \
            logError(M, "%s: bad arguments (nValues %zu, nValueReferences %zu)", fname,     \
                     nValues, nValueReferences);                                          \
            return fmi3Error;                                                              \
        }                                                                                  \
    } while (0)
#define UNSUPPORTED(fname) return (fmi3Status)instance_unsupported(M, fname)
/* a function of the API that this glue does not provide: it logs "<fname><note> is not
 * supported" and returns Error (its parameters after the instance are unused) */
#define UNSUPPORTED_FN(fname, note, ...) \
    fmi3Status fname(fmi3Instance instance, __VA_ARGS__) { UNSUPPORTED(#fname note); }

/* ---- common functions ---------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK("fmi3SetDebugLogging", ANY_STATE);
    M->loggingOn = loggingOn ? true : false;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
#ifdef MODEL_EXCHANGE
    ModelInstance *m;
    (void)resourcePath; (void)visible;
    m = instance_new(instanceName, sink3, (void *)logMessage, instanceEnvironment,
                     loggingOn ? true : false);
    if (!m) return NULL;
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        logError(m, "fmi3InstantiateModelExchange: instantiationToken '%s' does not match '%s'",
                 instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        instance_free(m);
        return NULL;
    }
    m->modelExchange = true;
    return (fmi3Instance)m;
#else
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports Co-Simulation only");
    return NULL;
#endif
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    ModelInstance *m;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    m = instance_new(instanceName, sink3, (void *)logMessage, instanceEnvironment,
                     loggingOn ? true : false);
    if (!m) return NULL;
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        logError(m, "fmi3InstantiateCoSimulation: instantiationToken '%s' does not match '%s'",
                 instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        instance_free(m);
        return NULL;
    }
    if (eventModeUsed) {
        logError(m, "fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode=false)");
        instance_free(m);
        return NULL;
    }
    return (fmi3Instance)m;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { instance_free(M); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Status s;
    (void)toleranceDefined;
    (void)tolerance;
    CHECK("fmi3EnterInitializationMode", StateInstantiated);
    s = instance_setup(M, startTime, stopTimeDefined ? true : false, stopTime);
    if (s > Warning) return (fmi3Status)s;
    return (fmi3Status)instance_enter_initialization(M);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK("fmi3ExitInitializationMode", StateInitializationMode);
    return (fmi3Status)instance_exit_initialization(M);
}

#ifndef MODEL_EXCHANGE  /* else fmi3ModelExchange.c */
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { UNSUPPORTED("fmi3EnterEventMode"); }
#endif

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK("fmi3Terminate", StateStepMode | StateEventMode);
    return (fmi3Status)instance_terminate(M);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    return (fmi3Status)instance_reset(M);
}

/* ---- variables ----------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    CHECK("fmi3GetFloat64", ANY_STATE);
    CHECK_ARGS("fmi3GetFloat64");
    return (fmi3Status)instance_get_float64(M, "fmi3GetFloat64", valueReferences,
                                            nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    CHECK("fmi3SetFloat64", SETTABLE);
    CHECK_ARGS("fmi3SetFloat64");
    return (fmi3Status)instance_set_float64(M, "fmi3SetFloat64", valueReferences,
                                            nValueReferences, values);
}

#define NO_GET(fname, type, ctype)                                                         \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                     size_t nValueReferences, ctype values[], size_t nValues) {            \
        (void)valueReferences; (void)values; (void)nValues;                                \
        CHECK(#fname, ANY_STATE);                                                          \
        return (fmi3Status)instance_no_variables(M, #fname, type, nValueReferences);       \
    }
#define NO_SET(fname, type, ctype)                                                         \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                     size_t nValueReferences, const ctype values[], size_t nValues) {      \
        (void)valueReferences; (void)values; (void)nValues;                                \
        CHECK(#fname, NOT_ERROR);                                                          \
        return (fmi3Status)instance_no_variables(M, #fname, type, nValueReferences);       \
    }

NO_GET(fmi3GetFloat32, "Float32", fmi3Float32)
NO_GET(fmi3GetInt8, "Int8", fmi3Int8)
NO_GET(fmi3GetUInt8, "UInt8", fmi3UInt8)
NO_GET(fmi3GetInt16, "Int16", fmi3Int16)
NO_GET(fmi3GetUInt16, "UInt16", fmi3UInt16)
NO_GET(fmi3GetUInt32, "UInt32", fmi3UInt32)
NO_GET(fmi3GetUInt64, "UInt64", fmi3UInt64)
NO_GET(fmi3GetString, "String", fmi3String)
NO_SET(fmi3SetFloat32, "Float32", fmi3Float32)
NO_SET(fmi3SetInt8, "Int8", fmi3Int8)
NO_SET(fmi3SetUInt8, "UInt8", fmi3UInt8)
NO_SET(fmi3SetInt16, "Int16", fmi3Int16)
NO_SET(fmi3SetUInt16, "UInt16", fmi3UInt16)
NO_SET(fmi3SetUInt32, "UInt32", fmi3UInt32)
NO_SET(fmi3SetUInt64, "UInt64", fmi3UInt64)

/* Int32 (Integer), Int64 (Enumeration) and Boolean values are stored as doubles */
#define TYPED_GET(fname, vtype, ctype)                                                    \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],   \
                     size_t nValueReferences, ctype values[], size_t nValues) {           \
        size_t i;                                                                        \
        CHECK(#fname, ANY_STATE);                                                        \
        CHECK_ARGS(#fname);                                                              \
        for (i = 0; i < nValueReferences; i++) {                                         \
            double x;                                                                    \
            Status s = instance_get_values(M, #fname, vtype, &valueReferences[i], 1, &x); \
            if (s > Warning) return (fmi3Status)s;                                       \
            values[i] = (ctype)x;                                                        \
        }                                                                                \
        return fmi3OK;                                                                   \
    }
#define TYPED_SET(fname, vtype, ctype, conv)                                              \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],   \
                     size_t nValueReferences, const ctype values[], size_t nValues) {     \
        size_t i;                                                                        \
        CHECK(#fname, SETTABLE);                                                         \
        CHECK_ARGS(#fname);                                                              \
        for (i = 0; i < nValueReferences; i++) {                                         \
            double x = conv;                                                             \
            Status s = instance_set_values(M, #fname, vtype, &valueReferences[i], 1, &x); \
            if (s > Warning) return (fmi3Status)s;                                       \
        }                                                                                \
        return fmi3OK;                                                                   \
    }

TYPED_GET(fmi3GetInt32, TypeInteger, fmi3Int32)
TYPED_GET(fmi3GetInt64, TypeInteger, fmi3Int64)
TYPED_GET(fmi3GetBoolean, TypeBoolean, fmi3Boolean)
TYPED_SET(fmi3SetInt32, TypeInteger, fmi3Int32, (double)values[i])
TYPED_SET(fmi3SetInt64, TypeInteger, fmi3Int64, (double)values[i])
TYPED_SET(fmi3SetBoolean, TypeBoolean, fmi3Boolean, values[i] ? 1.0 : 0.0)
NO_SET(fmi3SetString, "String", fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    CHECK("fmi3GetBinary", ANY_STATE);
    return (fmi3Status)instance_no_variables(M, "fmi3GetBinary", "Binary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    CHECK("fmi3SetBinary", NOT_ERROR);
    return (fmi3Status)instance_no_variables(M, "fmi3SetBinary", "Binary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences; (void)values;
    CHECK("fmi3GetClock", ANY_STATE);
    return (fmi3Status)instance_no_variables(M, "fmi3GetClock", "Clock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences; (void)values;
    CHECK("fmi3SetClock", NOT_ERROR);
    return (fmi3Status)instance_no_variables(M, "fmi3SetClock", "Clock", nValueReferences);
}

/* ---- FMU state ----------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK("fmi3GetFMUState", NOT_ERROR);
    return (fmi3Status)instance_get_state(M, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK("fmi3SetFMUState", ANY_STATE);
    return (fmi3Status)instance_set_state(M, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    if (!instance) return fmi3Error;
    if (FMUState) {
        instance_free_state(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    (void)FMUState;
    CHECK("fmi3SerializedFMUStateSize", ANY_STATE);
    *size = instance_state_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK("fmi3SerializeFMUState", ANY_STATE);
    return (fmi3Status)instance_serialize_state(M, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK("fmi3DeserializeFMUState", ANY_STATE);
    return (fmi3Status)instance_deserialize_state(M, serializedState, size, FMUState);
}

/* ---- Model Exchange queries: no event indicators, no continuous states ----------------- */

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    CHECK("fmi3GetNumberOfEventIndicators", ANY_STATE);
    if (nEventIndicators) *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    CHECK("fmi3GetNumberOfContinuousStates", ANY_STATE);
#ifdef MODEL_EXCHANGE
    if (nContinuousStates) *nContinuousStates = NUMBER_OF_STATES;
#else
    if (nContinuousStates) *nContinuousStates = 0;
#endif
    return fmi3OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    CHECK("fmi3EnterStepMode", StateStepMode);  /* already there: no event mode */
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Status s;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi3DoStep", StateStepMode);
    s = instance_do_step(M, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = M->time;
    return (fmi3Status)s;
}

/* ---- not provided -------------------------------------------------------------------- */

/* Each logs "<function> is not supported by this FMU" and returns Error (so does
 * fmi3EnterEventMode above). */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3ExitConfigurationMode");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    UNSUPPORTED("fmi3EvaluateDiscreteStates");
}

#ifndef MODEL_EXCHANGE  /* else fmi3ModelExchange.c */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3EnterContinuousTimeMode (Model Exchange)");
}
#endif

/* (the parameters after the instance are unused) */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

UNSUPPORTED_FN(fmi3GetNumberOfVariableDependencies, "", fmi3ValueReference valueReference,
               size_t *nDependencies)

UNSUPPORTED_FN(fmi3GetVariableDependencies, "", fmi3ValueReference dependent,
               size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
               size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
               size_t nDependencies)

UNSUPPORTED_FN(fmi3GetDirectionalDerivative, "", const fmi3ValueReference unknowns[],
               size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
               const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
               size_t nSensitivity)

UNSUPPORTED_FN(fmi3GetAdjointDerivative, "", const fmi3ValueReference unknowns[],
               size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
               const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
               size_t nSensitivity)

UNSUPPORTED_FN(fmi3GetIntervalDecimal, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, fmi3Float64 intervals[],
               fmi3IntervalQualifier qualifiers[])

UNSUPPORTED_FN(fmi3GetIntervalFraction, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
               fmi3IntervalQualifier qualifiers[])

UNSUPPORTED_FN(fmi3GetShiftDecimal, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, fmi3Float64 shifts[])

UNSUPPORTED_FN(fmi3GetShiftFraction, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])

UNSUPPORTED_FN(fmi3SetIntervalDecimal, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, const fmi3Float64 intervals[])

UNSUPPORTED_FN(fmi3SetIntervalFraction, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, const fmi3UInt64 counters[],
               const fmi3UInt64 resolutions[])

UNSUPPORTED_FN(fmi3SetShiftDecimal, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, const fmi3Float64 shifts[])

UNSUPPORTED_FN(fmi3SetShiftFraction, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, const fmi3UInt64 counters[],
               const fmi3UInt64 resolutions[])

#ifndef MODEL_EXCHANGE  /* else fmi3ModelExchange.c */
UNSUPPORTED_FN(fmi3UpdateDiscreteStates, "", fmi3Boolean *discreteStatesNeedUpdate,
               fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
               fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
               fmi3Float64 *nextEventTime)

UNSUPPORTED_FN(fmi3CompletedIntegratorStep, " (Model Exchange)",
               fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
               fmi3Boolean *terminateSimulation)

UNSUPPORTED_FN(fmi3SetTime, " (Model Exchange)", fmi3Float64 time)

UNSUPPORTED_FN(fmi3SetContinuousStates, " (Model Exchange)",
               const fmi3Float64 continuousStates[], size_t nContinuousStates)

UNSUPPORTED_FN(fmi3GetContinuousStateDerivatives, " (Model Exchange)",
               fmi3Float64 derivatives[], size_t nContinuousStates)

UNSUPPORTED_FN(fmi3GetEventIndicators, " (Model Exchange)", fmi3Float64 eventIndicators[],
               size_t nEventIndicators)

UNSUPPORTED_FN(fmi3GetContinuousStates, " (Model Exchange)", fmi3Float64 continuousStates[],
               size_t nContinuousStates)

UNSUPPORTED_FN(fmi3GetNominalsOfContinuousStates, " (Model Exchange)", fmi3Float64 nominals[],
               size_t nContinuousStates)

#endif

UNSUPPORTED_FN(fmi3GetOutputDerivatives, "", const fmi3ValueReference valueReferences[],
               size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
               size_t nValues)

UNSUPPORTED_FN(fmi3ActivateModelPartition, " (Scheduled Execution)",
               fmi3ValueReference clockReference, fmi3Float64 activationTime)

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
