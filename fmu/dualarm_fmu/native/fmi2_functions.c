/* The FMI 2.0 interface of the DualArmPlant FMU, co-simulation and the functions both interfaces share (model
 * exchange's own are in fmi2_model_exchange.c): the standard's state machine (fmi2_states.h) and the mapping of
 * its calls to the instance layer (plant_instance.c: values, checks, plant, step, saved states, logging); the
 * equations are in dualarm_model.c.
 *
 * The state machine is the table of FMI 2.0.4 section 4.2.4 (the masks below; the Reference-FMUs' and fmusdk's
 * are the same, with the standard's error state kept apart from terminated). A function called in a state where
 * the table does not allow it returns fmi2Error. Every fmi2Error puts the instance in the error state, where
 * only the table's error column is allowed (get values and FMU states for debugging, fmi2SetFMUstate to go back
 * to a state saved before, fmi2Reset, fmi2FreeInstance). fmi2DoStep: fmi2Discard (state stepFailed, state kept)
 * when the step cannot be taken; fmi2Terminated is then true if the plant left its workspace (the run is over:
 * the host stops), false for a non-finite input or too many substeps (another input or a shorter step may go
 * on). Either way going on needs fmi2SetFMUstate with a state saved before (stepFailed allows no fmi2DoStep); a
 * host that calls on after the run has ended reads NaN outputs from then on. In the error state a refused call is
 * logged once, not once per call. Every call is logged under logCalls when that category is on.
 * The FMU never runs a step asynchronously (no fmi2Pending, so no stepInProgress or stepCanceled) and never
 * returns fmi2Fatal.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_states.h"
#include "model_exchange.h"
#include "plant_instance.h"
#include "config.h"


/* ------------------------------------------------------------------------------------------- life cycle */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

/* The logger, through the copy of the host's callbacks the instance keeps (host.environment). */
static void host_log(void *environment, const char *name, DaLevel status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = environment;
    cb->logger(cb->componentEnvironment, name, (fmi2Status)status, category, message);
}

static void refuse_instantiate(const fmi2CallbackFunctions *functions, const char *name, const char *why) {
    if (functions->logger)
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", "fmi2Instantiate: %s",
                          why);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;   /* the FMU reads no resources: any URI (or none) will do */
    (void)visible;
    if (!functions) return NULL;
    const char *name = instanceName ? instanceName : "DualArmPlant";
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        refuse_instantiate(functions, name, "fmuType is neither fmi2ModelExchange nor fmi2CoSimulation");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, DA_MODEL_GUID) != 0) {
        refuse_instantiate(functions, name, "the GUID does not match this FMU's " DA_MODEL_GUID);
        return NULL;
    }
    /* the callbacks must outlive the caller's struct: the instance keeps a copy */
    fmi2CallbackFunctions *copy = functions->allocateMemory ? functions->allocateMemory(1, sizeof *copy)
                                                            : calloc(1, sizeof *copy);
    if (!copy) {
        refuse_instantiate(functions, name, "out of memory");
        return NULL;
    }
    *copy = *functions;
    const DaHost host = {copy, functions->logger ? host_log : NULL, functions->allocateMemory, functions->freeMemory,
                         1};
    DaInstance *c = da_instance_create(name, &host, loggingOn != fmi2False);
    if (!c) {
        if (functions->freeMemory) functions->freeMemory(copy); else free(copy);
        return NULL;
    }
    c->fmi_state = INSTANTIATED;
    c->model_exchange = fmuType == fmi2ModelExchange;
    da_log(c, DA_LOG_OK, "fmi2Instantiate: %s for %s", DA_MODEL_GUID, c->model_exchange ? "model exchange"
                                                                                        : "co-simulation");
    return c;
}

