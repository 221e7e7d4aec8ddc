/* legcosim FMU glue: the FMI 2.0 co-simulation API on top of instance.c (see model.h).
 * Structure after the Modelica Reference-FMUs (BSD 2-Clause); independent implementation.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define ANY_STATE (StateInstantiated | StateInitializationMode | StateStepMode | StateEventMode | StateTerminated | StateError)
#define NOT_ERROR (StateInstantiated | StateInitializationMode | StateStepMode | StateEventMode | StateTerminated)
#define SETTABLE (StateInstantiated | StateInitializationMode | StateStepMode | StateEventMode)

static void sink2(ModelInstance *m, Status status, const char *category, const char *message) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)m->cbLogger;
    char buf[2048];
    size_t i, j = 0;
    if (!logger) return;
    /* the message is a printf format for the importer: escape '%' */
    for (i = 0; message[i] && j + 2 < sizeof(buf); i++) {
        if (message[i] == '%') buf[j++] = '%';
        buf[j++] = message[i];
    }
    buf[j] = '\0';
    logger((fmi2ComponentEnvironment)m->cbEnvironment, m->instanceName, (fmi2Status)status,
           category, buf);
}

#define M ((ModelInstance *)c)
#define CHECK(fname, allowed)                                            \
    do {                                                                 \
        if (!c) return fmi2Error;                                        \
        if (instance_check_state(M, fname, (allowed)) != OK) return fmi2Error; \
    } while (0)
/* a function of the API that this glue does not provide: it logs "<fname><note> is not
 * supported" and returns Error */
