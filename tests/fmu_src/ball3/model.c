/* ball3: a hand-written FMI 3.0 Model Exchange FMU (no co-simulation) for the legcosim tests:
 * the bouncing ball of ../common/ball.h, with a state event (the bounce), a time event (the
 * kick) and an input. Self-contained: no FMI headers, no shared glue. */
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../common/ball.h"

#define EXPORT __attribute__((visibility("default")))

typedef enum { OK = 0, Warning, Discard, Error, Fatal } St;
typedef void (*LogMessage)(void *env, int status, const char *category, const char *message);
typedef unsigned int VR;

enum { Instantiated, Initialization, EventMode, ContinuousTime, Terminated };

typedef struct {
    int state;
    void *env;
    LogMessage log;
    Ball b;
} Inst;

static St fail(Inst *c, const char *text) {
    if (c->log) c->log(c->env, Error, "logStatusError", text);
    return Error;
}

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT void *fmi3InstantiateModelExchange(const char *name, const char *token,
                                          const char *res, bool visible, bool loggingOn,
                                          void *env, LogMessage log) {
    (void)name; (void)res; (void)visible; (void)loggingOn;
    if (!token || strcmp(token, "{9a2c4e6b-1d3f-4b5a-8c7e-0f2d4b6a8c13}") != 0) return NULL;
    Inst *c = calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->env = env; c->log = log; c->state = Instantiated;
    ball_defaults(&c->b);
    return c;
}

