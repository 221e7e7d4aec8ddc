/* ball2: a hand-written FMI 2.0 Model Exchange FMU (no co-simulation) for the legcosim tests:
 * the bouncing ball of ../common/ball.h, with a state event (the bounce), a time event (the
 * kick) and an input. Self-contained: no FMI headers, no shared glue. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../common/ball.h"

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
typedef struct {
    int newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    double nextEventTime;
} EventInfo;

enum { Instantiated, Initialization, EventMode, ContinuousTime, Terminated };

typedef struct {
    int state;
    Callbacks cb;
    Ball b;
} Inst;

static St fail(Inst *c, const char *text) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, "ball2", Error,
                                   "logStatusError", "%s", text);
    return Error;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                             const Callbacks *cb, int visible, int loggingOn) {
    (void)name; (void)res; (void)visible; (void)loggingOn;
    if (type != 0 || !guid || strcmp(guid, "{6f1d3c2e-8a4b-4e7f-9c15-3b2a7d8e4f01}") != 0)
        return NULL;  /* Model Exchange only */
    Inst *c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->cb = *cb; c->state = Instantiated;
    ball_defaults(&c->b);
    return c;
}

EXPORT void fmi2FreeInstance(void *p) { free(p); }
EXPORT St fmi2SetDebugLogging(void *p, int on, size_t n, const char *const cat[]) {
    (void)p; (void)on; (void)n; (void)cat; return OK;
}
EXPORT St fmi2SetupExperiment(void *p, int tolDef, double tol, double start, int stopDef,
                              double stop) {
    Inst *c = p; (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (c->state != Instantiated) return fail(c, "fmi2SetupExperiment: wrong state");
    c->b.r[VR_time] = start;
    return OK;
}
EXPORT St fmi2EnterInitializationMode(void *p) {
    Inst *c = p;
    if (c->state != Instantiated) return fail(c, "fmi2EnterInitializationMode: wrong state");
    c->state = Initialization;
    ball_initialize(&c->b);
    ball_derivatives(&c->b);
    return OK;
}
EXPORT St fmi2ExitInitializationMode(void *p) {
    Inst *c = p;
    if (c->state != Initialization) return fail(c, "fmi2ExitInitializationMode: wrong state");
    ball_initialize(&c->b);  /* the parameters and inputs as they are now */
    ball_derivatives(&c->b);
    c->state = EventMode;
    return OK;
}
EXPORT St fmi2Terminate(void *p) { ((Inst *)p)->state = Terminated; return OK; }
EXPORT St fmi2Reset(void *p) {
    Inst *c = p;
    c->state = Instantiated;
    ball_defaults(&c->b);
    return OK;
}

EXPORT St fmi2GetReal(void *p, const unsigned vr[], size_t n, double value[]) {
    Inst *c = p;
    size_t i;
    ball_derivatives(&c->b);
    for (i = 0; i < n; i++) {
        if (vr[i] >= VR_N) return fail(c, "fmi2GetReal: unknown value reference");
        value[i] = c->b.r[vr[i]];
    }
    return OK;
}
EXPORT St fmi2SetReal(void *p, const unsigned vr[], size_t n, const double value[]) {
    Inst *c = p;
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned k = vr[i];
        int param = (k >= VR_g && k <= VR_dv_kick) || k == VR_t_step;
        if (k != VR_a && !(param && c->state <= Initialization))
            return fail(c, "fmi2SetReal: variable cannot be set now");
        c->b.r[k] = value[i];
    }
    return OK;
}
EXPORT St fmi2GetInteger(void *p, const unsigned vr[], size_t n, int v[]) {
    (void)vr; (void)v; return n ? fail(p, "fmi2GetInteger: no Integer variables") : OK;
}
EXPORT St fmi2SetInteger(void *p, const unsigned vr[], size_t n, const int v[]) {
    (void)vr; (void)v; return n ? fail(p, "fmi2SetInteger: no Integer variables") : OK;
}
EXPORT St fmi2GetBoolean(void *p, const unsigned vr[], size_t n, int v[]) {
    (void)vr; (void)v; return n ? fail(p, "fmi2GetBoolean: no Boolean variables") : OK;
}
EXPORT St fmi2SetBoolean(void *p, const unsigned vr[], size_t n, const int v[]) {
    (void)vr; (void)v; return n ? fail(p, "fmi2SetBoolean: no Boolean variables") : OK;
}
EXPORT St fmi2GetString(void *p, const unsigned vr[], size_t n, const char *v[]) {
    (void)vr; (void)v; return n ? fail(p, "fmi2GetString: no String variables") : OK;
}
EXPORT St fmi2SetString(void *p, const unsigned vr[], size_t n, const char *const v[]) {
    (void)vr; (void)v; return n ? fail(p, "fmi2SetString: no String variables") : OK;
}

