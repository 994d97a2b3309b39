/* A plain C host for the DualArmPlant FMU, compiled and run by tests/test_fmu_c_host.py (under `env -i`).
 *
 * usage: fmu_host LIBRARY GUID RESOURCE_URI SCENARIO < inputs
 * inputs (whitespace separated): steps h n_in vr_in[n_in] u[n_in] n_out vr_out[n_out] vr_gravity
 * The same source builds for Windows (LoadLibrary in place of dlopen).
 * Scenarios print outputs as %.17g lines and exit 0 on success, non-zero (with a message) otherwise:
 *   step      instantiate, initialize, `steps` steps with inputs u, print the outputs
 *   two       two instances (the second with gravity 3) stepped alternately; print both outputs
 *   reset     step, fmi2Reset, initialize again, step: print the outputs of the second run
 *   state     step half; save (get + serialize); step the rest -> A; restore in memory, step -> B;
 *             deserialize into a new instance, step -> C; print A; fail unless A == B == C bit for bit
 *   cycles    1000 instantiate/free cycles; print the resident set (kB) after 100 and after 1000
 *   reload    step, free, dlclose, dlopen again, step: print the outputs of the second load
 *   nolog     loggingOn = false: a wrong GUID and a NaN step must still reach the logger; print their counts
 */
#ifdef _WIN32   /* cross-built for Windows and run under wine (test_fmu_platforms.py) */
#include <windows.h>
#define dlopen(path, flags) ((void *)LoadLibraryA(path))
#define dlsym(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#define dlclose(lib) (!FreeLibrary((HMODULE)(lib)))
static const char *dlerror(void) { return "LoadLibraryA failed"; }
#else
#include <dlfcn.h>
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *leave;
    fmi2ResetTYPE *reset;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
} Api;

static int logged[6];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name;
    if ((unsigned)status < 6) logged[status]++;
    fprintf(stderr, "log %d %s: %s\n", (int)status, category, message);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static int load(Api *api, const char *path) {
    api->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!api->lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 0; }
#define SYM(field, name) if (!(*(void **)&api->field = dlsym(api->lib, name))) { fprintf(stderr, "no %s\n", name); return 0; }
    SYM(instantiate, "fmi2Instantiate") SYM(free_instance, "fmi2FreeInstance") SYM(setup, "fmi2SetupExperiment")
    SYM(enter, "fmi2EnterInitializationMode") SYM(leave, "fmi2ExitInitializationMode") SYM(reset, "fmi2Reset")
    SYM(terminate, "fmi2Terminate") SYM(set_real, "fmi2SetReal") SYM(get_real, "fmi2GetReal")
    SYM(do_step, "fmi2DoStep") SYM(get_state, "fmi2GetFMUstate") SYM(set_state, "fmi2SetFMUstate")
    SYM(free_state, "fmi2FreeFMUstate") SYM(state_size, "fmi2SerializedFMUstateSize")
    SYM(serialize, "fmi2SerializeFMUstate") SYM(deserialize, "fmi2DeSerializeFMUstate")
#undef SYM
    return 1;
}

enum { MAX = 64 };
static int steps, n_in, n_out;
static double h, u[MAX];
static fmi2ValueReference vr_in[MAX], vr_out[MAX], vr_gravity;
static const char *guid, *uri;

static fmi2Component start(const Api *api, const char *name, double gravity) {
    fmi2Component c = api->instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
    if (!c) return NULL;
    if (api->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || api->enter(c)) return NULL;
    if (gravity >= 0 && api->set_real(c, &vr_gravity, 1, &gravity)) return NULL;
    if (api->leave(c)) return NULL;
    return c;
}

static int run(const Api *api, fmi2Component c, int k0, int k1) {
    for (int k = k0; k < k1; k++)
        if (api->set_real(c, vr_in, n_in, u) || api->do_step(c, k * h, h, fmi2True)) return 0;
    return 1;
}

static int print_outputs(const Api *api, fmi2Component c) {
    double y[MAX];
    if (api->get_real(c, vr_out, n_out, y)) return 0;
    for (int i = 0; i < n_out; i++) printf("%.17g\n", y[i]);
    return 1;
}

static long resident_kb(void) {
    long pages = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = -1;
    fclose(f);
    return resident * 4;
}

#define FAIL(what) do { fprintf(stderr, "failed: %s\n", what); return 10; } while (0)

