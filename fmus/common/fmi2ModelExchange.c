/* legcosim FMU glue: the FMI 2.0 Model Exchange functions, thin forwarders to exchange.c
 * (built only into FMUs with continuous states, MODEL_EXCHANGE; fmi3ModelExchange.c mirrors
 * it). */
#include "fmi2Functions.h"
#include "model.h"

#define M ((ModelInstance *)c)
#define CHECK(fname, allowed)                                                        \
    do {                                                                             \
        if (!c) return fmi2Error;                                                    \
        if (instance_check_state(M, fname, (allowed)) != OK) return fmi2Error;       \
    } while (0)
#define MODES (StateEventMode | StateStepMode)
#define ANY_MODE (StateInitializationMode | StateEventMode | StateStepMode | StateTerminated)

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK("fmi2EnterEventMode", StateStepMode | StateEventMode);
    return (fmi2Status)instance_enter_event_mode(M);
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    bool need, term, nominals, values, defined;
    CHECK("fmi2NewDiscreteStates", StateEventMode);
    instance_no_discrete_states(&need, &term, &nominals, &values, &defined,
                                &info->nextEventTime);
    info->newDiscreteStatesNeeded = need;
    info->terminateSimulation = term;
    info->nominalsOfContinuousStatesChanged = nominals;
    info->valuesOfContinuousStatesChanged = values;
    info->nextEventTimeDefined = defined;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK("fmi2EnterContinuousTimeMode", StateEventMode);
    return (fmi2Status)instance_enter_continuous_time_mode(M);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2CompletedIntegratorStep", StateStepMode);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK("fmi2SetTime", MODES);
    return (fmi2Status)instance_set_time(M, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK("fmi2SetContinuousStates", StateStepMode);
    return (fmi2Status)instance_set_states(M, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK("fmi2GetDerivatives", ANY_MODE);
    return (fmi2Status)instance_get_derivatives(M, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK("fmi2GetEventIndicators", ANY_MODE);
    return (fmi2Status)instance_get_indicators(M, "fmi2GetEventIndicators", ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK("fmi2GetContinuousStates", ANY_MODE);
    return (fmi2Status)instance_get_states(M, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[],
                                             size_t nx) {
    CHECK("fmi2GetNominalsOfContinuousStates", ANY_MODE | StateInstantiated);
    return (fmi2Status)instance_get_nominals(M, "fmi2GetNominalsOfContinuousStates",
                                             x_nominal, nx);
}
