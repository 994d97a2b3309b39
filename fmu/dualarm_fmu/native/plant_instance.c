/* One instance of the DualArmPlant FMU, whatever the FMI version (see plant_instance.h). */
#include "plant_instance.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "config.h"

typedef char check_layout[(DA_VR_OUTPUTS == DA_N_INPUTS && DA_VR_PARAMETERS == DA_VR_OUTPUTS + DA_N_OUTPUTS &&
                           DA_N_VARIABLES == DA_VR_PARAMETERS + DA_N_PARAMETERS) ? 1 : -1];

const char *const da_log_category_names[DA_N_LOG_CATEGORIES] = {"logCalls", "logStatusWarning", "logStatusDiscard",
                                                                "logStatusError", "logStatusFatal"};

/* ------------------------------------------------------------------------------------------- memory, logging */

static void *acquire(const DaHost *host, size_t size) {
    return host->allocate ? host->allocate(1, size) : calloc(1, size);
}

static void release(const DaHost *host, void *p) {
    if (host->release) host->release(p); else free(p);
}

static void vlog(const DaHost *host, const char *name, const int enabled[DA_N_LOG_CATEGORIES], DaLevel status,
                 const char *format, va_list args) {
    const int category = (unsigned)status < DA_N_LOG_CATEGORIES ? (int)status : DA_LOG_ERROR;
    if (!host->log || !enabled[category]) return;
    char text[4 * DA_MESSAGE_SIZE], escaped[8 * DA_MESSAGE_SIZE];
    vsnprintf(text, sizeof text, format, args);
    const char *message = text;
    if (host->escape_percent) {   /* an FMI 2.0 logger's message is a printf format */
        size_t j = 0;
        for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
            if (text[i] == '%') escaped[j++] = '%';
            escaped[j++] = text[i];
        }
        escaped[j] = '\0';
        message = escaped;
    }
    host->log(host->environment, name, status, da_log_category_names[category], message);
}

void da_log(const DaInstance *c, DaLevel status, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(&c->host, c->name, c->log_enabled, status, format, args);
    va_end(args);
}

/* A message before the instance exists (out of memory): errors always go out. */
static void log_host(const DaHost *host, const char *name, const char *format, ...) {
    static const int errors_only[DA_N_LOG_CATEGORIES] = {0, 1, 1, 1, 1};
    va_list args;
    va_start(args, format);
    vlog(host, name, errors_only, DA_LOG_ERROR, format, args);
    va_end(args);
}

DaLevel da_set_logging(DaInstance *c, const char *function, int on, size_t n, const char *const categories[]) {
    if (n > 0 && !categories) {
        da_log(c, DA_LOG_ERROR, "%s: %u categories but no array of names", function, (unsigned)n);
        return DA_LOG_ERROR;
    }
    int which[DA_N_LOG_CATEGORIES] = {0};
    for (size_t i = 0; i < n; i++) {
        int found = -1;
        for (int k = 0; k < DA_N_LOG_CATEGORIES; k++)
            if (categories[i] && strcmp(categories[i], da_log_category_names[k]) == 0) found = k;
        if (found < 0) {
            da_log(c, DA_LOG_ERROR, "%s: unknown log category %s (known: logCalls, logStatusWarning, "
                   "logStatusDiscard, logStatusError, logStatusFatal); nothing changed", function,
                   categories[i] ? categories[i] : "(null)");
            return DA_LOG_ERROR;
        }
        which[found] = 1;
    }
    for (int k = 0; k < DA_N_LOG_CATEGORIES; k++)
        if (n == 0 || which[k]) c->log_enabled[k] = on != 0;
    return DA_LOG_OK;
}

/* Shortest text that reads back as v (Python's repr of a float, near enough for messages). */
static const char *repr(double v, char buf[32]) {
    for (int precision = 1; precision <= 17; precision++) {
        snprintf(buf, 32, "%.*g", precision, v);
        if (!isfinite(v) || strtod(buf, NULL) == v) break;
    }
    if (isfinite(v) && strspn(buf, "-0123456789") == strlen(buf)) strcat(buf, ".0");
    return buf;
}

