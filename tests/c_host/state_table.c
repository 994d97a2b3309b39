/* Calls every FMI 2.0 co-simulation function of an FMU in every state the FMU can be brought to, as a host would,
 * and prints what happened; tests/test_fmu_state_machine.py holds the lines to the standard's state table.
 *
 * usage: state_table LIBRARY GUID VR_INPUT VR_PARAMETER
 * For each state (instantiated, initializationMode, stepComplete, stepFailed: after a non-finite input,
 * stepFailedEnd: after the plant left its workspace, terminated, error: after a failed initialization) and each
 * function, a fresh instance is brought to the state, the function is called once with valid arguments, and then
 * one probe is called (a fresh run per probe): fmi2GetReal, fmi2SetReal (an input), fmi2Terminate and
 * fmi2GetBooleanStatus(fmi2Terminated), which together tell the state the instance is in afterwards. A line:
 *   STATE FUNCTION STATUS REFUSED PROBES
 * STATUS the function's (-1 for void functions), REFUSED 1 if it logged "must not be called", PROBES four 0/1
 * (the probe returned fmi2OK), or "freed" after fmi2FreeInstance. Exit 0 unless the library cannot be used.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void *lib;
static const char *guid;
static fmi2ValueReference vr_input, vr_parameter;
static int refused;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category;
    if (strstr(message, "must not be called")) refused = 1;
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

#define F(name) ((name##TYPE *)sym(#name))
static void *sym(const char *name) {
    void *p = dlsym(lib, name);
    if (!p) { fprintf(stderr, "no %s\n", name); exit(2); }
    return p;
}

static const char *const states[] = {"instantiated", "initializationMode", "stepComplete", "stepFailed",
                                     "stepFailedEnd", "terminated", "error"};
enum { N_STATES = sizeof states / sizeof states[0] };

static fmi2FMUstate saved;   /* a state saved in stepComplete by another instance, for fmi2SetFMUstate */
static fmi2Byte serialized[1 << 16];
static size_t serialized_size;

