/* A minimal FMI 2.0 co-simulation master in C (legcosim test program, not an FMU): what an
 * importer outside Python does -- dlopen() the FMU's binary (RTLD_LOCAL, as fmusim does),
 * instantiate, initialise, step with constant inputs, print the outputs as CSV.
 *
 *   fmi2host BINARY GUID RESOURCE_URI STEP N [vr=value]... -- OUTPUT_VR...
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
    if ((call) > fmi2Warning) { fprintf(stderr, "%s failed\n", #call); return 1; }

int main(int argc, char **argv) {
    int i, k, n, sep = 0, nin = 0, nout = 0;
    double h;
    fmi2ValueReference in_vr[64], out_vr[64];
    fmi2Real in_val[64], out_val[64];
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    if (argc < 7) {
        fprintf(stderr, "usage: fmi2host BINARY GUID RESOURCE_URI STEP N [vr=v]... -- VR...\n");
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
