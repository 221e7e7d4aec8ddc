/* Leak-check driver for the legcosim FMUs: dlopens one FMU binary and runs many
 * instantiate / initialize / step / FMU-state / reset / free cycles through the plain FMI
 * 2.0 or 3.0 C API (Co-Simulation, or Model Exchange), plus the error paths (a bad
 * parameter value, a NaN input; Model Exchange: a NaN state). Run under
 * valgrind by fmus/leakcheck.sh; exits non-zero when an FMI call does not return the
 * expected status.
 *
 *   leakcheck SO VERSION TOKEN CYCLES STEPS IN_VRS OUT_VRS PARAMS BAD IPARAMS [me:NX]
 *     IN_VRS, OUT_VRS  comma-separated value references of the inputs / outputs
 *     PARAMS           "vr=value,..." Float64 parameters set before initialization ("-": none)
 *     BAD              "vr=value": a parameter value the model must refuse at initialization
 *     IPARAMS          "vr=value,..." Integer/Enumeration parameters (fmi2SetInteger /
 *                      fmi3SetInt64) set before initialization ("-": none)
 *     me:NX            the Model Exchange interface (NX continuous states) instead of
 *                      Co-Simulation: the importer's calls of runner/fmu/me.py, an explicit
 *                      Euler step between them
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define MAXV 64
static unsigned in_vr[MAXV], out_vr[MAXV], par_vr[MAXV], ipar_vr[MAXV], bad_vr;
static double par_val[MAXV], ipar_val[MAXV], bad_val;
static fmi2Integer ipar2[MAXV];
static fmi3Int64 ipar3[MAXV];
static size_t n_in, n_out, n_par, n_ipar;
static int failures, n_messages;

static size_t parse_list(const char *s, unsigned *vr) {
    size_t n = 0;
    char *end;
    while (*s && n < MAXV) {
        vr[n++] = (unsigned)strtoul(s, &end, 10);
        s = (*end == ',') ? end + 1 : end;
        if (end == s && *s) break;
    }
    return n;
}

static size_t parse_assign(const char *s, unsigned *vr, double *val) {
    size_t n = 0;
    char *end;
    if (strcmp(s, "-") == 0) return 0;
    while (*s && n < MAXV) {
        vr[n] = (unsigned)strtoul(s, &end, 10);
        if (*end != '=') break;
        val[n++] = strtod(end + 1, &end);
        s = (*end == ',') ? end + 1 : end;
    }
    return n;
}

#define EXPECT(call, want)                                                            \
    do {                                                                              \
        int st_ = (int)(call);                                                        \
        if ((want) == 0 ? st_ != 0 : st_ < 3) {                                       \
            fprintf(stderr, "line %d: %s returned %d\n", __LINE__, #call, st_);       \
            failures++;                                                               \
        }                                                                             \
    } while (0)

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    return f;
}

/* ---- FMI 2.0 ------------------------------------------------------------------------- */

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    char buf[1024];
    va_list ap;
    (void)env; (void)name; (void)status; (void)category;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    n_messages++;
}

