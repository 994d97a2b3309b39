/* The FMI 3.0 interface of the DualArmPlant FMU, co-simulation and model exchange: the standard's state machine
 * and the mapping of its calls to the version-neutral layers (plant_instance.c: values, checks, plant, step, saved
 * states, logging; model_exchange.c: states, derivatives); the equations are in dualarm_model.c.
 *
 * Value references (config.h): each FMI 3.0 variable's is its first element's in the flat table FMI 2.0 uses, an
 * array (tau, q, link_lengths, ...) holding da_fmi3_sizes[vr] elements; DA_VR_TIME is the independent variable.
 *
 * States (FMI 3.0 section 2.3, Figure 4's modes; the masks below): instantiated, initialization mode, then step
 * mode (co-simulation, no event mode) or event mode and continuous-time mode (model exchange), terminated. An
 * fmi3Error leaves the instance in the error state, where only fmi3SetFMUState (back to a state saved before),
 * fmi3Reset, fmi3FreeInstance and the calls for debugging (values, FMU states, logging) are allowed.
 * Co-simulation: fixed-step RK4 between communication points, as in FMI 2.0. A step that leaves the workspace
 * returns fmi3Discard with terminateSimulation (the run is over: fmi3DoStep is refused after it); a non-finite
 * input fmi3Discard with the state kept. Model exchange: states outside the workspace are refused with
 * fmi3Discard (model_exchange.h). No event indicators, clocks or scheduled execution.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model_exchange.h"
#include "plant_instance.h"
#include "config.h"

typedef char check_layout[(DA_VR_TIME == DA_N_VARIABLES) ? 1 : -1];

typedef enum {
    INSTANTIATED = 1 << 0,
    INITIALIZATION_MODE = 1 << 1,
    EVENT_MODE = 1 << 2,             /* model exchange */
    CONTINUOUS_TIME_MODE = 1 << 3,   /* model exchange */
    STEP_MODE = 1 << 4,              /* co-simulation */
    TERMINATED = 1 << 5,
    ERROR_STATE = 1 << 6
} MachineState;

#define RUNNING (EVENT_MODE | CONTINUOUS_TIME_MODE | STEP_MODE)
#define LIVE (INSTANTIATED | INITIALIZATION_MODE | RUNNING | TERMINATED)
#define ANY_STATE (LIVE | ERROR_STATE)
#define MASK_Get (LIVE | ERROR_STATE)
#define MASK_Set (INSTANTIATED | INITIALIZATION_MODE | RUNNING)
#define MASK_Evaluate (INITIALIZATION_MODE | EVENT_MODE | CONTINUOUS_TIME_MODE | TERMINATED | ERROR_STATE)
/* the largest number of values one get or set call takes (every variable's elements twice over) */
enum { MAX_VALUES = 2 * DA_N_VARIABLES };

static const char *state_name(int s) {
    switch (s) {
    case INSTANTIATED: return "instantiated";
    case INITIALIZATION_MODE: return "initialization mode";
    case EVENT_MODE: return "event mode";
    case CONTINUOUS_TIME_MODE: return "continuous-time mode";
    case STEP_MODE: return "step mode";
    case TERMINATED: return "terminated";
    default: return "error (fmi3SetFMUState, fmi3Reset or fmi3FreeInstance)";
    }
}

/* The status to return; an fmi3Error puts the instance in the error state. */
static fmi3Status result(DaInstance *c, DaLevel status) {
    if (status == DA_LOG_ERROR) c->fmi_state = ERROR_STATE;
    return (fmi3Status)status;
}

static int allowed(DaInstance *c, const char *function, int mask) {
    if (c->fmi_state & mask) return 1;
    da_log(c, DA_LOG_ERROR, "%s must not be called in state %s", function, state_name(c->fmi_state));
    result(c, DA_LOG_ERROR);
    return 0;
}

#define BEGIN(function, mask)                                                                                         \
    DaInstance *c = instance;                                                                                         \
    if (!c) return fmi3Error;                                                                                         \
    if (!allowed(c, function, mask)) return fmi3Error

/* ------------------------------------------------------------------------------------------- life cycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

/* The importer's logger and its environment (the instance's host.environment). */
typedef struct {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
} Logger;

static void host_log(void *environment, const char *name, DaLevel status, const char *category, const char *message) {
    const Logger *logger = environment;
    (void)name;   /* FMI 3.0's logger knows its instance by the environment */
    logger->log(logger->environment, (fmi3Status)status, category, message);
}