EXPORT void fmi3FreeInstance(void *p) { free(p); }
EXPORT St fmi3SetDebugLogging(void *p, bool on, size_t n, const char *const cat[]) {
    (void)p; (void)on; (void)n; (void)cat; return OK;
}
EXPORT St fmi3EnterInitializationMode(void *p, bool tolDef, double tol, double start,
                                      bool stopDef, double stop) {
    Inst *c = p; (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (c->state != Instantiated) return fail(c, "fmi3EnterInitializationMode: wrong state");
    c->b.r[VR_time] = start;
    c->state = Initialization;
    ball_initialize(&c->b);
    ball_derivatives(&c->b);
    return OK;
}
EXPORT St fmi3ExitInitializationMode(void *p) {
    Inst *c = p;
    if (c->state != Initialization) return fail(c, "fmi3ExitInitializationMode: wrong state");
    ball_initialize(&c->b);  /* the parameters and inputs as they are now */
    ball_derivatives(&c->b);
    c->state = EventMode;
    return OK;
}
EXPORT St fmi3Terminate(void *p) { ((Inst *)p)->state = Terminated; return OK; }
EXPORT St fmi3Reset(void *p) {
    Inst *c = p;
    c->state = Instantiated;
    ball_defaults(&c->b);
    return OK;
}

EXPORT St fmi3GetFloat64(void *p, const VR vr[], size_t n, double value[], size_t nv) {
    Inst *c = p;
    size_t i;
    if (nv != n) return fail(c, "fmi3GetFloat64: scalar variables only");
    ball_derivatives(&c->b);
    for (i = 0; i < n; i++) {
        if (vr[i] >= VR_N) return fail(c, "fmi3GetFloat64: unknown value reference");
        value[i] = c->b.r[vr[i]];
    }
    return OK;
}
EXPORT St fmi3SetFloat64(void *p, const VR vr[], size_t n, const double value[], size_t nv) {
    Inst *c = p;
    size_t i;
    if (nv != n) return fail(c, "fmi3SetFloat64: scalar variables only");
    for (i = 0; i < n; i++) {
        unsigned k = vr[i];
        int param = (k >= VR_g && k <= VR_dv_kick) || k == VR_t_step;
        if (k != VR_a && !(param && c->state <= Initialization))
            return fail(c, "fmi3SetFloat64: variable cannot be set now");
        c->b.r[k] = value[i];
    }
    return OK;
}

/* -- Model Exchange ------------------------------------------------------------------- */
EXPORT St fmi3EnterEventMode(void *p) {
    Inst *c = p;
    if (c->state != ContinuousTime) return fail(c, "fmi3EnterEventMode: wrong state");
    c->state = EventMode;
    return OK;
}
EXPORT St fmi3UpdateDiscreteStates(void *p, bool *needUpdate, bool *term, bool *nominals,
                                   bool *values, bool *nextDefined, double *nextTime) {
    Inst *c = p;
    int defined;
    double next;
    if (c->state != EventMode) return fail(c, "fmi3UpdateDiscreteStates: not in event mode");
    *values = ball_event(&c->b, &defined, &next) != 0;
    *needUpdate = false;
    *term = false;
    *nominals = false;
    *nextDefined = defined != 0;
    *nextTime = next;
    return OK;
}
EXPORT St fmi3EnterContinuousTimeMode(void *p) {
    Inst *c = p;
    if (c->state != EventMode) return fail(c, "fmi3EnterContinuousTimeMode: wrong state");
    c->state = ContinuousTime;
    return OK;
}
EXPORT St fmi3CompletedIntegratorStep(void *p, bool noSet, bool *enterEventMode, bool *term) {
    (void)noSet;
    *enterEventMode = ball_step_event(&((Inst *)p)->b) != 0;
    *term = false;
    return OK;
}
EXPORT St fmi3SetTime(void *p, double t) { ((Inst *)p)->b.r[VR_time] = t; return OK; }
EXPORT St fmi3SetContinuousStates(void *p, const double x[], size_t n) {
    Inst *c = p;
    if (n != 2) return fail(c, "fmi3SetContinuousStates: nx must be 2");
    c->b.r[VR_h] = x[0];
    c->b.r[VR_v] = x[1];
    return OK;
}
EXPORT St fmi3GetContinuousStates(void *p, double x[], size_t n) {
    Inst *c = p;
    if (n != 2) return fail(c, "fmi3GetContinuousStates: nx must be 2");
    x[0] = c->b.r[VR_h];
    x[1] = c->b.r[VR_v];
    return OK;
}
EXPORT St fmi3GetContinuousStateDerivatives(void *p, double dx[], size_t n) {
    Inst *c = p;
    if (n != 2) return fail(c, "fmi3GetContinuousStateDerivatives: nx must be 2");
    ball_derivatives(&c->b);
    dx[0] = c->b.r[VR_der_h];
    dx[1] = c->b.r[VR_der_v];
    return OK;
}
EXPORT St fmi3GetEventIndicators(void *p, double z[], size_t n) {
    Inst *c = p;
    if (n != 1) return fail(c, "fmi3GetEventIndicators: nz must be 1");
    z[0] = ball_indicator(&c->b);
    return OK;
}
EXPORT St fmi3GetNominalsOfContinuousStates(void *p, double x[], size_t n) {
    (void)p;
    size_t i;
    for (i = 0; i < n; i++) x[i] = 1.0;
    return OK;
}
EXPORT St fmi3GetNumberOfEventIndicators(void *p, size_t *n) { (void)p; *n = 1; return OK; }
EXPORT St fmi3GetNumberOfContinuousStates(void *p, size_t *n) { (void)p; *n = 2; return OK; }

/* -- the rest of the FMI 3.0 API, which fmpy loads: not supported (Error) ------------------ */
#define UNSUPPORTED(f) \
    EXPORT St f(void *p, ...) { return p ? fail(p, #f " is not supported") : Error; }
UNSUPPORTED(fmi3ActivateModelPartition)
UNSUPPORTED(fmi3DeserializeFMUState)
UNSUPPORTED(fmi3DoStep)
UNSUPPORTED(fmi3EnterConfigurationMode)
UNSUPPORTED(fmi3EnterStepMode)
UNSUPPORTED(fmi3EvaluateDiscreteStates)
UNSUPPORTED(fmi3ExitConfigurationMode)
UNSUPPORTED(fmi3FreeFMUState)
UNSUPPORTED(fmi3GetAdjointDerivative)
UNSUPPORTED(fmi3GetBinary)
UNSUPPORTED(fmi3GetBoolean)
UNSUPPORTED(fmi3GetClock)
UNSUPPORTED(fmi3GetDirectionalDerivative)
UNSUPPORTED(fmi3GetFMUState)
UNSUPPORTED(fmi3GetFloat32)
UNSUPPORTED(fmi3GetInt16)
UNSUPPORTED(fmi3GetInt32)
UNSUPPORTED(fmi3GetInt64)
UNSUPPORTED(fmi3GetInt8)
UNSUPPORTED(fmi3GetIntervalDecimal)
UNSUPPORTED(fmi3GetIntervalFraction)
UNSUPPORTED(fmi3GetNumberOfVariableDependencies)
UNSUPPORTED(fmi3GetOutputDerivatives)
UNSUPPORTED(fmi3GetShiftDecimal)
UNSUPPORTED(fmi3GetShiftFraction)
UNSUPPORTED(fmi3GetString)
UNSUPPORTED(fmi3GetUInt16)
UNSUPPORTED(fmi3GetUInt32)
UNSUPPORTED(fmi3GetUInt64)
UNSUPPORTED(fmi3GetUInt8)
UNSUPPORTED(fmi3GetVariableDependencies)
UNSUPPORTED(fmi3SerializeFMUState)
UNSUPPORTED(fmi3SerializedFMUStateSize)
UNSUPPORTED(fmi3SetBinary)
UNSUPPORTED(fmi3SetBoolean)
UNSUPPORTED(fmi3SetClock)
UNSUPPORTED(fmi3SetFMUState)
UNSUPPORTED(fmi3SetFloat32)
UNSUPPORTED(fmi3SetInt16)
UNSUPPORTED(fmi3SetInt32)
UNSUPPORTED(fmi3SetInt64)
UNSUPPORTED(fmi3SetInt8)
UNSUPPORTED(fmi3SetIntervalDecimal)
UNSUPPORTED(fmi3SetIntervalFraction)
UNSUPPORTED(fmi3SetShiftDecimal)
UNSUPPORTED(fmi3SetShiftFraction)
UNSUPPORTED(fmi3SetString)
UNSUPPORTED(fmi3SetUInt16)
UNSUPPORTED(fmi3SetUInt32)
UNSUPPORTED(fmi3SetUInt64)
UNSUPPORTED(fmi3SetUInt8)
EXPORT void *fmi3InstantiateCoSimulation(void) { return NULL; }  /* ME only */
EXPORT void *fmi3InstantiateScheduledExecution(void) { return NULL; }
