/* types3: a hand-written FMI 3.0 co-simulation FMU for the legcosim tests (see
 * modelDescription.xml). Self-contained: no FMI headers, no shared glue.
 *
 * Per step of size dt from t (inputs held):
 *   y[i]  += gain * s * u[i] * dt          s = +1 (mode add) / -1 (mode sub), i < n
 *   count += 1
 *   total  = i8 + u8 + i16 + u16 + i32 + u32 + i64 + u64 + count      (Int64 arithmetic)
 *   nb = !b,  e_out = e,  f_out = f * gain (Float32 arithmetic)
 *   h     -= drop * dt; when h would fall to <= 0, h = 0 and terminateSimulation = true
 *            (with earlyReturnAllowed also earlyReturn = true and lastSuccessfulTime = the
 *            crossing; otherwise the step is complete). Parameter on_zero changes what the
 *            crossing does: 0 as above, 1 fmi3Discard without terminateSimulation,
 *            2 earlyReturn = true without terminateSimulation (even when not allowed)
 * info = 100 strlen(label) + size(blob), msg = "label=<label>".
 * The structural parameter n may only be set in Configuration Mode (as in the Modelica
 * Reference FMUs); other parameters in Instantiated; h (initial="exact") too.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
#define NMAX 16

typedef enum { OK = 0, Warning, Discard, Error, Fatal } St;
typedef void (*LogFn)(void *env, int status, const char *category, const char *message);
enum { Instantiated, Configuration, Initialization, Step, Terminated };

typedef struct {
    int state;
    bool earlyAllowed;
    void *env;
    LogFn log;
    double time;
    uint64_t n;
    float gain;
    int64_t mode;
    char label[64];
    uint8_t blob[64];
    size_t blob_size;
    double drop;
    double u[NMAX];
    int8_t on_zero;
    int8_t i8; uint8_t u8; int16_t i16; uint16_t u16;
    int32_t i32; uint32_t u32; int64_t i64; uint64_t u64;
    bool b;
    int64_t e;
    float f;
    double y[NMAX];
    int64_t total;
    uint64_t count;
    bool nb;
    int64_t e_out;
    float f_out;
    double h;
    uint32_t info;
    char msg[96];
} Inst;

static void logf_(Inst *c, int status, const char *text) {
    if (c->log) c->log(c->env, status, status >= Error ? "logStatusError" : "logEvents", text);
}

static St fail(Inst *c, const char *text) { logf_(c, Error, text); return Error; }

static void defaults(Inst *c) {
    c->on_zero = 0;
    c->n = 3; c->gain = 2.0f; c->mode = 1; strcpy(c->label, "abc");
    c->blob[0] = 1; c->blob[1] = 2; c->blob_size = 2; c->drop = 1.0;
    memset(c->u, 0, sizeof c->u); c->i8 = 0; c->u8 = 0; c->i16 = 0; c->u16 = 0; c->i32 = 0;
    c->u32 = 0; c->i64 = 0; c->u64 = 0; c->b = false; c->e = 1; c->f = 0.0f;
    c->h = 1.0; c->time = 0.0;
}

static void init_outputs(Inst *c) {
    memset(c->y, 0, sizeof c->y);
    c->total = 0; c->count = 0; c->nb = false; c->e_out = 1; c->f_out = 0.0f;
    c->info = (uint32_t)(100 * strlen(c->label) + c->blob_size);
    snprintf(c->msg, sizeof c->msg, "label=%s", c->label);
}

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *res,
        bool visible, bool loggingOn, bool eventModeUsed, bool earlyReturnAllowed,
        const unsigned int req[], size_t nreq, void *env, LogFn log, void *intermediate) {
    (void)name; (void)res; (void)visible; (void)loggingOn; (void)eventModeUsed;
    (void)req; (void)nreq; (void)intermediate;
    if (!token || strcmp(token, "{6f1c1a52-3c55-4c3b-9d6b-1b0f3a2e7a31}") != 0) return NULL;
    Inst *c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->env = env; c->log = log; c->state = Instantiated; c->earlyAllowed = earlyReturnAllowed;
    defaults(c);
    return c;
}

EXPORT void fmi3FreeInstance(void *p) { free(p); }

EXPORT St fmi3EnterConfigurationMode(void *p) {
    Inst *c = p;
    if (c->state != Instantiated) return fail(c, "EnterConfigurationMode: wrong state");
    c->state = Configuration; return OK;
}
EXPORT St fmi3ExitConfigurationMode(void *p) {
    Inst *c = p;
    if (c->state != Configuration) return fail(c, "ExitConfigurationMode: wrong state");
    c->state = Instantiated; return OK;
}
EXPORT St fmi3EnterInitializationMode(void *p, bool tolDef, double tol, double start,
                                      bool stopDef, double stop) {
    Inst *c = p; (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (c->state != Instantiated) return fail(c, "EnterInitializationMode: wrong state");
    c->time = start; c->state = Initialization; return OK;
}
EXPORT St fmi3ExitInitializationMode(void *p) {
    Inst *c = p;
    if (c->state != Initialization) return fail(c, "ExitInitializationMode: wrong state");
    init_outputs(c); c->state = Step; return OK;
}
EXPORT St fmi3Terminate(void *p) { ((Inst *)p)->state = Terminated; return OK; }
EXPORT St fmi3Reset(void *p) {
    Inst *c = p; defaults(c); c->state = Instantiated; return OK;
}
EXPORT St fmi3SetDebugLogging(void *p, bool on, size_t n, const char *const cat[]) {
    (void)p; (void)on; (void)n; (void)cat; return OK;
}

/* settable before initialisation: parameters and h (exact); inputs always */
static St can_set(Inst *c, unsigned vr) {
    if (vr == 1) return c->state == Configuration ? OK
        : fail(c, "n is a structural parameter: set it in Configuration Mode");
    if (vr >= 2 && vr <= 7) return c->state == Instantiated ? OK
        : fail(c, "parameters can only be set before initialisation");
    if (vr >= 10 && vr <= 21) return OK;
    if (vr == 36) return c->state == Instantiated ? OK
        : fail(c, "h can only be set before initialisation");
    return fail(c, "variable cannot be set");
}

