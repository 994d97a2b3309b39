/* Model exchange on the instance layer, whatever the FMI version: the continuous states x = [z, dz] (the rigid
 * grasp's, 6), their derivatives [dz, ddz] and the outputs at the time, states and inputs the importer set, all
 * from the plant's own functions (da_plant_set, da_plant_outputs: the C a co-simulation step runs). The FMI
 * plumbing (fmi2_model_exchange.c, fmi3_functions.c) keeps its state machine and maps the statuses.
 *
 * A state outside the plant's workspace (an arm cannot reach its hand, a Jacobian past max_condition) or a
 * non-finite state or input is refused with DA_LOG_DISCARD and the reason logged, the last accepted state kept,
 * as a co-simulation step that leaves the workspace is discarded: the importer's integrator may retry with a
 * smaller step, or stop. Nothing allocates.
 */
#ifndef DUALARM_MODEL_EXCHANGE_H
#define DUALARM_MODEL_EXCHANGE_H

#include "plant_instance.h"

enum { DA_ME_STATES = 6 };   /* z[1..3], dz[1..3]: outputs 0-5; their derivatives dz, ddz are outputs 3-8 */

/* da_initialize, and the rigid grasp (the point contact's 12 states are not this interface's 6): DA_LOG_ERROR,
 * logged, otherwise. */
DA_INTERNAL DaLevel da_me_initialize(DaInstance *c, const char *function);

/* The time (s) the next evaluations are at (DA_LOG_ERROR if not finite). */
DA_INTERNAL DaLevel da_me_set_time(DaInstance *c, const char *function, double t);

/* Make x (n = DA_ME_STATES values) the plant's state; DA_LOG_DISCARD (logged, last state kept) if it is not
 * finite or outside the workspace, DA_LOG_ERROR if n is wrong. */
DA_INTERNAL DaLevel da_me_set_states(DaInstance *c, const char *function, const double x[], size_t n);

/* The current states, derivatives (n = DA_ME_STATES) and the outputs (into c->outputs) at the current time,
 * states and inputs: DA_LOG_DISCARD (logged, NaN) if an input or an output is not finite there. */
DA_INTERNAL DaLevel da_me_get_states(DaInstance *c, const char *function, double x[], size_t n);
DA_INTERNAL DaLevel da_me_get_derivatives(DaInstance *c, const char *function, double dx[], size_t n);
DA_INTERNAL DaLevel da_me_outputs(DaInstance *c, const char *function);

/* da_get_real; in a running model exchange instance, outputs at the current time, states and inputs
 * (da_me_outputs) first when an output is asked for. */
DA_INTERNAL DaLevel da_me_get_real(DaInstance *c, const char *function, const unsigned vr[], size_t n,
                                   double value[]);

/* Inputs or states changed: the outputs are evaluated again on the next get. */
DA_INTERNAL void da_me_inputs_changed(DaInstance *c);

#endif