int main(int argc, char **argv) {
    if (argc != 5) { fprintf(stderr, "usage: fmu_host LIBRARY GUID RESOURCE_URI SCENARIO\n"); return 2; }
    const char *library = argv[1], *scenario = argv[4];
    guid = argv[2];
    uri = strcmp(argv[3], "NULL") == 0 ? NULL : argv[3];
    if (scanf("%d %lf %d", &steps, &h, &n_in) != 3 || n_in > MAX) return 3;
    for (int i = 0; i < n_in; i++) if (scanf("%u", &vr_in[i]) != 1) return 3;
    for (int i = 0; i < n_in; i++) if (scanf("%lf", &u[i]) != 1) return 3;
    if (scanf("%d", &n_out) != 1 || n_out > MAX) return 3;
    for (int i = 0; i < n_out; i++) if (scanf("%u", &vr_out[i]) != 1) return 3;
    if (scanf("%u", &vr_gravity) != 1) return 3;
    Api api;
    if (!load(&api, library)) return 4;

    if (strcmp(scenario, "step") == 0) {
        fmi2Component c = start(&api, "step", -1);
        if (!c || !run(&api, c, 0, steps) || !print_outputs(&api, c)) FAIL("step");
        api.terminate(c);
        api.free_instance(c);
    } else if (strcmp(scenario, "two") == 0) {
        fmi2Component a = start(&api, "a", -1), b = start(&api, "b", 3.0);
        if (!a || !b) FAIL("instantiate two");
        for (int k = 0; k < steps; k++)
            if (!run(&api, a, k, k + 1) || !run(&api, b, k, k + 1)) FAIL("step two");
        if (!print_outputs(&api, a) || !print_outputs(&api, b)) FAIL("outputs");
        api.free_instance(a);   /* freed without fmi2Terminate: must still exit cleanly */
        api.terminate(b);
        api.free_instance(b);
    } else if (strcmp(scenario, "reset") == 0) {
        fmi2Component c = start(&api, "reset", -1);
        if (!c || !run(&api, c, 0, steps / 2) || api.reset(c)) FAIL("first run");
        if (api.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || api.enter(c) || api.leave(c)) FAIL("re-init");
        if (!run(&api, c, 0, steps) || !print_outputs(&api, c)) FAIL("second run");
        api.terminate(c);
        api.free_instance(c);
    } else if (strcmp(scenario, "state") == 0) {
        fmi2Component c = start(&api, "state", -1);
        fmi2FMUstate saved = NULL, copy = NULL;
        size_t size = 0;
        double A[MAX], B[MAX], C[MAX];
        if (!c || !run(&api, c, 0, steps / 2) || api.get_state(c, &saved) || api.state_size(c, saved, &size)) FAIL("save");
        fmi2Byte *bytes = malloc(size);
        if (!bytes || api.serialize(c, saved, bytes, size)) FAIL("serialize");
        if (!run(&api, c, steps / 2, steps) || api.get_real(c, vr_out, n_out, A)) FAIL("A");
        if (api.set_state(c, saved) || !run(&api, c, steps / 2, steps) || api.get_real(c, vr_out, n_out, B)) FAIL("B");
        fmi2Component other = start(&api, "other", 3.0);
        if (!other || api.deserialize(other, bytes, size, &copy) || api.set_state(other, copy)) FAIL("deserialize");
        if (!run(&api, other, steps / 2, steps) || api.get_real(other, vr_out, n_out, C)) FAIL("C");
        if (memcmp(A, B, n_out * sizeof(double)) || memcmp(A, C, n_out * sizeof(double))) FAIL("A == B == C");
        for (int i = 0; i < n_out; i++) printf("%.17g\n", A[i]);
        api.free_state(c, &saved);
        api.free_state(other, &copy);
        free(bytes);
        api.free_instance(other);
        api.terminate(c);
        api.free_instance(c);
    } else if (strcmp(scenario, "cycles") == 0) {
        for (int k = 0; k < 1000; k++) {
            fmi2Component c = start(&api, "cycle", -1);
            if (!c || !run(&api, c, 0, 2)) FAIL("cycle");
            api.terminate(c);
            api.free_instance(c);
            if (k == 99) printf("%ld\n", resident_kb());
        }
        printf("%ld\n", resident_kb());
    } else if (strcmp(scenario, "reload") == 0) {
        fmi2Component c = start(&api, "first", -1);
        if (!c || !run(&api, c, 0, steps / 2)) FAIL("first load");
        api.terminate(c);
        api.free_instance(c);
        if (dlclose(api.lib) || !load(&api, library)) FAIL("reload");
        c = start(&api, "second", -1);
        if (!c || !run(&api, c, 0, steps) || !print_outputs(&api, c)) FAIL("second load");
        api.terminate(c);
        api.free_instance(c);
        dlclose(api.lib);
    } else if (strcmp(scenario, "nolog") == 0) {
        fmi2Component bad = api.instantiate("bad", fmi2CoSimulation, "{not-this-guid}", uri, &callbacks, fmi2False,
                                            fmi2False);
        if (bad) FAIL("a wrong GUID must be refused");
        fmi2Component c = api.instantiate("quiet", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
        double nan_input = NAN;
        if (!c || api.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || api.enter(c) || api.leave(c)) FAIL("init");
        if (api.set_real(c, vr_in, 1, &nan_input) || api.do_step(c, 0.0, h, fmi2True) != fmi2Discard) FAIL("discard");
        printf("%d\n%d\n%d\n", logged[fmi2OK], logged[fmi2Discard], logged[fmi2Error]);
        api.terminate(c);
        api.free_instance(c);
    } else {
        fprintf(stderr, "unknown scenario %s\n", scenario);
        return 2;
    }
    return 0;
}