static const char *error_name(DaStatus status) {
    switch (status) {
    case DA_UNREACHABLE: return "UnreachablePoseError";
    case DA_SINGULAR: return "SingularPoseError";
    case DA_NONFINITE: return "NonFiniteError";
    default: return "ValueError";
    }
}

/* ------------------------------------------------------------------------------------------- life cycle */

static void nan_outputs(DaInstance *c) {
    for (int i = 0; i < DA_N_OUTPUTS; i++) c->outputs[i] = NAN;
}

void da_instance_reset(DaInstance *c) {
    memcpy(c->parameters, da_parameter_defaults, sizeof c->parameters);
    memcpy(c->inputs, da_input_starts, sizeof c->inputs);
    nan_outputs(c);
    c->outputs_current = c->initialized = c->terminated = 0;
    c->start_time = c->stop_time = c->last_successful_time = 0.0;
    c->stop_time_defined = 0;
    c->failure[0] = '\0';
}

DaInstance *da_instance_create(const char *name, const DaHost *host, int logging_on) {
    if (!name) name = "DualArmPlant";
    DaInstance *c = acquire(host, sizeof(DaInstance));
    size_t length = strlen(name) + 1;
    char *copy = c ? acquire(host, length) : NULL;
    if (!c || !copy) {
        log_host(host, name, "out of memory for an instance of %s", "DualArmPlant");
        if (c) release(host, c);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    memcpy(copy, name, length);
    c->host = *host;
    c->name = copy;
    for (int k = 0; k < DA_N_LOG_CATEGORIES; k++) c->log_enabled[k] = k != 0 || logging_on;
    da_instance_reset(c);
    return c;
}

void da_instance_free(DaInstance *c) {
    if (!c) return;
    const DaHost host = c->host;
    release(&host, c->name);
    release(&host, c);
}

DaLevel da_setup_experiment(DaInstance *c, const char *function, double start, int stop_defined, double stop) {
    if (!isfinite(start) || (stop_defined && !(stop >= start && isfinite(stop)))) {
        char a[32], b[32];
        da_log(c, DA_LOG_ERROR, "%s: need a finite start time and a finite stop time >= it, got %s and %s",
               function, repr(start, a), stop_defined ? repr(stop, b) : "none");
        return DA_LOG_ERROR;
    }
    c->start_time = start;
    c->stop_time_defined = stop_defined != 0;
    c->stop_time = stop_defined ? stop : 0.0;
    c->outputs_current = 0;
    return DA_LOG_OK;
}

/* ------------------------------------------------------------------------------------------- plant */

/* The parameters as the model takes them; on a bad one 0 and c->message names every bad parameter. The codes
 * (elbows, grasp, point_contact_E, point_contact_Y2) accept their declared range [min, max]: a value is read as
 * the nearer code, the upper on a tie (a Real parameter cannot declare a set of values). */
static int model_parameters(DaInstance *c, const double p[DA_N_PARAMETERS], double out[DA_N_PARAMETERS]) {
    memcpy(out, p, sizeof(double) * DA_N_PARAMETERS);
    for (int i = 0; i < DA_N_PARAMETERS; i++) {
        const double v = p[i];
        if (!(v >= da_parameter_min[i] && v <= da_parameter_max[i])) continue;   /* refused below */
        if ((i >= DA_P_ELBOWS && i < DA_P_GRASP_POINTS) || i == DA_P_POINT_CONTACT_E) out[i] = v < 0.0 ? -1.0 : 1.0;
        else if (i == DA_P_GRASP || i == DA_P_POINT_CONTACT_Y2) out[i] = v < 0.5 ? 0.0 : 1.0;
    }
    size_t used = (size_t)snprintf(c->message, sizeof c->message, "bad plant parameters: ");
    const size_t prefix = used;
    for (int i = 0; i < DA_N_PARAMETERS; i++) {
        const char *expected = da_parameter_rule(i, out[i]);
        char buf[32], low[32], high[32];
        if (!expected && !(p[i] >= da_parameter_min[i] && p[i] <= da_parameter_max[i])) expected = "in range";
        if (expected && used < sizeof c->message)
            used += (size_t)snprintf(c->message + used, sizeof c->message - used,
                                     "%s%s: expected %s (declared min %s, max %s), got %s", used > prefix ? "; " : "",
                                     da_variable_names[DA_VR_PARAMETERS + i], expected,
                                     repr(da_parameter_min[i], low), repr(da_parameter_max[i], high), repr(p[i], buf));
    }
    return used == prefix;
}

/* 0 if an output is not finite (c->message names the first). */
static int finite_outputs(DaInstance *c, const double out[DA_N_OUTPUTS]) {
    for (int i = 0; i < DA_N_OUTPUTS; i++) {
        if (!isfinite(out[i])) {
            char buf[32];
            snprintf(c->message, sizeof c->message, "output %s = %s is not finite (the plant's numbers overflow)",
                     da_variable_names[DA_VR_OUTPUTS + i], repr(out[i], buf));
            return 0;
        }
    }
    return 1;
}

/* The plant at the start time with the inputs held, and its outputs; on failure c->message says why. */
static DaStatus build_plant(DaInstance *c, DaPlant *plant, double outputs[DA_N_OUTPUTS]) {
    double p[DA_N_PARAMETERS];
    if (!model_parameters(c, c->parameters, p)) return DA_BAD_ARGUMENT;
    DaStatus status = da_plant_init(plant, p, c->message, sizeof c->message);
    if (status == DA_OK) {
        double t, x[DA_MAX_STATES], tau[6], tau_d[6];
        da_plant_state(plant, &t, x, tau, tau_d);
        status = da_plant_set(plant, c->start_time, x, c->inputs, c->inputs + 6, c->message, sizeof c->message);
    }
    if (status == DA_OK) status = da_plant_outputs(plant, outputs, c->message, sizeof c->message);
    if (status == DA_OK && !finite_outputs(c, outputs)) status = DA_NONFINITE;
    return status;
}

/* Before initialization the outputs are calculated from the parameters and inputs on demand (after a failed
 * initialization they are NaN). */
static DaLevel current_outputs(DaInstance *c, const char *function) {
    if (c->initialized || c->outputs_current || c->failure[0]) return DA_LOG_OK;
    DaStatus status = build_plant(c, &c->plant, c->outputs);
    if (status != DA_OK) {
        nan_outputs(c);
        da_log(c, DA_LOG_ERROR, "%s: outputs cannot be calculated from the parameters and inputs: %s: %s", function,
               error_name(status), c->message);
        return DA_LOG_ERROR;
    }
    c->outputs_current = 1;
    return DA_LOG_OK;
}

DaLevel da_initialize(DaInstance *c, const char *function) {
    DaStatus status = build_plant(c, &c->plant, c->outputs);
    if (status != DA_OK) {
        snprintf(c->failure, sizeof c->failure, "initialization at t = %.9g s failed: %s: %s", c->start_time,
                 error_name(status), c->message);
        nan_outputs(c);
        c->outputs_current = 0;
        da_log(c, DA_LOG_ERROR, "%s: %s", function, c->failure);
        return DA_LOG_ERROR;
    }
    c->outputs_current = c->initialized = 1;
    c->terminated = 0;
    c->last_successful_time = c->start_time;
    return DA_LOG_OK;
}

/* ------------------------------------------------------------------------------------------- values */

static int known_vr(unsigned vr) { return vr < (unsigned)DA_N_VARIABLES; }

DaLevel da_get_real(DaInstance *c, const char *function, const unsigned vr[], size_t n, double value[]) {
    if (n > 0 && (!vr || !value)) {
        da_log(c, DA_LOG_ERROR, "%s: NULL value references or values", function);
        return DA_LOG_ERROR;
    }
    DaLevel status = DA_LOG_OK;
    for (size_t i = 0; i < n && status == DA_LOG_OK; i++)
        if (vr[i] >= DA_VR_OUTPUTS && vr[i] < DA_VR_PARAMETERS) status = current_outputs(c, function);
    for (size_t i = 0; i < n; i++) {
        const unsigned r = vr[i];
        if (!known_vr(r)) {
            da_log(c, DA_LOG_ERROR, "%s: no variable has value reference %u; returning NaN", function, r);
            value[i] = NAN;
            status = DA_LOG_ERROR;
        } else if (r < DA_VR_OUTPUTS) {
            value[i] = c->inputs[r];
        } else if (r < DA_VR_PARAMETERS) {
            value[i] = c->outputs[r - DA_VR_OUTPUTS];
        } else {
            value[i] = c->parameters[r - DA_VR_PARAMETERS];
        }
    }
    return status;
}

DaLevel da_set_real(DaInstance *c, const char *function, const unsigned vr[], size_t n, const double value[],
                    int parameters_settable) {
    if (n > 0 && (!vr || !value)) {
        da_log(c, DA_LOG_ERROR, "%s: NULL value references or values", function);
        return DA_LOG_ERROR;
    }
    int refused = 0;
    for (size_t i = 0; i < n; i++) {   /* check all, then set all: a refused call changes nothing */
        const unsigned r = vr[i];
        if (!known_vr(r)) {
            da_log(c, DA_LOG_ERROR, "%s: no variable has value reference %u; nothing set", function, r);
            refused = 1;
        } else if (r >= DA_VR_OUTPUTS && r < DA_VR_PARAMETERS) {
            da_log(c, DA_LOG_ERROR, "%s: %s is an output and cannot be set; nothing set", function,
                   da_variable_names[r]);
            refused = 1;
        } else if (r >= DA_VR_PARAMETERS && !parameters_settable) {
            da_log(c, DA_LOG_ERROR, "%s: %s is a fixed parameter after initialization and cannot be set; "
                   "nothing set", function, da_variable_names[r]);
            refused = 1;
        }
    }
    if (refused) return DA_LOG_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < DA_VR_OUTPUTS) c->inputs[vr[i]] = value[i];
        else c->parameters[vr[i] - DA_VR_PARAMETERS] = value[i];
    }
    if (n > 0 && !c->initialized) c->outputs_current = 0;
    return DA_LOG_OK;
}

