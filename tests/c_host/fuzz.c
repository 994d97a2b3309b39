/* Random FMI 2.0 call sequences on the DualArmPlant FMU, compiled together with its sources/ (and usually
 * -fsanitize=address,undefined) by tests/test_fmu_sources.py: whatever a host does, no crash, no sanitizer
 * report, and every status is one the FMU may return.
 *
 * usage: fuzz GUID N_VARIABLES SECONDS SEED
 * Up to four instances at a time; each round picks an instance and one of the FMI functions with random
 * arguments: value references in and out of range (and NULL arrays with n = 0), values among NaN, +-inf,
 * +-1e308, 1e-300, 0 and ordinary numbers, step sizes and communication points near and far from the
 * instance's time, states saved by any instance, serialized bytes with random corruption. Prints the number
 * of calls and of each status; exits 1 if a status is fmi2Fatal, fmi2Pending or unknown.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static uint64_t rng;
static uint64_t next(void) {   /* xorshift64* */
    rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27;
    return rng * 2685821657736338717ULL;
}
static unsigned pick(unsigned n) { return (unsigned)(next() % n); }

static unsigned n_variables;

static double value(void) {
    static const double special[] = {NAN, INFINITY, -INFINITY, 1e308, -1e308, 1e-300, 0.0, -0.0, 1.0, -1.0, 0.5};
    if (pick(3) == 0) return special[pick(sizeof special / sizeof special[0])];
    return ((double)(next() >> 11) / 9007199254740992.0 - 0.5) * pow(10.0, (double)pick(6) - 2.0);
}