static int run2(void *lib, const char *token, int cycles, int steps) {
#define F2(name) name##TYPE *name = (name##TYPE *)sym(lib, #name)
    F2(fmi2Instantiate); F2(fmi2FreeInstance); F2(fmi2SetupExperiment);
    F2(fmi2EnterInitializationMode); F2(fmi2ExitInitializationMode); F2(fmi2Terminate);
    F2(fmi2Reset); F2(fmi2SetReal); F2(fmi2GetReal); F2(fmi2DoStep); F2(fmi2SetInteger);
    F2(fmi2GetFMUstate); F2(fmi2SetFMUstate); F2(fmi2FreeFMUstate);
    F2(fmi2SerializedFMUstateSize); F2(fmi2SerializeFMUstate); F2(fmi2DeSerializeFMUstate);
    fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    int c, k, j;
    double u[MAXV], y[MAXV], h = 1e-4;
    for (c = 0; c < cycles; c++) {
        fmi2Component a = fmi2Instantiate("a", fmi2CoSimulation, token, "", &cb, 0, 1);
        fmi2Component b = fmi2Instantiate("b", fmi2CoSimulation, token, "", &cb, 0, 0);
        fmi2Component bad = fmi2Instantiate("bad", fmi2CoSimulation, token, "", &cb, 0, 0);
        fmi2Component wrong = fmi2Instantiate("wrong", fmi2CoSimulation, "{nope}", "", &cb, 0, 0);
        fmi2FMUstate s = NULL, s2 = NULL;
        size_t size = 0;
        fmi2Byte *ser;
        if (!a || !b || !bad || wrong) {
            fprintf(stderr, "instantiate failed\n");
            return 1;
        }
        for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * (j + 1);
        EXPECT(fmi2SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2SetReal(a, par_vr, n_par, par_val), 0);
        EXPECT(fmi2SetInteger(a, ipar_vr, n_ipar, ipar2), 0);
        EXPECT(fmi2EnterInitializationMode(a), 0);
        EXPECT(fmi2SetReal(a, in_vr, n_in, u), 0);
        EXPECT(fmi2GetReal(a, out_vr, n_out, y), 0);
        EXPECT(fmi2ExitInitializationMode(a), 0);
        EXPECT(fmi2SetupExperiment(b, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2EnterInitializationMode(b), 0);
        EXPECT(fmi2ExitInitializationMode(b), 0);
        for (k = 0; k < steps; k++) {
            for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * sin(1e-3 * k + j);
            EXPECT(fmi2SetReal(a, in_vr, n_in, u), 0);
            EXPECT(fmi2DoStep(a, k * h, h, 1), 0);
            EXPECT(fmi2GetReal(a, out_vr, n_out, y), 0);
            EXPECT(fmi2DoStep(b, k * h, h, 1), 0);
            if (k == steps / 2) {
                EXPECT(fmi2GetFMUstate(a, &s), 0);
                EXPECT(fmi2SerializedFMUstateSize(a, s, &size), 0);
                ser = (fmi2Byte *)malloc(size);
                EXPECT(fmi2SerializeFMUstate(a, s, ser, size), 0);
                EXPECT(fmi2DeSerializeFMUstate(a, ser, size, &s2), 0);
                free(ser);
            }
        }
        EXPECT(fmi2SetFMUstate(a, s2), 0);
        EXPECT(fmi2FreeFMUstate(a, &s), 0);
        EXPECT(fmi2FreeFMUstate(a, &s2), 0);
        u[0] = NAN;
        EXPECT(fmi2SetReal(b, in_vr, n_in, u), 3);  /* NaN input: error, b is now unusable */
        EXPECT(fmi2Terminate(a), 0);
        EXPECT(fmi2Reset(a), 0);
        EXPECT(fmi2SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2EnterInitializationMode(a), 0);
        EXPECT(fmi2ExitInitializationMode(a), 0);
        EXPECT(fmi2DoStep(a, 0.0, h, 1), 0);
        EXPECT(fmi2SetupExperiment(bad, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2SetReal(bad, &bad_vr, 1, &bad_val), 0);
        EXPECT(fmi2EnterInitializationMode(bad), 0);
        EXPECT(fmi2ExitInitializationMode(bad), 3);  /* the bad parameter is refused */
        fmi2FreeInstance(a);
        fmi2FreeInstance(b);
        fmi2FreeInstance(bad);
    }
    return 0;
}

/* ---- FMI 3.0 ------------------------------------------------------------------------- */

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)env; (void)status; (void)category; (void)message;
    n_messages++;
}

