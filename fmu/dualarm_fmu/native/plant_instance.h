/* One instance of the DualArmPlant FMU, whatever the FMI version: its values with their checks, the plant built
 * from the parameters, the checked step, the outputs, saved states and logging. The FMI plumbing
 * (fmi2_functions.c, an FMI 3.0 one beside it) keeps the standard's state machine and maps the status codes
 * below (equal to fmi2Status and fmi3Status: OK 0, warning 1, discard 2, error 3, fatal 4) to its own type.
 *
 * Every function that refuses something logs the reason (naming the variable) through the instance's log
 * function and changes nothing. No globals; memory only by da_instance_create, da_state_new (through the
 * allocate function given, else calloc) and never in a step.
 *
 * Value references: inputs tau[1..6], tau_d[1..6] (0 .. DA_VR_OUTPUTS-1), outputs (.. DA_VR_PARAMETERS-1),
 * parameters (.. DA_N_VARIABLES-1), as config.h (generated from dualarm_plant.flat) names them.
 */
#ifndef DUALARM_PLANT_INSTANCE_H
#define DUALARM_PLANT_INSTANCE_H

#include <stddef.h>

#include "dualarm_model.h"

/* Statuses, numbered as fmi2Status and fmi3Status. */
typedef enum { DA_LOG_OK = 0, DA_LOG_WARNING = 1, DA_LOG_DISCARD = 2, DA_LOG_ERROR = 3, DA_LOG_FATAL = 4 } DaLevel;

/* Log categories (the model description's LogCategories, in this order); a message of status s goes out under
 * category s (logCalls for OK) when that category is enabled. */
enum { DA_N_LOG_CATEGORIES = 5 };
DA_INTERNAL extern const char *const da_log_category_names[DA_N_LOG_CATEGORIES];

/* The host's functions. log gets the instance name, the status, the category and the message (a printf
 * format: '%' doubled, as FMI 2.0 loggers expect when escape_percent is set). allocate (calloc-like) and
 * release may be NULL: calloc and free. */
typedef struct {
    void *environment;
    void (*log)(void *environment, const char *instance_name, DaLevel status, const char *category,
                const char *message);
    void *(*allocate)(size_t count, size_t size);
    void (*release)(void *memory);
    int escape_percent;
} DaHost;

typedef struct {
    DaHost host;
    char *name;
    int log_enabled[DA_N_LOG_CATEGORIES];    /* per category; warnings and above start enabled */
    double parameters[DA_N_PARAMETERS];
    double inputs[DA_N_INPUTS];
    double outputs[DA_N_OUTPUTS];
    int outputs_current;                     /* setup: outputs and plant follow parameters and inputs */
    int initialized;                         /* the plant runs (da_initialize succeeded) */
    int terminated;                          /* the plant left its workspace in a step: the run is over */
    DaPlant plant;
    double start_time, stop_time, last_successful_time;
    int stop_time_defined;
    int fmi_state;                           /* the FMI plumbing's state machine; saved with the FMU state */
    int model_exchange;                      /* instantiated for model exchange (model_exchange.h), not co-simulation */
    int fmi_quiet;                           /* the plumbing's: refusals already logged in this state (not saved) */
    char failure[2 * DA_MESSAGE_SIZE];       /* why initialization failed or the run ended */
    char message[DA_MESSAGE_SIZE];           /* scratch for the model's messages */
} DaInstance;

/* A new instance with default values (NULL and a logged reason when out of memory). */
DA_INTERNAL DaInstance *da_instance_create(const char *name, const DaHost *host, int logging_on);
DA_INTERNAL void da_instance_free(DaInstance *c);

/* Back to the values of da_instance_create (parameters' defaults, inputs' start values; fmi_state kept). */
DA_INTERNAL void da_instance_reset(DaInstance *c);

/* Log `format` with status `status` if its category is enabled. */
DA_INTERNAL void da_log(const DaInstance *c, DaLevel status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Enable or disable logging: with n = 0 every category, else the n named ones (an unknown name: DA_LOG_ERROR,
 * logged, nothing changed). */
DA_INTERNAL DaLevel da_set_logging(DaInstance *c, const char *function, int on, size_t n,
                                   const char *const categories[]);

/* Start and stop time, s (DA_LOG_ERROR unless start is finite and stop >= start). */
DA_INTERNAL DaLevel da_setup_experiment(DaInstance *c, const char *function, double start, int stop_defined,
                                        double stop);

/* Get values by value reference; outputs are calculated from parameters and inputs before initialization. An
 * unknown reference, or outputs that cannot be calculated: DA_LOG_ERROR, NaN for those values. */
DA_INTERNAL DaLevel da_get_real(DaInstance *c, const char *function, const unsigned vr[], size_t n, double value[]);

/* Set inputs and, when parameters_settable, parameters; all checked first: DA_LOG_ERROR (every refused value
 * named) and nothing set if one is an output, unknown, or a parameter while not settable. */
DA_INTERNAL DaLevel da_set_real(DaInstance *c, const char *function, const unsigned vr[], size_t n,
                                const double value[], int parameters_settable);

/* The plant from the parameters, at the start time with the inputs held: DA_LOG_ERROR with every bad
 * parameter named (c->failure says why), else the instance runs. */
DA_INTERNAL DaLevel da_initialize(DaInstance *c, const char *function);

/* One communication step from t over h with the inputs held.
 * DA_LOG_OK: done. DA_LOG_ERROR, nothing done: t is not the instance's time (absolute tolerance
 * da_time_tolerance), h not positive and finite, or t + h past the stop time.
 * DA_LOG_DISCARD, state kept (last_successful_time = t): a non-finite input (terminated stays 0: another input
 * may step), or the plant leaving its workspace (unreachable or singular pose, condition past max_condition,
 * non-finite state or outputs: terminated = 1, reason in c->failure). Each logged once. */
DA_INTERNAL DaLevel da_step(DaInstance *c, const char *function, double t, double h);

/* Largest |currentCommunicationPoint - instance time| accepted at time t, s: 1e-9 s + 8 ulp-scale of t. */
DA_INTERNAL double da_time_tolerance(double t);

/* Make the outputs NaN: a host went on past the end of the run (after a step that left the workspace), so
 * whatever it records from now on is not a simulation (it reads NaN, not frozen numbers). */
DA_INTERNAL void da_outputs_undefined(DaInstance *c);

/* 1 if the stop time is defined and reached. */
DA_INTERNAL int da_at_stop_time(const DaInstance *c);

/* Saved states: opaque blocks of da_state_size() bytes carrying a magic, this build's GUID hash and a checksum,
 * so that a corrupt or foreign one is refused; their bytes are also their serialized form. */
DA_INTERNAL size_t da_state_size(void);
DA_INTERNAL void *da_state_new(const DaInstance *c);                 /* NULL (logged) when out of memory */
DA_INTERNAL void da_state_free(const DaInstance *c, void *state);
DA_INTERNAL void da_state_save(const DaInstance *c, void *state);
/* 1 if `state` (size bytes, any alignment) is one this build saved, else 0 with the reason logged. */
DA_INTERNAL int da_state_valid(const DaInstance *c, const char *function, const void *state, size_t size);
/* Restore every value, the plant and fmi_state from a valid state; DA_LOG_ERROR (logged) and nothing changed
 * if it is not valid or its plant is refused. */
DA_INTERNAL DaLevel da_state_restore(DaInstance *c, const char *function, const void *state);

#endif