/* -- Model Exchange ------------------------------------------------------------------- */
EXPORT St fmi2EnterEventMode(void *p) {
    Inst *c = p;
    if (c->state != ContinuousTime) return fail(c, "fmi2EnterEventMode: wrong state");
    c->state = EventMode;
    return OK;
}
EXPORT St fmi2NewDiscreteStates(void *p, EventInfo *info) {
    Inst *c = p;
    int defined;
    double next;
    if (c->state != EventMode) return fail(c, "fmi2NewDiscreteStates: not in event mode");
    info->valuesOfContinuousStatesChanged = ball_event(&c->b, &defined, &next);
    info->newDiscreteStatesNeeded = 0;
    info->terminateSimulation = 0;
    info->nominalsOfContinuousStatesChanged = 0;
    info->nextEventTimeDefined = defined;
    info->nextEventTime = next;
    return OK;
}
EXPORT St fmi2EnterContinuousTimeMode(void *p) {
    Inst *c = p;
    if (c->state != EventMode) return fail(c, "fmi2EnterContinuousTimeMode: wrong state");
    c->state = ContinuousTime;
    return OK;
}
EXPORT St fmi2CompletedIntegratorStep(void *p, int noSet, int *enterEventMode, int *term) {
    (void)noSet;
    *enterEventMode = ball_step_event(&((Inst *)p)->b);
    *term = 0;
    return OK;
}
EXPORT St fmi2SetTime(void *p, double t) { ((Inst *)p)->b.r[VR_time] = t; return OK; }
EXPORT St fmi2SetContinuousStates(void *p, const double x[], size_t n) {
    Inst *c = p;
    if (n != 2) return fail(c, "fmi2SetContinuousStates: nx must be 2");
    c->b.r[VR_h] = x[0];
    c->b.r[VR_v] = x[1];
    return OK;
}
EXPORT St fmi2GetContinuousStates(void *p, double x[], size_t n) {
    Inst *c = p;
    if (n != 2) return fail(c, "fmi2GetContinuousStates: nx must be 2");
    x[0] = c->b.r[VR_h];
    x[1] = c->b.r[VR_v];
    return OK;
}
EXPORT St fmi2GetDerivatives(void *p, double dx[], size_t n) {
    Inst *c = p;
    if (n != 2) return fail(c, "fmi2GetDerivatives: nx must be 2");
    ball_derivatives(&c->b);
    dx[0] = c->b.r[VR_der_h];
    dx[1] = c->b.r[VR_der_v];
    return OK;
}
EXPORT St fmi2GetEventIndicators(void *p, double z[], size_t n) {
    Inst *c = p;
    if (n != 1) return fail(c, "fmi2GetEventIndicators: nz must be 1");
    z[0] = ball_indicator(&c->b);
    return OK;
}
EXPORT St fmi2GetNominalsOfContinuousStates(void *p, double x[], size_t n) {
    (void)p;
    size_t i;
    for (i = 0; i < n; i++) x[i] = 1.0;
    return OK;
}

/* -- not supported -------------------------------------------------------------------- */
EXPORT St fmi2GetFMUstate(void *p, void **s) { (void)s; return fail(p, "no FMU state"); }
EXPORT St fmi2SetFMUstate(void *p, void *s) { (void)s; return fail(p, "no FMU state"); }
EXPORT St fmi2FreeFMUstate(void *p, void **s) { (void)s; return fail(p, "no FMU state"); }
EXPORT St fmi2SerializedFMUstateSize(void *p, void *s, size_t *n) {
    (void)s; (void)n; return fail(p, "no FMU state");
}
EXPORT St fmi2SerializeFMUstate(void *p, void *s, char b[], size_t n) {
    (void)s; (void)b; (void)n; return fail(p, "no FMU state");
}
EXPORT St fmi2DeSerializeFMUstate(void *p, const char b[], size_t n, void **s) {
    (void)s; (void)b; (void)n; return fail(p, "no FMU state");
}
EXPORT St fmi2GetDirectionalDerivative(void *p, const unsigned a[], size_t na,
                                       const unsigned b[], size_t nb, const double dv[],
                                       double df[]) {
    (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)df;
    return fail(p, "no directional derivatives");
}