/* A new instance brought to states[s]; NULL if that fails. */
static fmi2Component bring(int s) {
    fmi2Component c = F(fmi2Instantiate)("table", fmi2CoSimulation, guid, NULL, &callbacks, fmi2False, fmi2False);
    if (!c || s == 0) return c;
    if (F(fmi2SetupExperiment)(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || F(fmi2EnterInitializationMode)(c)) return NULL;
    if (s == 1) return c;
    if (s == 6) {   /* error: a failed initialization (a negative link length) */
        const double bad = -1.0;
        F(fmi2SetReal)(c, &vr_parameter, 1, &bad);
        return F(fmi2ExitInitializationMode)(c) == fmi2Error ? c : NULL;
    }
    if (F(fmi2ExitInitializationMode)(c)) return NULL;
    if (s == 3) {   /* stepFailed: a NaN input */
        const double nan = NAN;
        F(fmi2SetReal)(c, &vr_input, 1, &nan);
        return F(fmi2DoStep)(c, 0.0, 1e-3, fmi2True) == fmi2Discard ? c : NULL;
    }
    if (s == 4) {   /* stepFailedEnd: zero torques (inputs vr_input .. + 5), the object falls out of reach */
        const double zero[6] = {0.0};
        const fmi2ValueReference taus[6] = {vr_input, vr_input + 1, vr_input + 2, vr_input + 3, vr_input + 4,
                                            vr_input + 5};
        F(fmi2SetReal)(c, taus, 6, zero);
        for (int k = 0; k < 100000; k++) {
            fmi2Status status = F(fmi2DoStep)(c, k * 1e-3, 1e-3, fmi2True);
            if (status == fmi2Discard) return c;
            if (status != fmi2OK) return NULL;
        }
        return NULL;
    }
    if (s == 5) return F(fmi2Terminate)(c) == fmi2OK ? c : NULL;
    return c;   /* stepComplete */
}

static const char *const functions[] = {
    "fmi2SetDebugLogging", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
    "fmi2Terminate", "fmi2Reset", "fmi2FreeInstance", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean",
    "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate",
    "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus",
    "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"};
enum { N_FUNCTIONS = sizeof functions / sizeof functions[0] };

/* Call functions[f] on c with valid arguments; its status, -1 for a void function. */
static int call(fmi2Component c, int f) {
    const char *name = functions[f];
    double x = 0.0;
    fmi2Integer i = 0, order = 1;
    fmi2Boolean b = fmi2False;
    fmi2String str = NULL;
    fmi2Status st = fmi2OK;
    size_t size = 0;
    refused = 0;
    if (!strcmp(name, "fmi2SetDebugLogging")) return F(fmi2SetDebugLogging)(c, fmi2False, 0, NULL);
    if (!strcmp(name, "fmi2SetupExperiment")) return F(fmi2SetupExperiment)(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (!strcmp(name, "fmi2EnterInitializationMode")) return F(fmi2EnterInitializationMode)(c);
    if (!strcmp(name, "fmi2ExitInitializationMode")) return F(fmi2ExitInitializationMode)(c);
    if (!strcmp(name, "fmi2Terminate")) return F(fmi2Terminate)(c);
    if (!strcmp(name, "fmi2Reset")) return F(fmi2Reset)(c);
    if (!strcmp(name, "fmi2FreeInstance")) { F(fmi2FreeInstance)(c); return -1; }
    if (!strcmp(name, "fmi2GetReal")) return F(fmi2GetReal)(c, &vr_input, 1, &x);
    if (!strcmp(name, "fmi2GetInteger")) return F(fmi2GetInteger)(c, NULL, 0, &i);
    if (!strcmp(name, "fmi2GetBoolean")) return F(fmi2GetBoolean)(c, NULL, 0, &b);
    if (!strcmp(name, "fmi2GetString")) return F(fmi2GetString)(c, NULL, 0, &str);
    if (!strcmp(name, "fmi2SetReal")) { x = 1.0; return F(fmi2SetReal)(c, &vr_input, 1, &x); }
    if (!strcmp(name, "fmi2SetInteger")) return F(fmi2SetInteger)(c, NULL, 0, &i);
    if (!strcmp(name, "fmi2SetBoolean")) return F(fmi2SetBoolean)(c, NULL, 0, &b);
    if (!strcmp(name, "fmi2SetString")) return F(fmi2SetString)(c, NULL, 0, &str);
    if (!strcmp(name, "fmi2GetFMUstate")) {
        fmi2FMUstate mine = NULL;
        int r = F(fmi2GetFMUstate)(c, &mine);
        if (mine) F(fmi2FreeFMUstate)(c, &mine);
        return r;
    }
    if (!strcmp(name, "fmi2SetFMUstate")) return F(fmi2SetFMUstate)(c, saved);
    if (!strcmp(name, "fmi2FreeFMUstate")) {
        fmi2FMUstate mine = NULL;
        F(fmi2DeSerializeFMUstate)(c, serialized, serialized_size, &mine);   /* may be refused: mine stays NULL */
        refused = 0;
        return F(fmi2FreeFMUstate)(c, &mine);
    }
    if (!strcmp(name, "fmi2SerializedFMUstateSize")) return F(fmi2SerializedFMUstateSize)(c, saved, &size);
    if (!strcmp(name, "fmi2SerializeFMUstate")) {
        static fmi2Byte out[1 << 16];
        return F(fmi2SerializeFMUstate)(c, saved, out, serialized_size);
    }
    if (!strcmp(name, "fmi2DeSerializeFMUstate")) {
        fmi2FMUstate mine = NULL;
        int r = F(fmi2DeSerializeFMUstate)(c, serialized, serialized_size, &mine);
        if (mine) { int keep = refused; F(fmi2FreeFMUstate)(c, &mine); refused = keep; }
        return r;
    }
    if (!strcmp(name, "fmi2GetDirectionalDerivative")) {
        double dv = 1.0, out = 0.0;
        fmi2ValueReference unknown = vr_input + 12;
        return F(fmi2GetDirectionalDerivative)(c, &unknown, 1, &vr_input, 1, &dv, &out);
    }
    if (!strcmp(name, "fmi2SetRealInputDerivatives")) {
        x = 0.0;
        return F(fmi2SetRealInputDerivatives)(c, &vr_input, 1, &order, &x);
    }
    if (!strcmp(name, "fmi2GetRealOutputDerivatives")) {
        fmi2ValueReference out = vr_input + 12;
        return F(fmi2GetRealOutputDerivatives)(c, &out, 1, &order, &x);
    }
    if (!strcmp(name, "fmi2DoStep")) return F(fmi2DoStep)(c, 0.0, 1e-3, fmi2True);
    if (!strcmp(name, "fmi2CancelStep")) return F(fmi2CancelStep)(c);
    if (!strcmp(name, "fmi2GetStatus")) return F(fmi2GetStatus)(c, fmi2DoStepStatus, &st);
    if (!strcmp(name, "fmi2GetRealStatus")) return F(fmi2GetRealStatus)(c, fmi2LastSuccessfulTime, &x);
    if (!strcmp(name, "fmi2GetIntegerStatus")) return F(fmi2GetIntegerStatus)(c, fmi2LastSuccessfulTime, &i);
    if (!strcmp(name, "fmi2GetBooleanStatus")) return F(fmi2GetBooleanStatus)(c, fmi2Terminated, &b);
    if (!strcmp(name, "fmi2GetStringStatus")) return F(fmi2GetStringStatus)(c, fmi2PendingStatus, &str);
    fprintf(stderr, "unknown function %s\n", name);
    exit(2);
}

/* 1 if probe p returns fmi2OK on c. */
static int probe(fmi2Component c, int p) {
    double x = 0.0;
    fmi2Boolean b;
    switch (p) {
    case 0: return F(fmi2GetReal)(c, &vr_input, 1, &x) == fmi2OK;
    case 1: x = 2.0; return F(fmi2SetReal)(c, &vr_input, 1, &x) == fmi2OK;
    case 2: return F(fmi2Terminate)(c) == fmi2OK;
    default: return F(fmi2GetBooleanStatus)(c, fmi2Terminated, &b) == fmi2OK;
    }
}

int main(int argc, char **argv) {
    if (argc != 5) { fprintf(stderr, "usage: state_table LIBRARY GUID VR_INPUT VR_PARAMETER\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    guid = argv[2];
    vr_input = (fmi2ValueReference)strtoul(argv[3], NULL, 10);
    vr_parameter = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    printf("- fmi2GetTypesPlatform %s\n- fmi2GetVersion %s\n", F(fmi2GetTypesPlatform)(), F(fmi2GetVersion)());
    fmi2Component keeper = bring(2);
    if (!keeper || F(fmi2GetFMUstate)(keeper, &saved) ||
        F(fmi2SerializedFMUstateSize)(keeper, saved, &serialized_size) || serialized_size > sizeof serialized ||
        F(fmi2SerializeFMUstate)(keeper, saved, serialized, serialized_size)) {
        fprintf(stderr, "cannot save a state in stepComplete\n");
        return 2;
    }
    for (int s = 0; s < N_STATES; s++) {
        for (int f = 0; f < N_FUNCTIONS; f++) {
            int status = 0, was_refused = 0, probes[4];
            for (int p = -1; p < 4; p++) {
                fmi2Component c = bring(s);
                if (!c) { fprintf(stderr, "cannot bring an instance to %s\n", states[s]); return 2; }
                int r = call(c, f);
                if (p < 0) { status = r; was_refused = refused; }
                if (r == -1) break;   /* freed */
                if (p >= 0) probes[p] = probe(c, p);
                F(fmi2FreeInstance)(c);
            }
            if (status == -1) printf("%s %s -1 0 freed\n", states[s], functions[f]);
            else printf("%s %s %d %d %d%d%d%d\n", states[s], functions[f], status, was_refused, probes[0], probes[1],
                        probes[2], probes[3]);
        }
    }
    F(fmi2FreeFMUstate)(keeper, &saved);
    F(fmi2FreeInstance)(keeper);
    return 0;
}