void fmi2FreeInstance(fmi2Component component) {
    DaInstance *c = component;
    if (!c) return;
    fmi2CallbackFunctions *copy = c->host.environment;
    const fmi2CallbackFreeMemory release = copy->freeMemory;
    da_instance_free(c);
    if (release) release(copy); else free(copy);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN("fmi2SetDebugLogging", MASK_SetDebugLogging);
    return result(c, da_set_logging(c, "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories, categories));
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;           /* fixed-step RK4: the step is the parameter integrator_step */
    BEGIN("fmi2SetupExperiment", MASK_SetupExperiment);
    return result(c, da_setup_experiment(c, "fmi2SetupExperiment", startTime, stopTimeDefined != fmi2False,
                                         stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    BEGIN("fmi2EnterInitializationMode", MASK_EnterInitializationMode);
    enter(c, INITIALIZATION_MODE);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    BEGIN("fmi2ExitInitializationMode", MASK_ExitInitializationMode);
    if (c->model_exchange) {
        DaLevel status = da_me_initialize(c, "fmi2ExitInitializationMode");
        if (status == DA_LOG_OK) enter(c, EVENT_MODE);
        return result(c, status);
    }
    DaLevel status = da_initialize(c, "fmi2ExitInitializationMode");
    if (status == DA_LOG_OK) enter(c, STEP_COMPLETE);
    return result(c, status);
}

fmi2Status fmi2Terminate(fmi2Component component) {
    BEGIN("fmi2Terminate", MASK_Terminate);
    enter(c, TERMINATED);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    BEGIN("fmi2Reset", MASK_Reset);
    da_instance_reset(c);
    enter(c, INSTANTIATED);
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------- values */

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    BEGIN("fmi2GetReal", MASK_Get);
    return result(c, da_me_get_real(c, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    BEGIN("fmi2SetReal", MASK_Set);
    DaLevel status = da_set_real(c, "fmi2SetReal", vr, nvr, value,
                                 (c->fmi_state & (INSTANTIATED | INITIALIZATION_MODE)) != 0);
    if (status == DA_LOG_OK && c->model_exchange) da_me_inputs_changed(c);
    return result(c, status);
}

static fmi2Status no_variables(fmi2Component component, const char *function, int mask, size_t nvr) {
    BEGIN(function, mask);
    if (nvr == 0) return fmi2OK;
    da_log(c, DA_LOG_ERROR, "%s: this FMU has Real variables only", function);
    return result(c, DA_LOG_ERROR);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetInteger", MASK_Get, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetBoolean", MASK_Get, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetString", MASK_Get, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetInteger", MASK_Set, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetBoolean", MASK_Set, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetString", MASK_Set, nvr);
}

/* ------------------------------------------------------------------------------------------- stepping */

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi2DoStep", MASK_DoStep);
    DaLevel status = da_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
    if (status == DA_LOG_DISCARD) enter(c, STEP_FAILED);
    return result(c, status);
}

/* A call this FMU does not support (its capability flag says so): fmi2Error with the reason. */
static fmi2Status unsupported(fmi2Component component, const char *function, int mask, const char *why) {
    BEGIN(function, mask);
    da_log(c, DA_LOG_ERROR, "%s: %s", function, why);
    return result(c, DA_LOG_ERROR);
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    return unsupported(component, "fmi2CancelStep", MASK_CancelStep, "doStep never runs asynchronously here");
}

/* A status kind this FMU does not provide: fmi2Discard, as the standard says (state unchanged). */
static fmi2Status no_status(DaInstance *c, const char *function, fmi2StatusKind s, const char *provided) {
    da_log(c, DA_LOG_DISCARD, "%s: status kind %d is not provided (%s)", function, (int)s, provided);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value) {
    (void)value;
    BEGIN("fmi2GetStatus", MASK_GetStatus);
    return no_status(c, "fmi2GetStatus", s, "doStep never runs asynchronously: no fmi2DoStepStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", MASK_GetStatus);
    if (s != fmi2LastSuccessfulTime) return no_status(c, "fmi2GetRealStatus", s, "only fmi2LastSuccessfulTime");
    if (!value) {
        da_log(c, DA_LOG_ERROR, "fmi2GetRealStatus: NULL value");
        return result(c, DA_LOG_ERROR);
    }
    *value = c->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    BEGIN("fmi2GetIntegerStatus", MASK_GetStatus);
    return no_status(c, "fmi2GetIntegerStatus", s, "there is no Integer status");
}

/* fmi2Terminated: the run is over (the plant left its workspace, or the stop time is reached). */
fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", MASK_GetStatus);
    if (s != fmi2Terminated) return no_status(c, "fmi2GetBooleanStatus", s, "only fmi2Terminated");
    if (!value) {
        da_log(c, DA_LOG_ERROR, "fmi2GetBooleanStatus: NULL value");
        return result(c, DA_LOG_ERROR);
    }
    *value = (c->terminated || da_at_stop_time(c)) ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    BEGIN("fmi2GetStringStatus", MASK_GetStatus);
    return no_status(c, "fmi2GetStringStatus", s, "doStep never runs asynchronously: no fmi2PendingStatus");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(component, "fmi2SetRealInputDerivatives", MASK_SetRealInputDerivatives,
                       "canInterpolateInputs is false (inputs are held)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(component, "fmi2GetRealOutputDerivatives", MASK_GetRealOutputDerivatives,
                       "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(component, "fmi2GetDirectionalDerivative", MASK_GetDirectionalDerivative,
                       "providesDirectionalDerivative is false");
}

/* ------------------------------------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", MASK_FMUstate);
    if (!FMUstate) {
        da_log(c, DA_LOG_ERROR, "fmi2GetFMUstate: NULL pointer to the state");
        return result(c, DA_LOG_ERROR);
    }
    void *s = *FMUstate ? *FMUstate : da_state_new(c);
    if (!s) return result(c, DA_LOG_ERROR);
    da_state_save(c, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate) {
    BEGIN("fmi2SetFMUstate", MASK_FMUstate);
    const DaLevel status = da_state_restore(c, "fmi2SetFMUstate", FMUstate);
    if (status == DA_LOG_OK) enter(c, c->fmi_state);   /* the saved state's */
    return result(c, status);
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2FreeFMUstate", MASK_FMUstate);
    if (FMUstate && *FMUstate) {
        da_state_free(c, *FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", MASK_FMUstate);
    if (!size || !da_state_valid(c, "fmi2SerializedFMUstateSize", FMUstate, da_state_size())) {
        if (!size) da_log(c, DA_LOG_ERROR, "fmi2SerializedFMUstateSize: NULL size");
        return result(c, DA_LOG_ERROR);
    }
    *size = da_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi2SerializeFMUstate", MASK_FMUstate);
    if (!serializedState || size < da_state_size()) {
        da_log(c, DA_LOG_ERROR, "fmi2SerializeFMUstate: need a buffer of %u bytes", (unsigned)da_state_size());
        return result(c, DA_LOG_ERROR);
    }
    if (!da_state_valid(c, "fmi2SerializeFMUstate", FMUstate, da_state_size())) return result(c, DA_LOG_ERROR);
    memcpy(serializedState, FMUstate, da_state_size());
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN("fmi2DeSerializeFMUstate", MASK_FMUstate);
    if (!FMUstate) {
        da_log(c, DA_LOG_ERROR, "fmi2DeSerializeFMUstate: NULL pointer to the state");
        return result(c, DA_LOG_ERROR);
    }
    if (!da_state_valid(c, "fmi2DeSerializeFMUstate", serializedState, size)) return result(c, DA_LOG_ERROR);
    void *s = *FMUstate ? *FMUstate : da_state_new(c);
    if (!s) return result(c, DA_LOG_ERROR);
    memcpy(s, serializedState, da_state_size());
    *FMUstate = s;
    return fmi2OK;
}
