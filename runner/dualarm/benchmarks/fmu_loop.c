/* The FMU's cost seen from a C host, without Python in the loop (dualarm bench plant's native_step_us).
 *
 * da_bench_fmu loads an FMU's library, initialises one instance with gravity 0 (the chain stays at rest:
 * a step's cost does not depend on the state), and times `steps` communication steps of `h` seconds,
 * each fmi2SetReal of the 12 inputs, fmi2DoStep and fmi2GetReal of the 31 outputs, on the process CPU
 * clock. Returns microseconds per step, or a negative number if a call failed.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

static void quiet(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                  fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category; (void)message;
}

__attribute__((visibility("default"))) double da_bench_fmu(const char *library, const char *guid, int steps,
                                                           double h, const unsigned *vr_in, const unsigned *vr_out,
                                                           unsigned vr_gravity) {
    void *lib = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (!lib) return -1.0;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *leave;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2FreeInstanceTYPE *free_instance;
    *(void **)&instantiate = dlsym(lib, "fmi2Instantiate");
    *(void **)&setup = dlsym(lib, "fmi2SetupExperiment");
    *(void **)&enter = dlsym(lib, "fmi2EnterInitializationMode");
    *(void **)&leave = dlsym(lib, "fmi2ExitInitializationMode");
    *(void **)&set_real = dlsym(lib, "fmi2SetReal");
    *(void **)&get_real = dlsym(lib, "fmi2GetReal");
    *(void **)&do_step = dlsym(lib, "fmi2DoStep");
    *(void **)&free_instance = dlsym(lib, "fmi2FreeInstance");
    double result = -2.0;
    if (!instantiate || !setup || !enter || !leave || !set_real || !get_real || !do_step || !free_instance) goto done;
    fmi2CallbackFunctions callbacks = {quiet, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("bench", fmi2CoSimulation, guid, "", &callbacks, fmi2False, fmi2False);
    const double zero_gravity = 0.0;
    double u[12] = {0.0}, y[31];
    if (!c) goto done;
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || enter(c) || set_real(c, &vr_gravity, 1, &zero_gravity) ||
        leave(c)) goto free;
    struct timespec t0, t1;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t0);
    for (int k = 0; k < steps; k++) {
        if (set_real(c, vr_in, 12, u) || do_step(c, k * h, h, fmi2True) || get_real(c, vr_out, 31, y)) {
            result = -3.0;
            goto free;
        }
    }
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t1);
    result = ((double)(t1.tv_sec - t0.tv_sec) * 1e6 + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-3) / steps;
free:
    free_instance(c);
done:
    dlclose(lib);
    return result;
}