static int run3(void *lib, const char *token, int cycles, int steps) {
#define F3(name) name##TYPE *name = (name##TYPE *)sym(lib, #name)
    F3(fmi3InstantiateCoSimulation); F3(fmi3FreeInstance); F3(fmi3EnterInitializationMode);
    F3(fmi3ExitInitializationMode); F3(fmi3Terminate); F3(fmi3Reset); F3(fmi3SetFloat64);
    F3(fmi3GetFloat64); F3(fmi3DoStep); F3(fmi3GetFMUState); F3(fmi3SetFMUState);
    F3(fmi3FreeFMUState); F3(fmi3SerializedFMUStateSize); F3(fmi3SerializeFMUState);
    F3(fmi3DeserializeFMUState); F3(fmi3SetInt64);
    int c, k, j;
    double u[MAXV], y[MAXV], h = 1e-4, last;
    fmi3Boolean ev, term, early;
    for (c = 0; c < cycles; c++) {
        fmi3Instance a = fmi3InstantiateCoSimulation("a", token, "", 0, 1, 0, 0, NULL, 0, NULL,
                                                     logger3, NULL);
        fmi3Instance b = fmi3InstantiateCoSimulation("b", token, "", 0, 0, 0, 0, NULL, 0, NULL,
                                                     logger3, NULL);
        fmi3Instance bad = fmi3InstantiateCoSimulation("bad", token, "", 0, 0, 0, 0, NULL, 0,
                                                       NULL, logger3, NULL);
        fmi3Instance wrong = fmi3InstantiateCoSimulation("wrong", "{nope}", "", 0, 0, 0, 0,
                                                         NULL, 0, NULL, logger3, NULL);
        fmi3FMUState s = NULL, s2 = NULL;
        size_t size = 0;
        fmi3Byte *ser;
        if (!a || !b || !bad || wrong) {
            fprintf(stderr, "instantiate failed\n");
            return 1;
        }
        for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * (j + 1);
        EXPECT(fmi3SetFloat64(a, par_vr, n_par, par_val, n_par), 0);
        EXPECT(fmi3SetInt64(a, ipar_vr, n_ipar, ipar3, n_ipar), 0);
        EXPECT(fmi3EnterInitializationMode(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3SetFloat64(a, in_vr, n_in, u, n_in), 0);
        EXPECT(fmi3GetFloat64(a, out_vr, n_out, y, n_out), 0);
        EXPECT(fmi3ExitInitializationMode(a), 0);
        EXPECT(fmi3EnterInitializationMode(b, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3ExitInitializationMode(b), 0);
        for (k = 0; k < steps; k++) {
            for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * sin(1e-3 * k + j);
            EXPECT(fmi3SetFloat64(a, in_vr, n_in, u, n_in), 0);
            EXPECT(fmi3DoStep(a, k * h, h, 1, &ev, &term, &early, &last), 0);
            EXPECT(fmi3GetFloat64(a, out_vr, n_out, y, n_out), 0);
            EXPECT(fmi3DoStep(b, k * h, h, 1, &ev, &term, &early, &last), 0);
            if (k == steps / 2) {
                EXPECT(fmi3GetFMUState(a, &s), 0);
                EXPECT(fmi3SerializedFMUStateSize(a, s, &size), 0);
                ser = (fmi3Byte *)malloc(size);
                EXPECT(fmi3SerializeFMUState(a, s, ser, size), 0);
                EXPECT(fmi3DeserializeFMUState(a, ser, size, &s2), 0);
                free(ser);
            }
        }
        EXPECT(fmi3SetFMUState(a, s2), 0);
        EXPECT(fmi3FreeFMUState(a, &s), 0);
        EXPECT(fmi3FreeFMUState(a, &s2), 0);
        u[0] = NAN;
        EXPECT(fmi3SetFloat64(b, in_vr, n_in, u, n_in), 3);
        EXPECT(fmi3Terminate(a), 0);
        EXPECT(fmi3Reset(a), 0);
        EXPECT(fmi3EnterInitializationMode(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3ExitInitializationMode(a), 0);
        EXPECT(fmi3DoStep(a, 0.0, h, 1, &ev, &term, &early, &last), 0);
        EXPECT(fmi3SetFloat64(bad, &bad_vr, 1, &bad_val, 1), 0);
        EXPECT(fmi3EnterInitializationMode(bad, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3ExitInitializationMode(bad), 3);
        fmi3FreeInstance(a);
        fmi3FreeInstance(b);
        fmi3FreeInstance(bad);
    }
    return 0;
}

/* ---- FMI 2.0 Model Exchange ---------------------------------------------------------- */

/* The importer's side of Model Exchange, as the fmu block does it (runner/fmu/me.py):
 * initialization, event mode passed through, then in continuous-time mode per step
 * setTime / inputs / states, derivatives and outputs, an explicit Euler step,
 * completedIntegratorStep; an event iteration half way; FMU states; the error paths. */
static int run2me(void *lib, const char *token, int cycles, int steps, int nx) {
    F2(fmi2Instantiate); F2(fmi2FreeInstance); F2(fmi2SetupExperiment);
    F2(fmi2EnterInitializationMode); F2(fmi2ExitInitializationMode); F2(fmi2Terminate);
    F2(fmi2Reset); F2(fmi2SetReal); F2(fmi2GetReal); F2(fmi2SetInteger);
    F2(fmi2GetFMUstate); F2(fmi2SetFMUstate); F2(fmi2FreeFMUstate);
    F2(fmi2SerializedFMUstateSize); F2(fmi2SerializeFMUstate); F2(fmi2DeSerializeFMUstate);
    F2(fmi2EnterEventMode); F2(fmi2NewDiscreteStates); F2(fmi2EnterContinuousTimeMode);
    F2(fmi2CompletedIntegratorStep); F2(fmi2SetTime); F2(fmi2SetContinuousStates);
    F2(fmi2GetDerivatives); F2(fmi2GetEventIndicators); F2(fmi2GetContinuousStates);
    F2(fmi2GetNominalsOfContinuousStates);
    fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    fmi2EventInfo info;
    fmi2Boolean ev, term;
    int c, k, j;
    double u[MAXV], y[MAXV], x[MAXV], dx[MAXV], nom[MAXV], h = 1e-4;
    for (c = 0; c < cycles; c++) {
        fmi2Component a = fmi2Instantiate("a", fmi2ModelExchange, token, "", &cb, 0, 1);
        fmi2Component b = fmi2Instantiate("b", fmi2ModelExchange, token, "", &cb, 0, 0);
        fmi2Component bad = fmi2Instantiate("bad", fmi2ModelExchange, token, "", &cb, 0, 0);
        fmi2Component wrong = fmi2Instantiate("wrong", fmi2ModelExchange, "{nope}", "", &cb, 0,
                                              0);
        fmi2FMUstate s = NULL, s2 = NULL;
        size_t size = 0;
        fmi2Byte *ser;
        if (!a || !b || !bad || wrong) {
            fprintf(stderr, "instantiate (Model Exchange) failed\n");
            return 1;
        }
        for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * (j + 1);
        EXPECT(fmi2SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2SetReal(a, par_vr, n_par, par_val), 0);
        EXPECT(fmi2SetInteger(a, ipar_vr, n_ipar, ipar2), 0);
        EXPECT(fmi2EnterInitializationMode(a), 0);
        EXPECT(fmi2SetReal(a, in_vr, n_in, u), 0);
        EXPECT(fmi2GetReal(a, out_vr, n_out, y), 0);
        EXPECT(fmi2ExitInitializationMode(a), 0);
        EXPECT(fmi2NewDiscreteStates(a, &info), 0);
        EXPECT(fmi2EnterContinuousTimeMode(a), 0);
        EXPECT(fmi2GetContinuousStates(a, x, nx), 0);
        EXPECT(fmi2GetNominalsOfContinuousStates(a, nom, nx), 0);
        EXPECT(fmi2SetupExperiment(b, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2EnterInitializationMode(b), 0);
        EXPECT(fmi2ExitInitializationMode(b), 0);
        EXPECT(fmi2NewDiscreteStates(b, &info), 0);
        EXPECT(fmi2EnterContinuousTimeMode(b), 0);
        for (k = 0; k < steps; k++) {
            for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * sin(1e-3 * k + j);
            EXPECT(fmi2SetTime(a, k * h), 0);
            EXPECT(fmi2SetReal(a, in_vr, n_in, u), 0);
            EXPECT(fmi2SetContinuousStates(a, x, nx), 0);
            EXPECT(fmi2GetDerivatives(a, dx, nx), 0);
            EXPECT(fmi2GetEventIndicators(a, NULL, 0), 0);
            EXPECT(fmi2GetReal(a, out_vr, n_out, y), 0);
            for (j = 0; j < nx; j++) x[j] += h * dx[j];
            EXPECT(fmi2CompletedIntegratorStep(a, 1, &ev, &term), 0);
            EXPECT(fmi2SetTime(b, k * h), 0);
            EXPECT(fmi2GetDerivatives(b, dx, nx), 0);
            if (k == steps / 2) {
                EXPECT(fmi2EnterEventMode(a), 0);
                EXPECT(fmi2NewDiscreteStates(a, &info), 0);
                EXPECT(fmi2EnterContinuousTimeMode(a), 0);
                EXPECT(fmi2GetFMUstate(a, &s), 0);
                EXPECT(fmi2SerializedFMUstateSize(a, s, &size), 0);
                ser = (fmi2Byte *)malloc(size);
                EXPECT(fmi2SerializeFMUstate(a, s, ser, size), 0);
                EXPECT(fmi2DeSerializeFMUstate(a, ser, size, &s2), 0);
                free(ser);
            }
        }
        EXPECT(fmi2SetFMUstate(a, s2), 0);
        EXPECT(fmi2FreeFMUstate(a, &s), 0);
        EXPECT(fmi2FreeFMUstate(a, &s2), 0);
        x[0] = NAN;
        EXPECT(fmi2SetContinuousStates(a, x, nx), 3);  /* a NaN state: error, a unusable */
        u[0] = NAN;
        EXPECT(fmi2SetReal(b, in_vr, n_in, u), 3);  /* NaN input: error, b unusable */
        EXPECT(fmi2Reset(a), 0);
        EXPECT(fmi2SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2EnterInitializationMode(a), 0);
        EXPECT(fmi2ExitInitializationMode(a), 0);
        EXPECT(fmi2NewDiscreteStates(a, &info), 0);
        EXPECT(fmi2EnterContinuousTimeMode(a), 0);
        EXPECT(fmi2GetDerivatives(a, dx, nx), 0);
        EXPECT(fmi2Terminate(a), 0);
        EXPECT(fmi2SetupExperiment(bad, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi2SetReal(bad, &bad_vr, 1, &bad_val), 0);
        EXPECT(fmi2EnterInitializationMode(bad), 0);
        EXPECT(fmi2ExitInitializationMode(bad), 3);  /* the bad parameter is refused */
        fmi2FreeInstance(a);
        fmi2FreeInstance(b);
        fmi2FreeInstance(bad);
    }
    return 0;
}

/* ---- FMI 3.0 Model Exchange (as run2me) ---------------------------------------------- */

static int run3me(void *lib, const char *token, int cycles, int steps, int nx) {
    F3(fmi3InstantiateModelExchange); F3(fmi3FreeInstance); F3(fmi3EnterInitializationMode);
    F3(fmi3ExitInitializationMode); F3(fmi3Terminate); F3(fmi3Reset); F3(fmi3SetFloat64);
    F3(fmi3GetFloat64); F3(fmi3GetFMUState); F3(fmi3SetFMUState); F3(fmi3SetInt64);
    F3(fmi3FreeFMUState); F3(fmi3SerializedFMUStateSize); F3(fmi3SerializeFMUState);
    F3(fmi3DeserializeFMUState); F3(fmi3EnterEventMode); F3(fmi3UpdateDiscreteStates);
    F3(fmi3EnterContinuousTimeMode); F3(fmi3CompletedIntegratorStep); F3(fmi3SetTime);
    F3(fmi3SetContinuousStates); F3(fmi3GetContinuousStateDerivatives);
    F3(fmi3GetEventIndicators); F3(fmi3GetContinuousStates);
    F3(fmi3GetNominalsOfContinuousStates);
    int c, k, j;
    double u[MAXV], y[MAXV], x[MAXV], dx[MAXV], nom[MAXV], h = 1e-4, next;
    fmi3Boolean need, term, nominals, values, defined, ev;
#define UPDATE3(inst) fmi3UpdateDiscreteStates(inst, &need, &term, &nominals, &values, \
                                               &defined, &next)
    for (c = 0; c < cycles; c++) {
        fmi3Instance a = fmi3InstantiateModelExchange("a", token, "", 0, 1, NULL, logger3);
        fmi3Instance b = fmi3InstantiateModelExchange("b", token, "", 0, 0, NULL, logger3);
        fmi3Instance bad = fmi3InstantiateModelExchange("bad", token, "", 0, 0, NULL, logger3);
        fmi3Instance wrong = fmi3InstantiateModelExchange("wrong", "{nope}", "", 0, 0, NULL,
                                                          logger3);
        fmi3FMUState s = NULL, s2 = NULL;
        size_t size = 0;
        fmi3Byte *ser;
        if (!a || !b || !bad || wrong) {
            fprintf(stderr, "instantiate (Model Exchange) failed\n");
            return 1;
        }
        for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * (j + 1);
        EXPECT(fmi3SetFloat64(a, par_vr, n_par, par_val, n_par), 0);
        EXPECT(fmi3SetInt64(a, ipar_vr, n_ipar, ipar3, n_ipar), 0);
        EXPECT(fmi3EnterInitializationMode(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3SetFloat64(a, in_vr, n_in, u, n_in), 0);
        EXPECT(fmi3GetFloat64(a, out_vr, n_out, y, n_out), 0);
        EXPECT(fmi3ExitInitializationMode(a), 0);
        EXPECT(UPDATE3(a), 0);
        EXPECT(fmi3EnterContinuousTimeMode(a), 0);
        EXPECT(fmi3GetContinuousStates(a, x, nx), 0);
        EXPECT(fmi3GetNominalsOfContinuousStates(a, nom, nx), 0);
        EXPECT(fmi3EnterInitializationMode(b, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3ExitInitializationMode(b), 0);
        EXPECT(UPDATE3(b), 0);
        EXPECT(fmi3EnterContinuousTimeMode(b), 0);
        for (k = 0; k < steps; k++) {
            for (j = 0; j < (int)n_in; j++) u[j] = 0.01 * sin(1e-3 * k + j);
            EXPECT(fmi3SetTime(a, k * h), 0);
            EXPECT(fmi3SetFloat64(a, in_vr, n_in, u, n_in), 0);
            EXPECT(fmi3SetContinuousStates(a, x, nx), 0);
            EXPECT(fmi3GetContinuousStateDerivatives(a, dx, nx), 0);
            EXPECT(fmi3GetEventIndicators(a, NULL, 0), 0);
            EXPECT(fmi3GetFloat64(a, out_vr, n_out, y, n_out), 0);
            for (j = 0; j < nx; j++) x[j] += h * dx[j];
            EXPECT(fmi3CompletedIntegratorStep(a, 1, &ev, &term), 0);
            EXPECT(fmi3SetTime(b, k * h), 0);
            EXPECT(fmi3GetContinuousStateDerivatives(b, dx, nx), 0);
            if (k == steps / 2) {
                EXPECT(fmi3EnterEventMode(a), 0);
                EXPECT(UPDATE3(a), 0);
                EXPECT(fmi3EnterContinuousTimeMode(a), 0);
                EXPECT(fmi3GetFMUState(a, &s), 0);
                EXPECT(fmi3SerializedFMUStateSize(a, s, &size), 0);
                ser = (fmi3Byte *)malloc(size);
                EXPECT(fmi3SerializeFMUState(a, s, ser, size), 0);
                EXPECT(fmi3DeserializeFMUState(a, ser, size, &s2), 0);
                free(ser);
            }
        }
        EXPECT(fmi3SetFMUState(a, s2), 0);
        EXPECT(fmi3FreeFMUState(a, &s), 0);
        EXPECT(fmi3FreeFMUState(a, &s2), 0);
        x[0] = NAN;
        EXPECT(fmi3SetContinuousStates(a, x, nx), 3);
        u[0] = NAN;
        EXPECT(fmi3SetFloat64(b, in_vr, n_in, u, n_in), 3);
        EXPECT(fmi3Reset(a), 0);
        EXPECT(fmi3EnterInitializationMode(a, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3ExitInitializationMode(a), 0);
        EXPECT(UPDATE3(a), 0);
        EXPECT(fmi3EnterContinuousTimeMode(a), 0);
        EXPECT(fmi3GetContinuousStateDerivatives(a, dx, nx), 0);
        EXPECT(fmi3Terminate(a), 0);
        EXPECT(fmi3SetFloat64(bad, &bad_vr, 1, &bad_val, 1), 0);
        EXPECT(fmi3EnterInitializationMode(bad, 0, 0.0, 0.0, 0, 0.0), 0);
        EXPECT(fmi3ExitInitializationMode(bad), 3);
        fmi3FreeInstance(a);
        fmi3FreeInstance(b);
        fmi3FreeInstance(bad);
    }
    return 0;
}

int main(int argc, char **argv) {
    void *lib;
    int version, cycles, steps, rc, nx = 0;
    unsigned one[1];
    double oneval[1];
    size_t i;
    if (argc != 11 && argc != 12) {
        fprintf(stderr, "usage: %s SO VERSION TOKEN CYCLES STEPS IN_VRS OUT_VRS PARAMS BAD "
                "IPARAMS [me:NX]\n", argv[0]);
        return 2;
    }
    if (argc == 12) {
        if (strncmp(argv[11], "me:", 3) != 0 || (nx = atoi(argv[11] + 3)) <= 0 || nx > MAXV) {
            fprintf(stderr, "the last argument must be me:NX (NX continuous states)\n");
            return 2;
        }
    }
    version = atoi(argv[2]);
    cycles = atoi(argv[4]);
    steps = atoi(argv[5]);
    n_in = parse_list(argv[6], in_vr);
    n_out = parse_list(argv[7], out_vr);
    n_par = parse_assign(argv[8], par_vr, par_val);
    n_ipar = parse_assign(argv[10], ipar_vr, ipar_val);
    for (i = 0; i < n_ipar; i++) {
        ipar2[i] = (fmi2Integer)ipar_val[i];
        ipar3[i] = (fmi3Int64)ipar_val[i];
    }
    if (parse_assign(argv[9], one, oneval) != 1) {
        fprintf(stderr, "BAD must be vr=value\n");
        return 2;
    }
    bad_vr = one[0];
    bad_val = oneval[0];
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    if (nx > 0)
        rc = version == 2 ? run2me(lib, argv[3], cycles, steps, nx)
                          : run3me(lib, argv[3], cycles, steps, nx);
    else
        rc = version == 2 ? run2(lib, argv[3], cycles, steps) : run3(lib, argv[3], cycles, steps);
    dlclose(lib);
    printf("%s: FMI %d %s, %d cycles x %d steps, %d log messages, %d unexpected statuses\n",
           argv[1], version, nx > 0 ? "Model Exchange" : "Co-Simulation", cycles, steps,
           n_messages, failures);
    return rc || failures ? 1 : 0;
}