static fmi2ValueReference vr(void) {
    return pick(10) == 0 ? (fmi2ValueReference)next() : (fmi2ValueReference)pick(n_variables + 2);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category;
    if (!message || strlen(message) > 100000) abort();
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

enum { INSTANCES = 4, STATES = 4, MAXN = 8 };

int main(int argc, char **argv) {
    if (argc != 5) { fprintf(stderr, "usage: fuzz GUID N_VARIABLES SECONDS SEED\n"); return 2; }
    const char *guid = argv[1];
    n_variables = (unsigned)strtoul(argv[2], NULL, 10);
    const double seconds = atof(argv[3]);
    rng = strtoull(argv[4], NULL, 10) * 0x9E3779B97F4A7C15ULL + 1;
    fmi2Component c[INSTANCES] = {NULL};
    double t[INSTANCES] = {0.0};
    fmi2FMUstate states[STATES] = {NULL};
    fmi2Component owner[STATES] = {NULL};
    static fmi2Byte bytes[1 << 16];
    size_t nbytes = 0;
    long calls = 0, count[8] = {0};
    const clock_t end = clock() + (clock_t)(seconds * CLOCKS_PER_SEC);
    while (clock() < end) {
        for (int round = 0; round < 200; round++) {
            const int i = (int)pick(INSTANCES);
            if (!c[i]) {
                c[i] = fmi2Instantiate("fuzz", pick(20) ? fmi2CoSimulation : fmi2ModelExchange,
                                       pick(20) ? guid : "{wrong}", NULL, &callbacks, fmi2False, (fmi2Boolean)pick(2));
                t[i] = 0.0;
                continue;
            }
            fmi2ValueReference refs[MAXN];
            double values[MAXN];
            const size_t n = pick(MAXN + 1);
            for (size_t k = 0; k < n; k++) { refs[k] = vr(); values[k] = value(); }
            fmi2Status status = fmi2OK;
            fmi2Boolean b;
            fmi2Real r;
            fmi2Integer integer = 0;
            fmi2String string = NULL;
            size_t size = 0;
            const int s = (int)pick(STATES);
            switch (pick(24)) {
            case 0: status = fmi2SetupExperiment(c[i], (fmi2Boolean)pick(2), value(), pick(4) ? 0.0 : value(),
                                                 (fmi2Boolean)pick(2), pick(2) ? 1.0 : value()); break;
            case 1: status = fmi2EnterInitializationMode(c[i]); break;
            case 2: status = fmi2ExitInitializationMode(c[i]); break;
            case 3: case 4: case 5: {
                const double h = pick(4) ? 1e-3 : value();
                const double at = pick(8) ? t[i] : t[i] + value();
                status = fmi2DoStep(c[i], at, h, (fmi2Boolean)pick(2));
                if (status == fmi2OK) t[i] = at + h;
                break;
            }
            case 6: case 7: status = fmi2SetReal(c[i], n ? refs : NULL, n, n ? values : NULL); break;
            case 8: status = fmi2GetReal(c[i], n ? refs : NULL, n, n ? values : NULL); break;
            case 9: status = fmi2Terminate(c[i]); break;
            case 10: status = fmi2Reset(c[i]); t[i] = 0.0; break;
            case 11:
                if (states[s] && owner[s] != c[i]) break;   /* a state is freed by the instance that made it */
                status = fmi2GetFMUstate(c[i], &states[s]);
                if (states[s]) owner[s] = c[i];
                break;
            case 12:
                if (states[s]) status = fmi2SetFMUstate(c[i], states[s]);
                break;
            case 13:
                if (states[s] && owner[s] == c[i]) { status = fmi2FreeFMUstate(c[i], &states[s]); owner[s] = NULL; }
                break;
            case 14:
                if (states[s]) {
                    status = fmi2SerializedFMUstateSize(c[i], states[s], &size);
                    if (status == fmi2OK && size <= sizeof bytes &&
                        fmi2SerializeFMUstate(c[i], states[s], bytes, size) == fmi2OK)
                        nbytes = size;
                }
                break;
            case 15:
                if (nbytes && (!states[s] || owner[s] == c[i])) {
                    static fmi2Byte copy[1 << 16];
                    memcpy(copy, bytes, nbytes);
                    if (pick(2)) copy[pick((unsigned)nbytes)] ^= (fmi2Byte)(1 + pick(255));
                    status = fmi2DeSerializeFMUstate(c[i], copy, pick(8) ? nbytes : pick((unsigned)nbytes * 2),
                                                     &states[s]);
                    if (states[s]) owner[s] = c[i];
                }
                break;
            case 16: {
                const char *names[] = {"logCalls", "logStatusError", "bogus", NULL};
                const fmi2String chosen[2] = {names[pick(4)], names[pick(3)]};
                status = fmi2SetDebugLogging(c[i], (fmi2Boolean)pick(2), pick(3), chosen);
                break;
            }
            case 17: status = fmi2GetBooleanStatus(c[i], (fmi2StatusKind)pick(5), &b); break;
            case 18: status = fmi2GetRealStatus(c[i], (fmi2StatusKind)pick(5), &r); break;
            case 19: status = fmi2GetStatus(c[i], (fmi2StatusKind)pick(5), &status); break;
            case 20: status = fmi2GetInteger(c[i], NULL, 0, &integer); break;
            case 21: status = fmi2SetString(c[i], NULL, 0, &string); break;
            case 22: status = fmi2GetIntegerStatus(c[i], (fmi2StatusKind)pick(5), &integer); break;
            default:
                for (int k = 0; k < STATES; k++)
                    if (owner[k] == c[i]) { fmi2FreeFMUstate(c[i], &states[k]); owner[k] = NULL; }
                fmi2FreeInstance(c[i]);
                c[i] = NULL;
                continue;
            }
            calls++;
            if ((unsigned)status > fmi2Error) {
                fprintf(stderr, "status %d from a call\n", (int)status);
                return 1;
            }
            count[status]++;
        }
    }
    for (int i = 0; i < INSTANCES; i++) {
        for (int k = 0; k < STATES; k++)
            if (c[i] && owner[k] == c[i]) { fmi2FreeFMUstate(c[i], &states[k]); owner[k] = NULL; }
        if (c[i]) fmi2FreeInstance(c[i]);
    }
    printf("calls %ld ok %ld warning %ld discard %ld error %ld\n", calls, count[0], count[1], count[2], count[3]);
    return 0;
}
