/* legcosim FMU glue: the FMI 2.0 co-simulation API on top of instance.c (see model.h).
 * Structure after the Modelica Reference-FMUs (BSD 2-Clause); independent implementation.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define ANY_STATE (StateInstantiated | StateInitializationMode | StateStepMode | StateTerminated | StateError)
#define NOT_ERROR (StateInstantiated | StateInitializationMode | StateStepMode | StateTerminated)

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
    if (fmuType != fmi2CoSimulation) {
        logError(m, "fmi2Instantiate: this FMU supports Co-Simulation only");
        instance_free(m);
        return NULL;
    }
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
    CHECK("fmi2Terminate", StateStepMode);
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
    CHECK("fmi2SetReal", StateInstantiated | StateInitializationMode | StateStepMode);
    return (fmi2Status)instance_set_float64(M, "fmi2SetReal", vr, nvr, value);
}

#define NO_VARIABLES(fname, type, states, ...)  \
    fmi2Status fname(__VA_ARGS__) {             \
        (void)vr;                               \
        (void)value;                            \
        CHECK(#fname, states);                  \
        return (fmi2Status)instance_no_variables(M, #fname, type, nvr); \
    }

/* Integer/Enumeration and Boolean values are stored as doubles: convert one at a time */
#define TYPED_GET(fname, vtype, ctype)                                                    \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                     ctype value[]) {                                                     \
        size_t i;                                                                        \
        CHECK(#fname, ANY_STATE);                                                        \
        if (nvr > 0 && (!vr || !value)) {                                                \
            logError(M, "%s: NULL argument", #fname);                                    \
            return fmi2Error;                                                            \
        }                                                                                \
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
        CHECK(#fname, StateInstantiated | StateInitializationMode | StateStepMode);      \
        if (nvr > 0 && (!vr || !value)) {                                                \
            logError(M, "%s: NULL argument", #fname);                                    \
            return fmi2Error;                                                            \
        }                                                                                \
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

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    return (fmi2Status)instance_unsupported(M, "fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange: not provided ---------------------------------------------------- */

#define NOT_ME(call) return (fmi2Status)instance_unsupported(M, call " (Model Exchange)")

fmi2Status fmi2EnterEventMode(fmi2Component c) { NOT_ME("fmi2EnterEventMode"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    (void)eventInfo;
    NOT_ME("fmi2NewDiscreteStates");
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { NOT_ME("fmi2EnterContinuousTimeMode"); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NOT_ME("fmi2CompletedIntegratorStep");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    NOT_ME("fmi2SetTime");
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    NOT_ME("fmi2SetContinuousStates");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    NOT_ME("fmi2GetDerivatives");
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators; (void)ni;
    NOT_ME("fmi2GetEventIndicators");
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    NOT_ME("fmi2GetContinuousStates");
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal; (void)nx;
    NOT_ME("fmi2GetNominalsOfContinuousStates");
}

/* ---- Co-Simulation ------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)instance_unsupported(M, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)instance_unsupported(M, "fmi2GetRealOutputDerivatives");
}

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

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK("fmi2GetStatus", ANY_STATE);
    if (s == fmi2DoStepStatus && value) {
        *value = M->state == StateError ? fmi2Error : fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK("fmi2GetRealStatus", ANY_STATE);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = M->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    CHECK("fmi2GetIntegerStatus", ANY_STATE);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK("fmi2GetBooleanStatus", ANY_STATE);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    CHECK("fmi2GetStringStatus", ANY_STATE);
    return fmi2Discard;
}
