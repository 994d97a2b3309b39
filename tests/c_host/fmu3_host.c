/* A plain C host for the FMI 3.0 DualArmPlant FMU, compiled here and cross-compiled for aarch64 Linux (run under
 * qemu-user by tests/test_fmu_platforms.py): the FMI 3.0 library of any platform, held to this machine's.
 *
 * usage: fmu3_host LIBRARY TOKEN SCENARIO < inputs
 * inputs (whitespace separated): steps h n_in vr_in[n_in] m_in u[m_in] n_out vr_out[n_out] m_out
 *   (n value references holding m values: FMI 3.0 arrays such as tau hold several)
 * Scenarios print numbers as %.17g lines and exit 0 on success, non-zero (with a message) otherwise:
 *   step   co-simulation: initialize, `steps` steps of h with inputs u, print the outputs
 *   state  co-simulation: step half; save (get + serialize); step the rest -> A; restore the serialized state in
 *          a new instance, step -> B; print A; fail unless A == B bit for bit
 *   me     model exchange: initialize with inputs u, continuous-time mode, `steps` explicit Euler steps of h on
 *          the derivatives (set time, set states); print the states, then the outputs
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

enum { MAX_VALUES = 256 };

typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate_cs;
    fmi3InstantiateModelExchangeTYPE *instantiate_me;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *leave;
    fmi3SetFloat64TYPE *set;
    fmi3GetFloat64TYPE *get;
    fmi3DoStepTYPE *do_step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *state_size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3SetFMUStateTYPE *set_state;
    fmi3EnterContinuousTimeModeTYPE *continuous;
    fmi3SetTimeTYPE *set_time;
    fmi3SetContinuousStatesTYPE *set_states;
    fmi3GetContinuousStatesTYPE *get_states;
    fmi3GetContinuousStateDerivativesTYPE *derivatives;
} Api;

typedef struct {
    int steps;
    double h;
    size_t n_in, m_in, n_out, m_out;
    fmi3ValueReference vr_in[MAX_VALUES], vr_out[MAX_VALUES];
    double u[MAX_VALUES];
} Inputs;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    fprintf(stderr, "log %d %s: %s\n", (int)status, category, message);
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(3);
    }
    return f;
}

#define CHECK(call)                                                                                                   \
    do {                                                                                                              \
        fmi3Status s_ = (call);                                                                                       \
        if (s_ != fmi3OK) {                                                                                           \
            fprintf(stderr, "%s returned %d\n", #call, (int)s_);                                                      \
            exit(4);                                                                                                  \
        }                                                                                                             \
    } while (0)

static int read_list(size_t *n, fmi3ValueReference vr[], size_t *m) {
    if (scanf("%zu", n) != 1 || *n > MAX_VALUES) return 0;
    for (size_t i = 0; i < *n; i++)
        if (scanf("%u", &vr[i]) != 1) return 0;
    return scanf("%zu", m) == 1 && *m <= MAX_VALUES;
}

static fmi3Instance start(const Api *api, const char *token, int model_exchange, const Inputs *in) {
    fmi3Instance c = model_exchange
        ? api->instantiate_me("host", token, NULL, fmi3False, fmi3False, NULL, logger)
        : api->instantiate_cs("host", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL, logger,
                              NULL);
    if (!c) {
        fprintf(stderr, "instantiate failed\n");
        exit(5);
    }
    CHECK(api->enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(api->set(c, in->vr_in, in->n_in, in->u, in->m_in));
    CHECK(api->leave(c));
    return c;
}

static void step(const Api *api, fmi3Instance c, const Inputs *in, int from, int to) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    for (int k = from; k < to; k++) {
        CHECK(api->set(c, in->vr_in, in->n_in, in->u, in->m_in));
        CHECK(api->do_step(c, k * in->h, in->h, fmi3True, &event, &terminate, &early, &last));
    }
}

static void print_outputs(const Api *api, fmi3Instance c, const Inputs *in, double out[MAX_VALUES]) {
    CHECK(api->get(c, in->vr_out, in->n_out, out, in->m_out));
    for (size_t i = 0; i < in->m_out; i++) printf("%.17g\n", out[i]);
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: fmu3_host LIBRARY TOKEN SCENARIO < inputs\n");
        return 2;
    }
    Inputs in;
    if (scanf("%d %lf", &in.steps, &in.h) != 2 || !read_list(&in.n_in, in.vr_in, &in.m_in)) return 2;
    for (size_t i = 0; i < in.m_in; i++)
        if (scanf("%lf", &in.u[i]) != 1) return 2;
    if (!read_list(&in.n_out, in.vr_out, &in.m_out)) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 3;
    }
    Api api = {
        symbol(lib, "fmi3InstantiateCoSimulation"), symbol(lib, "fmi3InstantiateModelExchange"),
        symbol(lib, "fmi3FreeInstance"), symbol(lib, "fmi3EnterInitializationMode"),
        symbol(lib, "fmi3ExitInitializationMode"), symbol(lib, "fmi3SetFloat64"), symbol(lib, "fmi3GetFloat64"),
        symbol(lib, "fmi3DoStep"), symbol(lib, "fmi3GetFMUState"), symbol(lib, "fmi3FreeFMUState"),
        symbol(lib, "fmi3SerializedFMUStateSize"), symbol(lib, "fmi3SerializeFMUState"),
        symbol(lib, "fmi3DeserializeFMUState"), symbol(lib, "fmi3SetFMUState"),
        symbol(lib, "fmi3EnterContinuousTimeMode"), symbol(lib, "fmi3SetTime"),
        symbol(lib, "fmi3SetContinuousStates"), symbol(lib, "fmi3GetContinuousStates"),
        symbol(lib, "fmi3GetContinuousStateDerivatives")};
    const char *token = argv[2], *scenario = argv[3];
    double a[MAX_VALUES], b[MAX_VALUES];
    if (strcmp(scenario, "step") == 0) {
        fmi3Instance c = start(&api, token, 0, &in);
        step(&api, c, &in, 0, in.steps);
        print_outputs(&api, c, &in, a);
        api.free_instance(c);
    } else if (strcmp(scenario, "state") == 0) {
        fmi3Instance c = start(&api, token, 0, &in);
        step(&api, c, &in, 0, in.steps / 2);
        fmi3FMUState saved = NULL;
        size_t size = 0;
        CHECK(api.get_state(c, &saved));
        CHECK(api.state_size(c, saved, &size));
        fmi3Byte *bytes = malloc(size);
        if (!bytes) return 6;
        CHECK(api.serialize(c, saved, bytes, size));
        step(&api, c, &in, in.steps / 2, in.steps);
        print_outputs(&api, c, &in, a);
        fmi3Instance d = start(&api, token, 0, &in);
        fmi3FMUState restored = NULL;
        CHECK(api.deserialize(d, bytes, size, &restored));
        CHECK(api.set_state(d, restored));
        step(&api, d, &in, in.steps / 2, in.steps);
        CHECK(api.get(d, in.vr_out, in.n_out, b, in.m_out));
        CHECK(api.free_state(c, &saved));
        CHECK(api.free_state(d, &restored));
        free(bytes);
        api.free_instance(c);
        api.free_instance(d);
        if (memcmp(a, b, in.m_out * sizeof(double)) != 0) {
            fprintf(stderr, "a restored state does not continue bit-identically\n");
            return 7;
        }
    } else if (strcmp(scenario, "me") == 0) {
        fmi3Instance c = start(&api, token, 1, &in);
        CHECK(api.continuous(c));
        double x[6], dx[6];
        CHECK(api.get_states(c, x, 6));
        for (int k = 0; k < in.steps; k++) {
            CHECK(api.derivatives(c, dx, 6));
            for (int i = 0; i < 6; i++) x[i] += in.h * dx[i];
            CHECK(api.set_time(c, (k + 1) * in.h));
            CHECK(api.set_states(c, x, 6));
        }
        for (int i = 0; i < 6; i++) printf("%.17g\n", x[i]);
        print_outputs(&api, c, &in, a);
        api.free_instance(c);
    } else {
        fprintf(stderr, "unknown scenario %s\n", scenario);
        return 2;
    }
    dlclose(lib);
    return 0;
}
