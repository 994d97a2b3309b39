/* Model exchange on the instance layer (see model_exchange.h). */
#include "model_exchange.h"

#include <math.h>
#include <stdio.h>

#include "config.h"

static const char *error_name(DaStatus status) {
    return status == DA_UNREACHABLE ? "UnreachablePoseError"
         : status == DA_SINGULAR ? "SingularPoseError"
         : status == DA_NONFINITE ? "NonFiniteError" : "ValueError";
}

DaLevel da_me_initialize(DaInstance *c, const char *function) {
    DaLevel status = da_initialize(c, function);
    if (status == DA_LOG_OK && c->plant.chain.grasp != DA_GRASP_RIGID) {
        snprintf(c->failure, sizeof c->failure, "initialization failed: model exchange has the rigid grasp's %d "
                 "states [z, dz]; the point contact (grasp = 1) has 12: use co-simulation", DA_ME_STATES);
        c->initialized = c->outputs_current = 0;
        da_log(c, DA_LOG_ERROR, "%s: %s", function, c->failure);
        return DA_LOG_ERROR;
    }
    return status;
}

DaLevel da_me_set_time(DaInstance *c, const char *function, double t) {
    if (!isfinite(t)) {
        da_log(c, DA_LOG_ERROR, "%s: the time must be finite, got %g", function, t);
        return DA_LOG_ERROR;
    }
    c->plant.t = t;   /* the plant is autonomous: the time changes nothing but the time reported */
    return DA_LOG_OK;
}

static int count(DaInstance *c, const char *function, const void *values, size_t n) {
    if (values && n == DA_ME_STATES) return 1;
    da_log(c, DA_LOG_ERROR, "%s: expected %d continuous states, got %u%s", function, DA_ME_STATES, (unsigned)n,
           values ? "" : " and NULL");
    return 0;
}

DaLevel da_me_set_states(DaInstance *c, const char *function, const double x[], size_t n) {
    if (!count(c, function, x, n)) return DA_LOG_ERROR;
    DaStatus status = DA_OK;
    for (int i = 0; i < DA_ME_STATES && status == DA_OK; i++)
        if (!isfinite(x[i])) {
            snprintf(c->message, sizeof c->message, "state %s = %g is not finite", da_variable_names[DA_VR_OUTPUTS + i],
                     x[i]);
            status = DA_NONFINITE;
        }
    if (status == DA_OK)   /* da_plant_set evaluates the chain at x and keeps the last state if it is refused */
        status = da_plant_set(&c->plant, c->plant.t, x, c->inputs, c->inputs + 6, c->message, sizeof c->message);
    if (status != DA_OK) {
        da_log(c, DA_LOG_DISCARD, "%s at t = %.9g s: the states leave the plant's workspace, refused (the last "
               "accepted state kept): %s: %s", function, c->plant.t, error_name(status), c->message);
        return DA_LOG_DISCARD;
    }
    c->outputs_current = 0;
    return DA_LOG_OK;
}

void da_me_inputs_changed(DaInstance *c) {
    if (c->initialized) c->outputs_current = 0;
}

DaLevel da_me_outputs(DaInstance *c, const char *function) {
    if (c->outputs_current || !c->initialized) return DA_LOG_OK;   /* before initialization: the layer's own */
    double t, x[DA_MAX_STATES], tau[6], tau_d[6], out[DA_N_OUTPUTS];
    da_plant_state(&c->plant, &t, x, tau, tau_d);
    DaStatus status = DA_OK;
    for (int i = 0; i < DA_N_INPUTS && status == DA_OK; i++)
        if (!isfinite(c->inputs[i])) {
            snprintf(c->message, sizeof c->message, "input %s = %g is not finite", da_variable_names[i], c->inputs[i]);
            status = DA_NONFINITE;
        }
    if (status == DA_OK)   /* the inputs held at the current state: ddz, F and Fz follow them */
        status = da_plant_set(&c->plant, t, x, c->inputs, c->inputs + 6, c->message, sizeof c->message);
    if (status == DA_OK) status = da_plant_outputs(&c->plant, out, c->message, sizeof c->message);
    for (int i = 0; i < DA_N_OUTPUTS && status == DA_OK; i++)
        if (!isfinite(out[i])) {
            snprintf(c->message, sizeof c->message, "output %s = %g is not finite (the plant's numbers overflow)",
                     da_variable_names[DA_VR_OUTPUTS + i], out[i]);
            status = DA_NONFINITE;
        }
    if (status != DA_OK) {
        for (int i = 0; i < DA_N_OUTPUTS; i++) c->outputs[i] = NAN;
        da_log(c, DA_LOG_DISCARD, "%s at t = %.9g s: no outputs or derivatives here: %s: %s", function, t,
               error_name(status), c->message);
        return DA_LOG_DISCARD;
    }
    for (int i = 0; i < DA_N_OUTPUTS; i++) c->outputs[i] = out[i];
    c->outputs_current = 1;
    return DA_LOG_OK;
}

/* Outputs first .. first + 5: before initialization from the parameters and inputs (the layer's), after it at
 * the current time, states and inputs. */
static DaLevel six_outputs(DaInstance *c, const char *function, int first, double out[DA_ME_STATES]) {
    if (!c->initialized) {
        unsigned vr[DA_ME_STATES];
        for (int i = 0; i < DA_ME_STATES; i++) vr[i] = (unsigned)(DA_VR_OUTPUTS + first + i);
        return da_get_real(c, function, vr, DA_ME_STATES, out);
    }
    DaLevel status = da_me_outputs(c, function);
    for (int i = 0; i < DA_ME_STATES; i++) out[i] = status == DA_LOG_OK ? c->outputs[first + i] : NAN;
    return status;
}

DaLevel da_me_get_states(DaInstance *c, const char *function, double x[], size_t n) {
    if (!count(c, function, x, n)) return DA_LOG_ERROR;
    return six_outputs(c, function, 0, x);   /* z, dz */
}

DaLevel da_me_get_derivatives(DaInstance *c, const char *function, double dx[], size_t n) {
    if (!count(c, function, dx, n)) return DA_LOG_ERROR;
    return six_outputs(c, function, 3, dx);   /* dz, ddz */
}

DaLevel da_me_get_real(DaInstance *c, const char *function, const unsigned vr[], size_t n, double value[]) {
    DaLevel status = DA_LOG_OK;
    if (c->model_exchange && vr)
        for (size_t i = 0; i < n && status == DA_LOG_OK; i++)
            if (vr[i] >= DA_VR_OUTPUTS && vr[i] < DA_VR_PARAMETERS) status = da_me_outputs(c, function);
    DaLevel got = da_get_real(c, function, vr, n, value);
    return got > status ? got : status;
}
