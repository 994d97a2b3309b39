/* The FMI 2.0 state machine of both interfaces, for fmi2_functions.c (co-simulation and what both share) and
 * fmi2_model_exchange.c: the states, the masks of the standard's table (FMI 2.0.4 sections 3.2.3 and 4.2.4), and
 * the checks every function begins with. */
#ifndef DUALARM_FMI2_STATES_H
#define DUALARM_FMI2_STATES_H

#include "fmi2Functions.h"
#include "plant_instance.h"

typedef enum {
    INSTANTIATED = 1 << 0,
    INITIALIZATION_MODE = 1 << 1,
    STEP_COMPLETE = 1 << 2,
    STEP_IN_PROGRESS = 1 << 3,   /* never entered: doStep is synchronous */
    STEP_FAILED = 1 << 4,
    STEP_CANCELED = 1 << 5,      /* never entered: there is no step in progress to cancel */
    TERMINATED = 1 << 6,
    ERROR_STATE = 1 << 7,
    FATAL = 1 << 8,              /* never entered: no function returns fmi2Fatal */
    EVENT_MODE = 1 << 9,         /* model exchange */
    CONTINUOUS_TIME_MODE = 1 << 10
} MachineState;

/* The standard's table, co-simulation and model exchange columns (EVENT_MODE and CONTINUOUS_TIME_MODE are
 * states of model exchange instances only, STEP_* of co-simulation ones). */
#define ME_RUNNING (EVENT_MODE | CONTINUOUS_TIME_MODE)
#define LIVE (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED |        \
              ERROR_STATE | ME_RUNNING)
#define MASK_SetDebugLogging (LIVE | STEP_IN_PROGRESS)
#define MASK_SetupExperiment INSTANTIATED
#define MASK_EnterInitializationMode INSTANTIATED
#define MASK_ExitInitializationMode INITIALIZATION_MODE
#define MASK_Terminate (STEP_COMPLETE | STEP_FAILED | ME_RUNNING)
#define MASK_Reset LIVE
#define MASK_Get (INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR_STATE |       \
                  ME_RUNNING)
#define MASK_Set (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | ME_RUNNING)
#define MASK_FMUstate LIVE
#define MASK_GetDirectionalDerivative MASK_Get
#define MASK_SetRealInputDerivatives (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE)
#define MASK_GetRealOutputDerivatives (STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR_STATE)
#define MASK_DoStep STEP_COMPLETE
#define MASK_CancelStep STEP_IN_PROGRESS
#define MASK_GetStatus (STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED)
/* model exchange only */
#define MASK_EnterEventMode CONTINUOUS_TIME_MODE
#define MASK_NewDiscreteStates EVENT_MODE
#define MASK_EnterContinuousTimeMode EVENT_MODE
#define MASK_CompletedIntegratorStep CONTINUOUS_TIME_MODE
#define MASK_SetTime ME_RUNNING
#define MASK_SetContinuousStates CONTINUOUS_TIME_MODE
#define MASK_Evaluate (INITIALIZATION_MODE | ME_RUNNING | TERMINATED | ERROR_STATE)

static inline const char *state_name(int s) {
    switch (s) {
    case INSTANTIATED: return "instantiated";
    case INITIALIZATION_MODE: return "initializationMode";
    case STEP_COMPLETE: return "stepComplete";
    case STEP_IN_PROGRESS: return "stepInProgress";
    case STEP_FAILED: return "stepFailed (fmi2SetFMUstate to go on)";
    case STEP_CANCELED: return "stepCanceled";
    case TERMINATED: return "terminated";
    case ERROR_STATE: return "error (fmi2SetFMUstate, fmi2Reset or fmi2FreeInstance)";
    case EVENT_MODE: return "eventMode";
    case CONTINUOUS_TIME_MODE: return "continuousTimeMode";
    default: return "fatal";
    }
}

/* A new state; refusals are logged again (in the error state only the first is: a host that ignores statuses
 * and calls on gets one line, not one per call). */
static inline void enter(DaInstance *c, int state) {
    c->fmi_state = state;
    c->fmi_quiet = 0;
}

/* The status to return; an fmi2Error puts the instance in the error state. */
static inline fmi2Status result(DaInstance *c, DaLevel status) {
    if (status == DA_LOG_ERROR && c->fmi_state != ERROR_STATE) enter(c, ERROR_STATE);
    return (fmi2Status)status;
}

/* 1 if the instance is in a state of mask, else the error logged (and the error state). */
static inline int allowed(DaInstance *c, const char *function, int mask) {
    if (c->fmi_state & mask) return 1;
    if (!c->fmi_quiet)
        da_log(c, DA_LOG_ERROR, "%s must not be called in state %s%s", function, state_name(c->fmi_state),
               c->fmi_state == ERROR_STATE ? "; further refused calls are not logged" : "");
    if (c->fmi_state == STEP_FAILED && c->terminated) da_outputs_undefined(c);   /* a host going on past the end */
    if (c->fmi_state == ERROR_STATE) c->fmi_quiet = 1;
    result(c, DA_LOG_ERROR);
    return 0;
}

/* Every call is logged under logCalls (when that category is on), then checked against the table. */
#define BEGIN(function, mask)                                                                                         \
    DaInstance *c = component;                                                                                        \
    if (!c) return fmi2Error;                                                                                         \
    da_log(c, DA_LOG_OK, "%s", function);                                                                             \
    if (!allowed(c, function, mask)) return fmi2Error

#endif