/* ------------------------------------------------------------------------------------------- stepping */

void da_outputs_undefined(DaInstance *c) { nan_outputs(c); }

double da_time_tolerance(double t) { return 1e-9 + 8.0 * DBL_EPSILON * fabs(t); }

int da_at_stop_time(const DaInstance *c) {
    return c->stop_time_defined && c->plant.t >= c->stop_time - da_time_tolerance(c->stop_time);
}

DaLevel da_step(DaInstance *c, const char *function, double t, double h) {
    char hs[32];
    if (!(h > 0.0 && isfinite(h))) {
        da_log(c, DA_LOG_ERROR, "%s from t = %.9g s: communicationStepSize = %s s is not a positive finite number of "
               "seconds; nothing done", function, t, repr(h, hs));
        return DA_LOG_ERROR;
    }
    if (!(fabs(t - c->plant.t) <= da_time_tolerance(c->plant.t))) {
        da_log(c, DA_LOG_ERROR, "%s: currentCommunicationPoint = %.17g s, but the FMU is at t = %.17g s (tolerance "
               "%.3g s); nothing done", function, t, c->plant.t, da_time_tolerance(c->plant.t));
        return DA_LOG_ERROR;
    }
    if (c->stop_time_defined && c->plant.t + h > c->stop_time + da_time_tolerance(c->stop_time)) {
        da_log(c, DA_LOG_ERROR, "%s from t = %.9g s with h = %s s: the step ends past the stop time %.9g s; nothing "
               "done", function, t, repr(h, hs), c->stop_time);
        return DA_LOG_ERROR;
    }
    double t0, x0[DA_MAX_STATES], tau0[6], tau_d0[6];   /* to go back if the new state's outputs overflow */
    da_plant_state(&c->plant, &t0, x0, tau0, tau_d0);
    double outputs[DA_N_OUTPUTS];
    DaStatus status = da_plant_step(&c->plant, c->inputs, c->inputs + 6, h, c->message, sizeof c->message);
    const int stepped = status == DA_OK;   /* da_plant_step keeps the state when it fails */
    int finite_inputs = 1;
    for (int i = 0; i < 6; i++) finite_inputs = finite_inputs && isfinite(c->inputs[i] - c->inputs[6 + i]);
    /* refused before any substep: a non-finite input (tau - tau_d) or too many substeps */
    const int input_refused = status == DA_BAD_ARGUMENT || (status == DA_NONFINITE && !finite_inputs);
    if (status == DA_OK) status = da_plant_outputs(&c->plant, outputs, c->message, sizeof c->message);
    if (status == DA_OK && !finite_outputs(c, outputs)) status = DA_NONFINITE;
    if (status != DA_OK) {
        if (stepped) {   /* the state it was in, re-evaluated bit for bit (as a restored FMU state is) */
            char unused[DA_MESSAGE_SIZE];
            da_plant_set(&c->plant, t0, x0, tau0, tau_d0, unused, sizeof unused);
        }
        (void)function;   /* the python backend's words (dualarm_plant.flat.step_discarded) */
        if (input_refused) {
            da_log(c, DA_LOG_DISCARD, "doStep from t = %.9g s with h = %s s discarded, state kept: %s: %s (restore "
                   "a saved FMU state to go on)", t, repr(h, hs), error_name(status), c->message);
        } else {
            snprintf(c->failure, sizeof c->failure, "doStep from t = %.9g s with h = %s s discarded, state kept: "
                     "%s: %s", t, repr(h, hs), error_name(status), c->message);
            c->terminated = 1;
            da_log(c, DA_LOG_DISCARD, "%s; the plant leaves its workspace: the simulation ends at t = %.9g s "
                   "(fmi2Terminated)", c->failure, c->plant.t);
        }
        c->last_successful_time = c->plant.t;
        return DA_LOG_DISCARD;
    }
    memcpy(c->outputs, outputs, sizeof outputs);
    c->last_successful_time = c->plant.t;
    return DA_LOG_OK;
}