static DaInstance *instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn,
                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback log, int model_exchange) {
    const char *name = instanceName ? instanceName : "DualArmPlant";
    if (!token || strcmp(token, DA_MODEL_GUID) != 0) {
        if (log) log(environment, fmi3Error, "logStatusError", "instantiate: the instantiation token does not match "
                     "this FMU's " DA_MODEL_GUID);
        return NULL;
    }
    Logger *logger = calloc(1, sizeof *logger);
    if (!logger) {
        if (log) log(environment, fmi3Error, "logStatusError", "instantiate: out of memory");
        return NULL;
    }
    logger->log = log;
    logger->environment = environment;
    const DaHost host = {logger, log ? host_log : NULL, NULL, NULL, 0};   /* messages are plain text in FMI 3.0 */
    DaInstance *c = da_instance_create(name, &host, loggingOn);
    if (!c) {
        free(logger);
        return NULL;
    }
    c->fmi_state = INSTANTIATED;
    c->model_exchange = model_exchange;
    da_log(c, DA_LOG_OK, "instantiated %s for %s", DA_MODEL_GUID, model_exchange ? "model exchange" : "co-simulation");
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;   /* the FMU reads no resources */
    (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed;   /* steps never return early */
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: hasEventMode is false (the plant has no events)");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU offers model exchange and co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    DaInstance *c = instance;
    if (!c) return;
    Logger *logger = c->host.environment;
    da_instance_free(c);
    free(logger);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN("fmi3SetDebugLogging", ANY_STATE);
    return result(c, da_set_logging(c, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance;   /* fixed-step RK4 (co-simulation); the importer's (model exchange) */
    BEGIN("fmi3EnterInitializationMode", INSTANTIATED);
    DaLevel status = da_setup_experiment(c, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime);
    if (status == DA_LOG_OK) c->fmi_state = INITIALIZATION_MODE;
    return result(c, status);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN("fmi3ExitInitializationMode", INITIALIZATION_MODE);
    DaLevel status = c->model_exchange ? da_me_initialize(c, "fmi3ExitInitializationMode")
                                       : da_initialize(c, "fmi3ExitInitializationMode");
    if (status == DA_LOG_OK) c->fmi_state = c->model_exchange ? EVENT_MODE : STEP_MODE;
    return result(c, status);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN("fmi3EnterEventMode", c->model_exchange ? CONTINUOUS_TIME_MODE : 0);
    c->fmi_state = EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN("fmi3Terminate", RUNNING);
    c->fmi_state = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN("fmi3Reset", ANY_STATE);
    da_instance_reset(c);
    c->fmi_state = INSTANTIATED;
    return fmi3OK;
}

/* ------------------------------------------------------------------------------------------- values */

/* Elements of the variable with value reference vr (1 for time), 0 if no variable has it. */
static size_t elements(fmi3ValueReference vr) {
    if (vr == DA_VR_TIME) return 1;
    return vr < (fmi3ValueReference)DA_N_VARIABLES ? da_fmi3_sizes[vr] : 0;
}

/* 1 if every value reference names a variable and their elements are nValues (at most MAX_VALUES), else 0 with
 * the reason logged. */
static int check_values(DaInstance *c, const char *function, const fmi3ValueReference vr[], size_t nvr,
                        const void *values, size_t nValues) {
    if (nvr > 0 && (!vr || !values)) {
        da_log(c, DA_LOG_ERROR, "%s: NULL value references or values", function);
        return 0;
    }
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (!elements(vr[i])) {
            da_log(c, DA_LOG_ERROR, "%s: no variable has value reference %u (an array's is its first element's)",
                   function, (unsigned)vr[i]);
            return 0;
        }
        n += elements(vr[i]);
        if (n > MAX_VALUES) {
            da_log(c, DA_LOG_ERROR, "%s: more than %d values in one call", function, MAX_VALUES);
            return 0;
        }
    }
    if (n != nValues) {
        da_log(c, DA_LOG_ERROR, "%s: the value references hold %u values, nValues is %u", function, (unsigned)n,
               (unsigned)nValues);
        return 0;
    }
    return 1;
}

/* The flat value references (FMI 2.0's) of the variables' elements, in order. */
static size_t flatten(const fmi3ValueReference vr[], size_t nvr, unsigned out[MAX_VALUES]) {
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++)
        for (size_t j = 0; j < elements(vr[i]); j++) out[k++] = (unsigned)(vr[i] + j);
    return k;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    BEGIN("fmi3GetFloat64", MASK_Get);
    if (!check_values(c, "fmi3GetFloat64", vr, nvr, values, nValues)) return result(c, DA_LOG_ERROR);
    unsigned flat[MAX_VALUES];
    const size_t n = flatten(vr, nvr, flat);
    DaLevel status = DA_LOG_OK;
    for (size_t k = 0; k < n; k++) {   /* time apart (not in the flat table); the rest a run at a time */
        size_t run = 0;
        while (k + run < n && flat[k + run] != DA_VR_TIME) run++;
        if (run > 0) {
            DaLevel got = da_me_get_real(c, "fmi3GetFloat64", flat + k, run, values + k);
            status = got > status ? got : status;
            k += run - 1;
        } else {
            values[k] = c->initialized ? c->plant.t : c->start_time;
        }
    }
    return result(c, status);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    BEGIN("fmi3SetFloat64", MASK_Set);
    if (!check_values(c, "fmi3SetFloat64", vr, nvr, values, nValues)) return result(c, DA_LOG_ERROR);
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] == DA_VR_TIME) {
            da_log(c, DA_LOG_ERROR, "fmi3SetFloat64: time is the independent variable and cannot be set (model "
                   "exchange: fmi3SetTime); nothing set");
            return result(c, DA_LOG_ERROR);
        }
    unsigned flat[MAX_VALUES];
    const size_t n = flatten(vr, nvr, flat);
    DaLevel status = da_set_real(c, "fmi3SetFloat64", flat, n, values,
                                 (c->fmi_state & (INSTANTIATED | INITIALIZATION_MODE)) != 0);
    if (status == DA_LOG_OK && c->model_exchange) da_me_inputs_changed(c);
    return result(c, status);
}

