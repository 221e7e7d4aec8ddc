/* A minimal FMI 2.0 / 3.0 co-simulation master in C (legcosim test program, not an FMU):
 * what an importer outside Python does -- dlopen() the FMU's binary (RTLD_LOCAL, as fmusim
 * does), instantiate, initialise, step with constant Float64 inputs, print the outputs as CSV.
 *
 *   fmihost BINARY GUID RESOURCE_URI STEP N [vr=value]... -- OUTPUT_VR...
 *   fmihost -3 BINARY TOKEN RESOURCE_PATH STEP N [vr=value]... -- OUTPUT_VR...   (FMI 3.0)
 *
 * Prints "time,<outputs>" rows for t = 0, STEP, ..., N STEP (%.17g) and, on stderr, the
 * FMU's log messages, "terminated" and "freed" after those calls; exits 1 with a message on
 * stderr when the binary does not load or a call fails.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    va_start(ap, message);
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

#define LOAD(name) \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "no symbol %s\n", #name); return 1; }

#define CHECK(call) \
    if ((int)(call) > 1) { fprintf(stderr, "%s failed\n", #call); return 1; }

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)env;
    fprintf(stderr, "[host %d %s] %s\n", (int)status, category, message);
}

static int run3(void *lib, char **argv, int nin, const fmi3ValueReference *in_vr,
                const fmi3Float64 *in_val, int nout, const fmi3ValueReference *out_vr) {
    int i, k, n = atoi(argv[4]);
    double h = atof(argv[3]);
    fmi3Float64 out_val[64];
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    fmi3Instance c;
    LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3EnterInitializationMode)
    LOAD(fmi3ExitInitializationMode) LOAD(fmi3SetFloat64) LOAD(fmi3GetFloat64) LOAD(fmi3DoStep)
    LOAD(fmi3Terminate) LOAD(fmi3FreeInstance)
    c = fmi3InstantiateCoSimulation("host", argv[1], argv[2], fmi3False, fmi3True, fmi3False,
                                    fmi3False, NULL, 0, NULL, logger3, NULL);
    if (!c) { fprintf(stderr, "fmi3InstantiateCoSimulation failed\n"); return 1; }
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0))
    CHECK(fmi3SetFloat64(c, in_vr, (size_t)nin, in_val, (size_t)nin))
    CHECK(fmi3ExitInitializationMode(c))
    for (k = 0; k <= n; k++) {
        CHECK(fmi3GetFloat64(c, out_vr, (size_t)nout, out_val, (size_t)nout))
        printf("%.17g", k * h);
        for (i = 0; i < nout; i++) printf(",%.17g", out_val[i]);
        printf("\n");
        if (k == n) break;
        CHECK(fmi3SetFloat64(c, in_vr, (size_t)nin, in_val, (size_t)nin))
        CHECK(fmi3DoStep(c, k * h, h, fmi3True, &event, &terminate, &early, &last))
    }
    CHECK(fmi3Terminate(c))
    fprintf(stderr, "terminated\n");
    fmi3FreeInstance(c);
    fprintf(stderr, "freed\n");
    return 0;
}

int main(int argc, char **argv) {
    int i, k, n, sep = 0, nin = 0, nout = 0;
    double h;
    fmi2ValueReference in_vr[64], out_vr[64];
    fmi2Real in_val[64], out_val[64];
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    int v3 = argc > 1 && strcmp(argv[1], "-3") == 0;
    if (v3) {
        argv++;
        argc--;
    }
    if (argc < 7) {
        fprintf(stderr, "usage: fmihost [-3] BINARY GUID RESOURCE_URI STEP N [vr=v]... -- VR...\n");
        return 2;
    }
    h = atof(argv[4]);
    n = atoi(argv[5]);
    for (i = 6; i < argc; i++) {
        if (strcmp(argv[i], "--") == 0) { sep = 1; continue; }
        if (!sep && nin < 64) {
            in_vr[nin] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
            in_val[nin++] = atof(strchr(argv[i], '=') + 1);
        } else if (sep && nout < 64) {
            out_vr[nout++] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        }
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "cannot load %s: %s\n", argv[1], dlerror()); return 1; }
    if (v3) return run3(lib, argv + 1, nin, in_vr, in_val, nout, out_vr);
    {
        LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep)
        LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
        c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False,
                            fmi2True);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        CHECK(fmi2EnterInitializationMode(c))
        CHECK(fmi2SetReal(c, in_vr, (size_t)nin, in_val))
        CHECK(fmi2ExitInitializationMode(c))
        for (k = 0; k <= n; k++) {
            CHECK(fmi2GetReal(c, out_vr, (size_t)nout, out_val))
            printf("%.17g", k * h);
            for (i = 0; i < nout; i++) printf(",%.17g", out_val[i]);
            printf("\n");
            if (k == n) break;
            CHECK(fmi2SetReal(c, in_vr, (size_t)nin, in_val))
            CHECK(fmi2DoStep(c, k * h, h, fmi2True))
        }
        CHECK(fmi2Terminate(c))
        fprintf(stderr, "terminated\n");
        fmi2FreeInstance(c);
        fprintf(stderr, "freed\n");
    }
    return 0;
}