/* ------------------------------------------------------------------------------------------- saved states */

/* What determines an instance's future: the derived plant terms are recomputed from it on restore,
 * bit-identically. */
typedef struct {
    char magic[8];
    uint32_t version, size;
    uint64_t guid_hash;
    int32_t fmi_state, stop_time_defined, outputs_current, initialized, terminated, model_exchange;
    double parameters[DA_N_PARAMETERS], inputs[DA_N_INPUTS];
    double t, x[DA_MAX_STATES], tau[6], tau_d[6];   /* the model's state (12 with the point contact's q) */
    double start_time, stop_time, last_successful_time;
    char failure[2 * DA_MESSAGE_SIZE];
    uint64_t checksum;
} SavedState;

static const char MAGIC[8] = "DAPLANT";
enum { STATE_VERSION = 2 };

static uint64_t fnv1a(const void *data, size_t size) {
    const unsigned char *p = data;
    uint64_t h = 14695981039346656037ULL;
    for (size_t i = 0; i < size; i++) { h ^= p[i]; h *= 1099511628211ULL; }
    return h;
}

size_t da_state_size(void) { return sizeof(SavedState); }

void *da_state_new(const DaInstance *c) {
    void *s = acquire(&c->host, sizeof(SavedState));
    if (!s) da_log(c, DA_LOG_ERROR, "out of memory for an FMU state");
    return s;
}