/* A variable type this FMU has none of: fmi3OK for no value references, else fmi3Error. */
static fmi3Status no_variables(fmi3Instance instance, const char *function, size_t nvr) {
    BEGIN(function, MASK_Get);
    if (nvr == 0) return fmi3OK;
    da_log(c, DA_LOG_ERROR, "%s: this FMU has Float64 variables only", function);
    return result(c, DA_LOG_ERROR);
}

#define NO_VARIABLES(TYPE, VALUE)                                                                                     \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, VALUE values[],      \
                             size_t nValues) {                                                                        \
        (void)vr; (void)values; (void)nValues;                                                                        \
        return no_variables(instance, "fmi3Get" #TYPE, nvr);                                                          \
    }                                                                                                                 \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const VALUE values[], \
                             size_t nValues) {                                                                        \
        (void)vr; (void)values; (void)nValues;                                                                        \
        return no_variables(instance, "fmi3Set" #TYPE, nvr);                                                          \
    }

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(Int32, fmi3Int32)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(Boolean, fmi3Boolean)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, "fmi3GetBinary", nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, "fmi3SetBinary", nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return no_variables(instance, "fmi3GetClock", nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return no_variables(instance, "fmi3SetClock", nvr);
}

/* ------------------------------------------------------------------------------------------- unsupported */

/* A call this FMU does not support (its capability flags say so): fmi3Error with the reason. */
static fmi3Status unsupported(fmi3Instance instance, const char *function, const char *why) {
    BEGIN(function, ANY_STATE);
    da_log(c, DA_LOG_ERROR, "%s: %s", function, why);
    return result(c, DA_LOG_ERROR);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies",
                       "providesPerElementDependencies is false (the model description has the dependencies)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies",
                       "providesPerElementDependencies is false (the model description has the dependencies)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

#define NO_CLOCKS "the FMU has no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates is false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition", "the FMU offers no scheduled execution");
}

/* ------------------------------------------------------------------------------------------- model exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    BEGIN("fmi3UpdateDiscreteStates", EVENT_MODE);
    /* no discrete states, no time events */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN("fmi3EnterContinuousTimeMode", EVENT_MODE);
    c->fmi_state = CONTINUOUS_TIME_MODE;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi3CompletedIntegratorStep", CONTINUOUS_TIME_MODE);
    if (!enterEventMode || !terminateSimulation) {
        da_log(c, DA_LOG_ERROR, "fmi3CompletedIntegratorStep: NULL enterEventMode or terminateSimulation");
        return result(c, DA_LOG_ERROR);
    }
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN("fmi3SetTime", EVENT_MODE | CONTINUOUS_TIME_MODE);
    return result(c, da_me_set_time(c, "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    BEGIN("fmi3SetContinuousStates", CONTINUOUS_TIME_MODE);
    return result(c, da_me_set_states(c, "fmi3SetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    BEGIN("fmi3GetContinuousStateDerivatives", MASK_Evaluate);
    return result(c, da_me_get_derivatives(c, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    BEGIN("fmi3GetContinuousStates", MASK_Evaluate);
    return result(c, da_me_get_states(c, "fmi3GetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    BEGIN("fmi3GetNominalsOfContinuousStates", MASK_Evaluate);
    if (!nominals || nContinuousStates != DA_ME_STATES) {
        da_log(c, DA_LOG_ERROR, "fmi3GetNominalsOfContinuousStates: expected %d states, got %u", DA_ME_STATES,
               (unsigned)nContinuousStates);
        return result(c, DA_LOG_ERROR);
    }
    for (size_t i = 0; i < nContinuousStates; i++) nominals[i] = 1.0;   /* m, rad and their rates: of order 1 */
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    BEGIN("fmi3GetEventIndicators", MASK_Evaluate);
    if (nEventIndicators == 0) return fmi3OK;
    da_log(c, DA_LOG_ERROR, "fmi3GetEventIndicators: the FMU has no event indicators, asked for %u",
           (unsigned)nEventIndicators);
    return result(c, DA_LOG_ERROR);
}

/* The number of continuous states (6) or event indicators (0). */
static fmi3Status count(fmi3Instance instance, const char *function, size_t *n, size_t value) {
    BEGIN(function, ANY_STATE);
    if (!n) {
        da_log(c, DA_LOG_ERROR, "%s: NULL pointer", function);
        return result(c, DA_LOG_ERROR);
    }
    *n = value;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    return count(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators, 0);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    return count(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates, DA_ME_STATES);
}

/* ------------------------------------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterStepMode",
                       "hasEventMode is false: fmi3ExitInitializationMode enters step mode");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi3DoStep", STEP_MODE);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        da_log(c, DA_LOG_ERROR, "fmi3DoStep: NULL eventHandlingNeeded, terminateSimulation, earlyReturn or "
               "lastSuccessfulTime");
        return result(c, DA_LOG_ERROR);
    }
    *eventHandlingNeeded = *earlyReturn = fmi3False;
    if (c->terminated) {
        da_log(c, DA_LOG_ERROR, "fmi3DoStep: the simulation ended at t = %.9g s (%s); fmi3Terminate, or restore a "
               "saved FMU state", c->plant.t, c->failure);
        return result(c, DA_LOG_ERROR);
    }
    DaLevel status = da_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *terminateSimulation = c->terminated ? fmi3True : fmi3False;   /* the plant left its workspace: the run is over */
    *lastSuccessfulTime = c->last_successful_time;
    return result(c, status);
}

/* ------------------------------------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3GetFMUState", ANY_STATE);
    if (!FMUState) {
        da_log(c, DA_LOG_ERROR, "fmi3GetFMUState: NULL pointer to the state");
        return result(c, DA_LOG_ERROR);
    }
    void *s = *FMUState ? *FMUState : da_state_new(c);
    if (!s) return result(c, DA_LOG_ERROR);
    da_state_save(c, s);
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN("fmi3SetFMUState", ANY_STATE);
    return result(c, da_state_restore(c, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3FreeFMUState", ANY_STATE);
    if (FMUState && *FMUState) {
        da_state_free(c, *FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN("fmi3SerializedFMUStateSize", ANY_STATE);
    if (!size || !da_state_valid(c, "fmi3SerializedFMUStateSize", FMUState, da_state_size())) {
        if (!size) da_log(c, DA_LOG_ERROR, "fmi3SerializedFMUStateSize: NULL size");
        return result(c, DA_LOG_ERROR);
    }
    *size = da_state_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi3SerializeFMUState", ANY_STATE);
    if (!serializedState || size < da_state_size()) {
        da_log(c, DA_LOG_ERROR, "fmi3SerializeFMUState: need a buffer of %u bytes", (unsigned)da_state_size());
        return result(c, DA_LOG_ERROR);
    }
    if (!da_state_valid(c, "fmi3SerializeFMUState", FMUState, da_state_size())) return result(c, DA_LOG_ERROR);
    memcpy(serializedState, FMUState, da_state_size());
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN("fmi3DeserializeFMUState", ANY_STATE);
    if (!FMUState) {
        da_log(c, DA_LOG_ERROR, "fmi3DeserializeFMUState: NULL pointer to the state");
        return result(c, DA_LOG_ERROR);
    }
    if (!da_state_valid(c, "fmi3DeserializeFMUState", serializedState, size)) return result(c, DA_LOG_ERROR);
    void *s = *FMUState ? *FMUState : da_state_new(c);
    if (!s) return result(c, DA_LOG_ERROR);
    memcpy(s, serializedState, da_state_size());
    *FMUState = s;
    return fmi3OK;
}