#define GETTER(NAME, T, BODY) \
EXPORT St fmi3Get##NAME(void *p, const unsigned vr[], size_t nvr, T v[], size_t nv) { \
    Inst *c = p; size_t k = 0; (void)nv; \
    for (size_t i = 0; i < nvr; i++) { switch (vr[i]) { BODY \
        default: return fail(c, "Get" #NAME ": unknown value reference"); } } \
    return OK; }
#define SETTER(NAME, T, BODY) \
EXPORT St fmi3Set##NAME(void *p, const unsigned vr[], size_t nvr, const T v[], size_t nv) { \
    Inst *c = p; size_t k = 0; (void)nv; \
    for (size_t i = 0; i < nvr; i++) { if (can_set(c, vr[i]) != OK) return Error; \
        switch (vr[i]) { BODY \
        default: return fail(c, "Set" #NAME ": unknown value reference"); } } \
    return OK; }

GETTER(Float64, double,
    case 0: v[k++] = c->time; break;
    case 6: v[k++] = c->drop; break;
    case 10: for (uint64_t j = 0; j < c->n; j++) v[k++] = c->u[j]; break;
    case 30: for (uint64_t j = 0; j < c->n; j++) v[k++] = c->y[j]; break;
    case 36: v[k++] = c->h; break;)
SETTER(Float64, double,
    case 6: c->drop = v[k++]; break;
    case 10: for (uint64_t j = 0; j < c->n; j++) c->u[j] = v[k++]; break;
    case 36: c->h = v[k++]; break;)
GETTER(Float32, float,
    case 2: v[k++] = c->gain; break;
    case 21: v[k++] = c->f; break;
    case 35: v[k++] = c->f_out; break;)
SETTER(Float32, float,
    case 2: c->gain = v[k++]; break;
    case 21: c->f = v[k++]; break;)
GETTER(Int8, int8_t, case 7: v[k++] = c->on_zero; break; case 11: v[k++] = c->i8; break;)
SETTER(Int8, int8_t, case 7: c->on_zero = v[k++]; break; case 11: c->i8 = v[k++]; break;)
GETTER(UInt8, uint8_t, case 12: v[k++] = c->u8; break;)
SETTER(UInt8, uint8_t, case 12: c->u8 = v[k++]; break;)
GETTER(Int16, int16_t, case 13: v[k++] = c->i16; break;)
SETTER(Int16, int16_t, case 13: c->i16 = v[k++]; break;)
GETTER(UInt16, uint16_t, case 14: v[k++] = c->u16; break;)
SETTER(UInt16, uint16_t, case 14: c->u16 = v[k++]; break;)
GETTER(Int32, int32_t, case 15: v[k++] = c->i32; break;)
SETTER(Int32, int32_t, case 15: c->i32 = v[k++]; break;)
GETTER(UInt32, uint32_t, case 16: v[k++] = c->u32; break; case 37: v[k++] = c->info; break;)
SETTER(UInt32, uint32_t, case 16: c->u32 = v[k++]; break;)
GETTER(Int64, int64_t,
    case 3: v[k++] = c->mode; break;
    case 17: v[k++] = c->i64; break;
    case 20: v[k++] = c->e; break;
    case 31: v[k++] = c->total; break;
    case 34: v[k++] = c->e_out; break;)
SETTER(Int64, int64_t,
    case 3: if (v[k] != 1 && v[k] != 2) return fail(c, "mode must be 1 or 2");
            c->mode = v[k++]; break;
    case 17: c->i64 = v[k++]; break;
    case 20: if (v[k] != 1 && v[k] != 2) return fail(c, "e must be 1 or 2");
             c->e = v[k++]; break;)
GETTER(UInt64, uint64_t,
    case 1: v[k++] = c->n; break;
    case 18: v[k++] = c->u64; break;
    case 32: v[k++] = c->count; break;)
SETTER(UInt64, uint64_t,
    case 1: if (v[k] < 1 || v[k] > NMAX) return fail(c, "n must be in 1..16");
            c->n = v[k++]; break;
    case 18: c->u64 = v[k++]; break;)
GETTER(Boolean, bool, case 19: v[k++] = c->b; break; case 33: v[k++] = c->nb; break;)
SETTER(Boolean, bool, case 19: c->b = v[k++]; break;)
GETTER(String, const char *, case 4: v[k++] = c->label; break; case 38: v[k++] = c->msg; break;)
SETTER(String, char *const,
    case 4: if (strlen(v[k]) >= sizeof c->label) return fail(c, "label too long");
            strcpy(c->label, v[k++]); break;)

EXPORT St fmi3GetBinary(void *p, const unsigned vr[], size_t nvr, size_t sizes[],
                        const uint8_t *v[], size_t nv) {
    Inst *c = p; (void)nv;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 5) return fail(c, "GetBinary: unknown value reference");
        sizes[i] = c->blob_size; v[i] = c->blob;
    }
    return OK;
}
EXPORT St fmi3SetBinary(void *p, const unsigned vr[], size_t nvr, const size_t sizes[],
                        const uint8_t *const v[], size_t nv) {
    Inst *c = p; (void)nv;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 5) return fail(c, "SetBinary: unknown value reference");
        if (can_set(c, vr[i]) != OK) return Error;
        if (sizes[i] > sizeof c->blob) return fail(c, "blob too long");
        memcpy(c->blob, v[i], sizes[i]); c->blob_size = sizes[i];
    }
    return OK;
}