void da_state_free(const DaInstance *c, void *state) {
    if (state) release(&c->host, state);
}

void da_state_save(const DaInstance *c, void *state) {
    SavedState *s = state;
    memset(s, 0, sizeof *s);
    memcpy(s->magic, MAGIC, sizeof MAGIC);
    s->version = STATE_VERSION;
    s->size = (uint32_t)sizeof *s;
    s->guid_hash = fnv1a(DA_MODEL_GUID, strlen(DA_MODEL_GUID));
    s->fmi_state = (int32_t)c->fmi_state;
    s->stop_time_defined = c->stop_time_defined;
    s->outputs_current = c->outputs_current;
    s->initialized = c->initialized;
    s->terminated = c->terminated;
    s->model_exchange = c->model_exchange;
    memcpy(s->parameters, c->parameters, sizeof s->parameters);
    memcpy(s->inputs, c->inputs, sizeof s->inputs);
    da_plant_state(&c->plant, &s->t, s->x, s->tau, s->tau_d);
    s->start_time = c->start_time;
    s->stop_time = c->stop_time;
    s->last_successful_time = c->last_successful_time;
    memcpy(s->failure, c->failure, sizeof s->failure);
    s->checksum = fnv1a(s, offsetof(SavedState, checksum));
}

int da_state_valid(const DaInstance *c, const char *function, const void *state, size_t size) {
    const char *problem = NULL;
    SavedState s;
    if (!state) problem = "NULL state";
    else if (size != sizeof s) problem = "not an FMU state of DualArmPlant (wrong size)";
    if (!problem) {
        memcpy(&s, state, sizeof s);   /* the bytes may be unaligned */
        if (memcmp(s.magic, MAGIC, sizeof MAGIC) != 0) problem = "not an FMU state of DualArmPlant";
        else if (s.version != STATE_VERSION || s.size != sizeof s)
            problem = "an FMU state of another version of DualArmPlant";
        else if (s.guid_hash != fnv1a(DA_MODEL_GUID, strlen(DA_MODEL_GUID)))
            problem = "an FMU state of another build (GUID)";
        else if (s.checksum != fnv1a(&s, offsetof(SavedState, checksum))) problem = "a corrupt FMU state (checksum)";
        else if (s.failure[sizeof s.failure - 1] != '\0') problem = "a corrupt FMU state";
        else if (s.model_exchange != c->model_exchange)
            problem = s.model_exchange ? "a state of a model exchange instance, this one is co-simulation"
                                       : "a state of a co-simulation instance, this one is model exchange";
    }
    if (problem) da_log(c, DA_LOG_ERROR, "%s: %s; state unchanged", function, problem);
    return problem == NULL;
}