#define UNSUPPORTED_FN(fname, note, ...)                                                    \
    fmi2Status fname(fmi2Component c, __VA_ARGS__) {                                       \
        return (fmi2Status)instance_unsupported(M, #fname note);                            \
    }

/* ---- common functions ---------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK("fmi2SetDebugLogging", ANY_STATE);
    M->loggingOn = loggingOn ? true : false;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    ModelInstance *m;
    (void)fmuResourceLocation;
    (void)visible;
    m = instance_new(instanceName, sink2, functions ? (void *)functions->logger : NULL,
                     functions ? functions->componentEnvironment : NULL,
                     loggingOn ? true : false);
    if (!m) return NULL;
#ifdef MODEL_EXCHANGE
    m->modelExchange = fmuType == fmi2ModelExchange;
#else
    if (fmuType != fmi2CoSimulation) {
        logError(m, "fmi2Instantiate: this FMU supports Co-Simulation only");
        instance_free(m);
        return NULL;
    }
#endif
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        logError(m, "fmi2Instantiate: GUID '%s' does not match '%s'",
                 fmuGUID ? fmuGUID : "(null)", INSTANTIATION_TOKEN);
        instance_free(m);
        return NULL;
    }
    return (fmi2Component)m;
}

void fmi2FreeInstance(fmi2Component c) { instance_free(M); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    CHECK("fmi2SetupExperiment", StateInstantiated);
    return (fmi2Status)instance_setup(M, startTime, stopTimeDefined ? true : false, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK("fmi2EnterInitializationMode", StateInstantiated);
    return (fmi2Status)instance_enter_initialization(M);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK("fmi2ExitInitializationMode", StateInitializationMode);
    return (fmi2Status)instance_exit_initialization(M);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK("fmi2Terminate", StateStepMode | StateEventMode);
    return (fmi2Status)instance_terminate(M);
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    return (fmi2Status)instance_reset(M);
}

/* ---- variables ----------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK("fmi2GetReal", ANY_STATE);
    return (fmi2Status)instance_get_float64(M, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK("fmi2SetReal", SETTABLE);
    return (fmi2Status)instance_set_float64(M, "fmi2SetReal", vr, nvr, value);
}

#define NO_VARIABLES(fname, type, states, ...)  \
    fmi2Status fname(__VA_ARGS__) {             \
        (void)vr;                               \
        (void)value;                            \
        CHECK(#fname, states);                  \
        return (fmi2Status)instance_no_variables(M, #fname, type, nvr); \
    }

/* the argument check of every fmi2Get/Set of typed values: both arrays present when there
 * are any values (the checks of fmi2GetReal/SetReal are in instance.c) */
#define CHECK_ARGS(fname)                                                                 \
    do {                                                                                  \
        if (nvr > 0 && (!vr || !value)) {                                                 \
            logError(M, "%s: NULL argument", fname);                                      \
            return fmi2Error;                                                             \
        }                                                                                 \
    } while (0)

/* Integer/Enumeration and Boolean values are stored as doubles: convert one at a time */
#define TYPED_GET(fname, vtype, ctype)                                                    \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                     ctype value[]) {                                                     \
        size_t i;                                                                        \
        CHECK(#fname, ANY_STATE);                                                        \
        CHECK_ARGS(#fname);                                                              \
        for (i = 0; i < nvr; i++) {                                                      \
            double x;                                                                    \
            Status s = instance_get_values(M, #fname, vtype, &vr[i], 1, &x);             \
            if (s > Warning) return (fmi2Status)s;                                       \
            value[i] = (ctype)x;                                                         \
        }                                                                                \
        return fmi2OK;                                                                   \
    }
#define TYPED_SET(fname, vtype, ctype, conv)                                              \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                     const ctype value[]) {                                               \
        size_t i;                                                                        \
        CHECK(#fname, SETTABLE);                                                         \
        CHECK_ARGS(#fname);                                                              \
        for (i = 0; i < nvr; i++) {                                                      \
            double x = conv;                                                             \
            Status s = instance_set_values(M, #fname, vtype, &vr[i], 1, &x);             \
            if (s > Warning) return (fmi2Status)s;                                       \
        }                                                                                \
        return fmi2OK;                                                                   \
    }

TYPED_GET(fmi2GetInteger, TypeInteger, fmi2Integer)
TYPED_GET(fmi2GetBoolean, TypeBoolean, fmi2Boolean)
TYPED_SET(fmi2SetInteger, TypeInteger, fmi2Integer, (double)value[i])
TYPED_SET(fmi2SetBoolean, TypeBoolean, fmi2Boolean, value[i] ? 1.0 : 0.0)
NO_VARIABLES(fmi2GetString, "String", ANY_STATE, fmi2Component c,
             const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
NO_VARIABLES(fmi2SetString, "String", NOT_ERROR, fmi2Component c,
             const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])

/* ---- FMU state ----------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2GetFMUstate", NOT_ERROR);
    return (fmi2Status)instance_get_state(M, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK("fmi2SetFMUstate", ANY_STATE);
    return (fmi2Status)instance_set_state(M, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    if (!c) return fmi2Error;
    if (FMUstate) {
        instance_free_state(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK("fmi2SerializedFMUstateSize", ANY_STATE);
    *size = instance_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK("fmi2SerializeFMUstate", ANY_STATE);
    return (fmi2Status)instance_serialize_state(M, FMUstate, (unsigned char *)serializedState,
                                                size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK("fmi2DeSerializeFMUstate", ANY_STATE);
    return (fmi2Status)instance_deserialize_state(M, (const unsigned char *)serializedState,
                                                  size, FMUstate);
}

/* ---- Co-Simulation ------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2DoStep", StateStepMode);
    return (fmi2Status)instance_do_step(M, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return (fmi2Status)instance_unsupported(M, "fmi2CancelStep (doStep is synchronous)");
}

/* fmi2Get<Type>Status: the value of the one status kind of that type this FMU reports,
 * Discard for the other kinds */
#define GET_STATUS(fname, ctype, kind, expr)                                              \
    fmi2Status fname(fmi2Component c, const fmi2StatusKind s, ctype *value) {            \
        CHECK(#fname, ANY_STATE);                                                         \
        if (s != (kind) || !value) return fmi2Discard;                                    \
        *value = (expr);                                                                  \
        return fmi2OK;                                                                    \
    }

GET_STATUS(fmi2GetStatus, fmi2Status, fmi2DoStepStatus,
           M->state == StateError ? fmi2Error : fmi2OK)
GET_STATUS(fmi2GetRealStatus, fmi2Real, fmi2LastSuccessfulTime, M->time)
GET_STATUS(fmi2GetBooleanStatus, fmi2Boolean, fmi2Terminated, fmi2False)

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    CHECK("fmi2GetIntegerStatus", ANY_STATE);
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    CHECK("fmi2GetStringStatus", ANY_STATE);
    return fmi2Discard;
}

/* ---- not provided -------------------------------------------------------------------- */

/* Each logs "<function> is not supported by this FMU" and returns Error. */

#ifndef MODEL_EXCHANGE  /* else fmi2ModelExchange.c */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    return (fmi2Status)instance_unsupported(M, "fmi2EnterEventMode (Model Exchange)");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return (fmi2Status)instance_unsupported(M, "fmi2EnterContinuousTimeMode (Model Exchange)");
}

#endif

/* (the parameters after the component are unused) */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

UNSUPPORTED_FN(fmi2GetDirectionalDerivative, "", const fmi2ValueReference vUnknown_ref[],
               size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
               const fmi2Real dvKnown[], fmi2Real dvUnknown[])

#ifndef MODEL_EXCHANGE  /* else fmi2ModelExchange.c */
UNSUPPORTED_FN(fmi2NewDiscreteStates, " (Model Exchange)", fmi2EventInfo *eventInfo)

UNSUPPORTED_FN(fmi2CompletedIntegratorStep, " (Model Exchange)",
               fmi2Boolean noSetFMUStatePriorToCurrentPoint, fmi2Boolean *enterEventMode,
               fmi2Boolean *terminateSimulation)

UNSUPPORTED_FN(fmi2SetTime, " (Model Exchange)", fmi2Real time)

UNSUPPORTED_FN(fmi2SetContinuousStates, " (Model Exchange)", const fmi2Real x[], size_t nx)

UNSUPPORTED_FN(fmi2GetDerivatives, " (Model Exchange)", fmi2Real derivatives[], size_t nx)

UNSUPPORTED_FN(fmi2GetEventIndicators, " (Model Exchange)", fmi2Real eventIndicators[],
               size_t ni)

UNSUPPORTED_FN(fmi2GetContinuousStates, " (Model Exchange)", fmi2Real x[], size_t nx)

UNSUPPORTED_FN(fmi2GetNominalsOfContinuousStates, " (Model Exchange)", fmi2Real x_nominal[],
               size_t nx)

#endif

UNSUPPORTED_FN(fmi2SetRealInputDerivatives, "", const fmi2ValueReference vr[], size_t nvr,
               const fmi2Integer order[], const fmi2Real value[])

UNSUPPORTED_FN(fmi2GetRealOutputDerivatives, "", const fmi2ValueReference vr[], size_t nvr,
               const fmi2Integer order[], fmi2Real value[])

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