EXPORT St fmi3DoStep(void *p, double t, double dt, bool noSetPrior, bool *eventNeeded,
                     bool *terminate, bool *early, double *lastTime) {
    Inst *c = p; (void)noSetPrior;
    *eventNeeded = false; *terminate = false; *early = false; *lastTime = t + dt;
    if (c->state != Step) return fail(c, "DoStep: not in step mode");
    double s = c->mode == 1 ? 1.0 : -1.0;
    double hdt = dt;
    if (c->drop > 0.0 && c->h - c->drop * dt <= 0.0) {  /* the crossing ends the step */
        hdt = c->h / c->drop;
        if (c->on_zero == 1) {  /* discard the step, no request to stop */
            *lastTime = t + hdt;
            logf_(c, OK, "h reached 0: step discarded");
            return Discard;
        }
        if (c->on_zero == 2) {  /* return early without asking to stop */
            *early = true; *lastTime = t + hdt;
            c->h = 0.0; c->time = t + hdt;
            return OK;
        }
        *terminate = true;
        if (c->earlyAllowed && hdt < dt) { *early = true; *lastTime = t + hdt; }
    }
    for (uint64_t j = 0; j < c->n; j++) c->y[j] += (double)c->gain * s * c->u[j] * dt;
    c->count += 1;
    c->total = (int64_t)c->i8 + c->u8 + c->i16 + c->u16 + c->i32 + (int64_t)c->u32 + c->i64
        + (int64_t)c->u64 + (int64_t)c->count;
    c->nb = !c->b; c->e_out = c->e; c->f_out = c->f * c->gain;
    if (*terminate) {
        char text[128];
        c->h = 0.0;
        snprintf(text, sizeof text, "h reached 0 at t = %.6g: stop", t + hdt);
        logf_(c, OK, text);
    } else {
        c->h -= c->drop * dt;
    }
    c->time = t + dt;
    return OK;
}