DaLevel da_state_restore(DaInstance *c, const char *function, const void *state) {
    if (!da_state_valid(c, function, state, sizeof(SavedState))) return DA_LOG_ERROR;
    SavedState s;
    memcpy(&s, state, sizeof s);
    double outputs[DA_N_OUTPUTS];
    for (int i = 0; i < DA_N_OUTPUTS; i++) outputs[i] = NAN;
    DaPlant plant = c->plant;
    if (s.initialized) {   /* a running plant: rebuilt from its parameters and state, checked */
        double p[DA_N_PARAMETERS];
        DaStatus status = DA_BAD_ARGUMENT;
        if (model_parameters(c, s.parameters, p)) {
            status = da_plant_init(&plant, p, c->message, sizeof c->message);
            if (status == DA_OK)
                status = da_plant_set(&plant, s.t, s.x, s.tau, s.tau_d, c->message, sizeof c->message);
            if (status == DA_OK) status = da_plant_outputs(&plant, outputs, c->message, sizeof c->message);
            if (status == DA_OK && !finite_outputs(c, outputs)) status = DA_NONFINITE;
        }
        if (status != DA_OK) {
            da_log(c, DA_LOG_ERROR, "%s: the saved plant state is refused (%s: %s); state unchanged", function,
                   error_name(status), c->message);
            return DA_LOG_ERROR;
        }
    }
    /* not initialized (set up, or a failed initialization): values only; outputs follow them on demand */
    c->plant = plant;
    c->fmi_state = s.fmi_state;
    c->stop_time_defined = s.stop_time_defined;
    c->initialized = s.initialized;
    c->terminated = s.terminated;
    c->outputs_current = s.initialized;
    memcpy(c->parameters, s.parameters, sizeof c->parameters);
    memcpy(c->inputs, s.inputs, sizeof c->inputs);
    memcpy(c->outputs, outputs, sizeof c->outputs);
    c->start_time = s.start_time;
    c->stop_time = s.stop_time;
    c->last_successful_time = s.last_successful_time;
    memcpy(c->failure, s.failure, sizeof c->failure);
    return DA_LOG_OK;
}
