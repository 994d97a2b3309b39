/* The FMI 2.0 model exchange functions of the DualArmPlant FMU (those both interfaces share are in
 * fmi2_functions.c): the standard's model exchange states (fmi2_states.h) over the version-neutral model exchange
 * layer (model_exchange.c). The continuous states are [z, dz] (6), their derivatives [dz, ddz]; there are no
 * event indicators and no time events, so event mode has nothing to iterate. States outside the plant's
 * workspace are refused with fmi2Discard, the reason logged and the last accepted state kept.
 */
#include "fmi2Functions.h"
#include "fmi2_states.h"
#include "model_exchange.h"

fmi2Status fmi2EnterEventMode(fmi2Component component) {
    BEGIN("fmi2EnterEventMode", MASK_EnterEventMode);
    enter(c, EVENT_MODE);
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo *eventInfo) {
    BEGIN("fmi2NewDiscreteStates", MASK_NewDiscreteStates);
    if (!eventInfo) {
        da_log(c, DA_LOG_ERROR, "fmi2NewDiscreteStates: NULL eventInfo");
        return result(c, DA_LOG_ERROR);
    }
    eventInfo->newDiscreteStatesNeeded = fmi2False;   /* no discrete states, no events */
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component) {
    BEGIN("fmi2EnterContinuousTimeMode", MASK_EnterContinuousTimeMode);
    enter(c, CONTINUOUS_TIME_MODE);
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi2CompletedIntegratorStep", MASK_CompletedIntegratorStep);
    if (!enterEventMode || !terminateSimulation) {
        da_log(c, DA_LOG_ERROR, "fmi2CompletedIntegratorStep: NULL enterEventMode or terminateSimulation");
        return result(c, DA_LOG_ERROR);
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time) {
    BEGIN("fmi2SetTime", MASK_SetTime);
    return result(c, da_me_set_time(c, "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
    BEGIN("fmi2SetContinuousStates", MASK_SetContinuousStates);
    return result(c, da_me_set_states(c, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
    BEGIN("fmi2GetDerivatives", MASK_Evaluate);
    return result(c, da_me_get_derivatives(c, "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    BEGIN("fmi2GetEventIndicators", MASK_Evaluate);
    if (ni == 0) return fmi2OK;
    da_log(c, DA_LOG_ERROR, "fmi2GetEventIndicators: the FMU has no event indicators, asked for %u", (unsigned)ni);
    return result(c, DA_LOG_ERROR);
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx) {
    BEGIN("fmi2GetContinuousStates", MASK_Evaluate);
    return result(c, da_me_get_states(c, "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx) {
    BEGIN("fmi2GetNominalsOfContinuousStates", MASK_Evaluate | INSTANTIATED);
    if (!x_nominal || nx != DA_ME_STATES) {
        da_log(c, DA_LOG_ERROR, "fmi2GetNominalsOfContinuousStates: expected %d states, got %u", DA_ME_STATES,
               (unsigned)nx);
        return result(c, DA_LOG_ERROR);
    }
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;   /* m, rad and their rates: of order 1 */
    return fmi2OK;
}
