/* legcosim FMU glue: the FMI 3.0 Model Exchange functions, thin forwarders to exchange.c
 * (built only into FMUs with continuous states, MODEL_EXCHANGE; fmi2ModelExchange.c mirrors
 * it). */
#include "fmi3Functions.h"
#include "model.h"

#define M ((ModelInstance *)instance)
#define CHECK(fname, allowed)                                                        \
    do {                                                                             \
        if (!instance) return fmi3Error;                                             \
        if (instance_check_state(M, fname, (allowed)) != OK) return fmi3Error;       \
    } while (0)
#define MODES (StateEventMode | StateStepMode)
#define ANY_MODE (StateInitializationMode | StateEventMode | StateStepMode | StateTerminated)

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    CHECK("fmi3EnterEventMode", StateStepMode | StateEventMode);
    if (!M->modelExchange) return (fmi3Status)instance_unsupported(M, "fmi3EnterEventMode "
                                                                  "(co-simulation)");
    return (fmi3Status)instance_enter_event_mode(M);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    CHECK("fmi3UpdateDiscreteStates", StateEventMode);
    instance_no_discrete_states(discreteStatesNeedUpdate, terminateSimulation,
                                nominalsOfContinuousStatesChanged,
                                valuesOfContinuousStatesChanged, nextEventTimeDefined,
                                nextEventTime);
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    CHECK("fmi3EnterContinuousTimeMode", StateEventMode);
    return (fmi3Status)instance_enter_continuous_time_mode(M);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi3CompletedIntegratorStep", StateStepMode);
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    CHECK("fmi3SetTime", MODES);
    return (fmi3Status)instance_set_time(M, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK("fmi3SetContinuousStates", StateStepMode);
    return (fmi3Status)instance_set_states(M, "fmi3SetContinuousStates", continuousStates,
                                           nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    CHECK("fmi3GetContinuousStateDerivatives", ANY_MODE);
    return (fmi3Status)instance_get_derivatives(M, "fmi3GetContinuousStateDerivatives",
                                                derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators;
    CHECK("fmi3GetEventIndicators", ANY_MODE);
    return (fmi3Status)instance_get_indicators(M, "fmi3GetEventIndicators", nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK("fmi3GetContinuousStates", ANY_MODE);
    return (fmi3Status)instance_get_states(M, "fmi3GetContinuousStates", continuousStates,
                                           nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    CHECK("fmi3GetNominalsOfContinuousStates", ANY_MODE | StateInstantiated);
    return (fmi3Status)instance_get_nominals(M, "fmi3GetNominalsOfContinuousStates", nominals,
                                             nContinuousStates);
}