/* the rest of the FMI 3.0 API: not used by co-simulation without event mode */
#define UNSUPPORTED(NAME) EXPORT int NAME(void) { return Error; }
UNSUPPORTED(fmi3InstantiateModelExchange)
UNSUPPORTED(fmi3InstantiateScheduledExecution)
UNSUPPORTED(fmi3ActivateModelPartition)
UNSUPPORTED(fmi3CompletedIntegratorStep)
UNSUPPORTED(fmi3DeserializeFMUState)
UNSUPPORTED(fmi3EnterContinuousTimeMode)
UNSUPPORTED(fmi3EnterEventMode)
UNSUPPORTED(fmi3EnterStepMode)
UNSUPPORTED(fmi3EvaluateDiscreteStates)
UNSUPPORTED(fmi3FreeFMUState)
UNSUPPORTED(fmi3GetAdjointDerivative)
UNSUPPORTED(fmi3GetClock)
UNSUPPORTED(fmi3GetContinuousStateDerivatives)
UNSUPPORTED(fmi3GetContinuousStates)
UNSUPPORTED(fmi3GetDirectionalDerivative)
UNSUPPORTED(fmi3GetEventIndicators)
UNSUPPORTED(fmi3GetFMUState)
UNSUPPORTED(fmi3GetIntervalDecimal)
UNSUPPORTED(fmi3GetIntervalFraction)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates)
UNSUPPORTED(fmi3GetNumberOfContinuousStates)
UNSUPPORTED(fmi3GetNumberOfEventIndicators)
UNSUPPORTED(fmi3GetNumberOfVariableDependencies)
UNSUPPORTED(fmi3GetOutputDerivatives)
UNSUPPORTED(fmi3GetShiftDecimal)
UNSUPPORTED(fmi3GetShiftFraction)
UNSUPPORTED(fmi3GetVariableDependencies)
UNSUPPORTED(fmi3SerializeFMUState)
UNSUPPORTED(fmi3SerializedFMUStateSize)
UNSUPPORTED(fmi3SetClock)
UNSUPPORTED(fmi3SetContinuousStates)
UNSUPPORTED(fmi3SetFMUState)
UNSUPPORTED(fmi3SetIntervalDecimal)
UNSUPPORTED(fmi3SetIntervalFraction)
UNSUPPORTED(fmi3SetShiftDecimal)
UNSUPPORTED(fmi3SetShiftFraction)
UNSUPPORTED(fmi3SetTime)
UNSUPPORTED(fmi3UpdateDiscreteStates)
