/* types2: a hand-written FMI 2.0 co-simulation FMU for the legcosim tests (see
 * modelDescription.xml). Self-contained: no FMI headers, no shared glue.
 *
 * Per step of size dt from t (inputs held):
 *   acc   += (s * k * n + x) * dt       s = +1 (mode add) / -1 (mode sub)
 *   count += 1,  nb = !b,  e_out = e,  info = strlen(label)
 *   h     -= drop * dt; when h would fall to <= 0 the step stops at the crossing (h = 0):
 *            fmi2DoStep returns fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated) is true
 *            and fmi2GetRealStatus(fmi2LastSuccessfulTime) is the crossing time; with
 *            ask_stop = false the step is only discarded (fmi2Terminated stays false).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

typedef enum { OK = 0, Warning, Discard, Error, Fatal, Pending } St;
typedef void (*Logger)(void *env, const char *name, int status, const char *category,
                       const char *message, ...);
typedef struct {
    Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void *stepFinished;
    void *componentEnvironment;
} Callbacks;

enum { Instantiated, Initialization, Step, Terminated };

typedef struct {
    int state;
    Callbacks cb;
    double time, last;
    int terminated, ask_stop, discarded;
    int k, mode;
    char label[64];
    double drop;
    int n, b, e;
    double x;
    double acc;
    int count, nb, e_out, info;
    double h;
    char msg[96];
} Inst;

static St fail(Inst *c, const char *text) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, "types2", Error,
                                   "logStatusError", "%s", text);
    return Error;
}

static void defaults(Inst *c) {
    c->k = 2; c->mode = 1; strcpy(c->label, "abc"); c->drop = 1.0;
    c->n = 0; c->b = 0; c->e = 1; c->x = 0.0; c->h = 1.0; c->time = 0.0; c->last = 0.0;
    c->terminated = 0; c->ask_stop = 1; c->discarded = 0;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                             const Callbacks *cb, int visible, int loggingOn) {
    (void)name; (void)res; (void)visible; (void)loggingOn;
    if (type != 1 || !guid || strcmp(guid, "{0b8e3f2a-5d1c-4a6e-8f3b-2c7d9e1a4b56}") != 0)
        return NULL;
    Inst *c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->cb = *cb; c->state = Instantiated;
    defaults(c);
    return c;
}

EXPORT void fmi2FreeInstance(void *p) { free(p); }
EXPORT St fmi2SetDebugLogging(void *p, int on, size_t n, const char *const cat[]) {
    (void)p; (void)on; (void)n; (void)cat; return OK;
}
EXPORT St fmi2SetupExperiment(void *p, int tolDef, double tol, double start, int stopDef,
                              double stop) {
    Inst *c = p; (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    c->time = start; return OK;
}
EXPORT St fmi2EnterInitializationMode(void *p) {
    Inst *c = p;
    if (c->state != Instantiated) return fail(c, "EnterInitializationMode: wrong state");
    c->state = Initialization; return OK;
}
EXPORT St fmi2ExitInitializationMode(void *p) {
    Inst *c = p;
    if (c->state != Initialization) return fail(c, "ExitInitializationMode: wrong state");
    c->acc = 0.0; c->count = 0; c->nb = 0; c->e_out = 1; c->info = (int)strlen(c->label);
    snprintf(c->msg, sizeof c->msg, "label=%s", c->label);
    c->state = Step; return OK;
}
EXPORT St fmi2Terminate(void *p) { ((Inst *)p)->state = Terminated; return OK; }
EXPORT St fmi2Reset(void *p) { Inst *c = p; defaults(c); c->state = Instantiated; return OK; }

static St can_set(Inst *c, unsigned vr) {
    if ((vr >= 1 && vr <= 4) || vr == 16) return c->state == Instantiated ? OK
        : fail(c, "parameters can only be set before initialisation");
    if (vr >= 5 && vr <= 8) return OK;
    if (vr == 14) return c->state == Instantiated ? OK
        : fail(c, "h can only be set before initialisation");
    return fail(c, "variable cannot be set");
}

EXPORT St fmi2GetReal(void *p, const unsigned vr[], size_t nvr, double v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) switch (vr[i]) {
        case 0: v[i] = c->time; break;
        case 4: v[i] = c->drop; break;
        case 8: v[i] = c->x; break;
        case 9: v[i] = c->acc; break;
        case 14: v[i] = c->h; break;
        default: return fail(c, "GetReal: unknown value reference");
    }
    return OK;
}
EXPORT St fmi2SetReal(void *p, const unsigned vr[], size_t nvr, const double v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) {
        if (can_set(c, vr[i]) != OK) return Error;
        switch (vr[i]) {
        case 4: c->drop = v[i]; break;
        case 8: c->x = v[i]; break;
        case 14: c->h = v[i]; break;
        default: return fail(c, "SetReal: not a Real");
        }
    }
    return OK;
}
EXPORT St fmi2GetInteger(void *p, const unsigned vr[], size_t nvr, int v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) switch (vr[i]) {
        case 1: v[i] = c->k; break;
        case 2: v[i] = c->mode; break;
        case 5: v[i] = c->n; break;
        case 7: v[i] = c->e; break;
        case 10: v[i] = c->count; break;
        case 12: v[i] = c->e_out; break;
        case 13: v[i] = c->info; break;
        default: return fail(c, "GetInteger: unknown value reference");
    }
    return OK;
}
EXPORT St fmi2SetInteger(void *p, const unsigned vr[], size_t nvr, const int v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) {
        if (can_set(c, vr[i]) != OK) return Error;
        switch (vr[i]) {
        case 1: c->k = v[i]; break;
        case 2: if (v[i] != 1 && v[i] != 2) return fail(c, "mode must be 1 or 2");
                c->mode = v[i]; break;
        case 5: c->n = v[i]; break;
        case 7: if (v[i] != 1 && v[i] != 2) return fail(c, "e must be 1 or 2");
                c->e = v[i]; break;
        default: return fail(c, "SetInteger: not an Integer");
        }
    }
    return OK;
}
EXPORT St fmi2GetBoolean(void *p, const unsigned vr[], size_t nvr, int v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) switch (vr[i]) {
        case 6: v[i] = c->b; break;
        case 11: v[i] = c->nb; break;
        case 16: v[i] = c->ask_stop; break;
        default: return fail(c, "GetBoolean: unknown value reference");
    }
    return OK;
}
EXPORT St fmi2SetBoolean(void *p, const unsigned vr[], size_t nvr, const int v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) {
        if (can_set(c, vr[i]) != OK) return Error;
        if (vr[i] == 16) { c->ask_stop = v[i] != 0; continue; }
        if (vr[i] != 6) return fail(c, "SetBoolean: not a Boolean");
        c->b = v[i] != 0;
    }
    return OK;
}
EXPORT St fmi2GetString(void *p, const unsigned vr[], size_t nvr, const char *v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) switch (vr[i]) {
        case 3: v[i] = c->label; break;
        case 15: v[i] = c->msg; break;
        default: return fail(c, "GetString: unknown value reference");
    }
    return OK;
}
EXPORT St fmi2SetString(void *p, const unsigned vr[], size_t nvr, const char *const v[]) {
    Inst *c = p;
    for (size_t i = 0; i < nvr; i++) {
        if (can_set(c, vr[i]) != OK) return Error;
        if (vr[i] != 3) return fail(c, "SetString: not a String");
        if (strlen(v[i]) >= sizeof c->label) return fail(c, "label too long");
        strcpy(c->label, v[i]);
    }
    return OK;
}

EXPORT St fmi2DoStep(void *p, double t, double dt, int noSetPrior) {
    Inst *c = p; (void)noSetPrior;
    if (c->state != Step || c->terminated || c->discarded)
        return fail(c, "DoStep: not in step mode");
    double s = c->mode == 1 ? 1.0 : -1.0;
    c->acc += (s * c->k * c->n + c->x) * dt;
    c->count += 1; c->nb = !c->b; c->e_out = c->e;
    if (c->drop > 0.0 && c->h - c->drop * dt <= 0.0) {
        c->last = t + c->h / c->drop;
        c->h = 0.0;
        c->terminated = c->ask_stop;
        c->discarded = !c->ask_stop;
        c->time = c->last;
        if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, "types2", OK, "logEvents",
                                       c->ask_stop ? "h reached 0 at t = %.6g: stop"
                                       : "h reached 0 at t = %.6g: step discarded", c->last);
        return Discard;
    }
    c->h -= c->drop * dt;
    c->time = c->last = t + dt;
    return OK;
}

EXPORT St fmi2GetBooleanStatus(void *p, int kind, int *value) {
    Inst *c = p;
    if (kind != 3) return Discard;  /* fmi2Terminated */
    *value = c->terminated; return OK;
}
EXPORT St fmi2GetRealStatus(void *p, int kind, double *value) {
    Inst *c = p;
    if (kind != 2) return Discard;  /* fmi2LastSuccessfulTime */
    *value = c->last; return OK;
}

/* the rest of the FMI 2.0 co-simulation API: not provided */
#define UNSUPPORTED(NAME) EXPORT int NAME(void) { return Error; }
UNSUPPORTED(fmi2CancelStep)
UNSUPPORTED(fmi2DeSerializeFMUstate)
UNSUPPORTED(fmi2FreeFMUstate)
UNSUPPORTED(fmi2GetDirectionalDerivative)
UNSUPPORTED(fmi2GetFMUstate)
UNSUPPORTED(fmi2GetIntegerStatus)
UNSUPPORTED(fmi2GetRealOutputDerivatives)
UNSUPPORTED(fmi2GetStatus)
UNSUPPORTED(fmi2GetStringStatus)
UNSUPPORTED(fmi2SerializeFMUstate)
UNSUPPORTED(fmi2SerializedFMUstateSize)
UNSUPPORTED(fmi2SetFMUstate)
UNSUPPORTED(fmi2SetRealInputDerivatives)
