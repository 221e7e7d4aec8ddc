/* legcosim FMU glue: the version-independent part (state machine, variable access,
 * checks, logging, FMU state snapshots). See model.h. Layout after the Modelica
 * Reference-FMUs (BSD 2-Clause); independent implementation.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

const VariableInfo modelVariables[NUMBER_OF_VARIABLES] = MODEL_VARIABLES;

#define MAX_MESSAGE 1024

static void emit(ModelInstance *m, Status status, const char *category, const char *format,
                 va_list args) {
    char buf[MAX_MESSAGE];
    if (!m || !m->logSink) return;
    vsnprintf(buf, sizeof(buf), format, args);
    m->logSink(m, status, category, buf);
}

void logError(ModelInstance *m, const char *format, ...) {
    va_list args;
    va_start(args, format);
    emit(m, Error, "logStatusError", format, args);  /* errors are always reported */
    va_end(args);
}

void logEvent(ModelInstance *m, const char *format, ...) {
    va_list args;
    if (!m || !m->loggingOn) return;
    va_start(args, format);
    emit(m, OK, "logEvents", format, args);
    va_end(args);
}

static Status fail(ModelInstance *m) {
    m->state = StateError;
    return Error;
}

static void set_start_values(ModelInstance *m) {
    size_t i;
    for (i = 0; i < NUMBER_OF_VARIABLES; i++) m->v[i] = modelVariables[i].start;
    m->v[0] = m->time;
}

ModelInstance *instance_new(const char *instanceName, LogSink sink, void *cbLogger,
                            void *cbEnvironment, bool loggingOn) {
    ModelInstance *m = (ModelInstance *)calloc(1, sizeof(ModelInstance));
    const char *name = instanceName ? instanceName : MODEL_IDENTIFIER_STRING;
    if (!m) return NULL;
    m->data = calloc(1, modelDataSize > 0 ? modelDataSize : 1);
    m->instanceName = (char *)malloc(strlen(name) + 1);
    if (!m->data || !m->instanceName) {
        free(m->data);
        free(m->instanceName);
        free(m);
        return NULL;
    }
    strcpy(m->instanceName, name);
    m->logSink = sink;
    m->cbLogger = cbLogger;
    m->cbEnvironment = cbEnvironment;
    m->loggingOn = loggingOn;
    m->time = 0.0;
    m->state = StateInstantiated;
    m->dirty = true;
    set_start_values(m);
    return m;
}

void instance_free(ModelInstance *m) {
    if (!m) return;
    free(m->data);
    free(m->instanceName);
    free(m);
}

Status instance_reset(ModelInstance *m) {
    memset(m->data, 0, modelDataSize > 0 ? modelDataSize : 1);
    m->time = 0.0;
    m->startTime = 0.0;
    m->stopTimeDefined = false;
    m->stopTime = 0.0;
    m->state = StateInstantiated;
    m->dirty = true;
    set_start_values(m);
    return OK;
}

static const char *state_name(ModelState s) {
    switch (s) {
    case StateInstantiated: return "instantiated";
    case StateInitializationMode: return "initialization mode";
    case StateStepMode: return "step mode";
    case StateTerminated: return "terminated";
    case StateError: return "error";
    case StateEventMode: return "event mode";
    }
    return "unknown";
}

Status instance_check_state(ModelInstance *m, const char *function, int allowed) {
    if (!m) return Error;
    if (m->state & allowed) return OK;
    if (m->state == StateError) {
        logError(m, "%s: the instance is in the error state (a previous call failed); "
                    "only reset and free are allowed", function);
        return Error;
    }
    logError(m, "%s must not be called in state '%s'", function, state_name(m->state));
    return fail(m);
}

Status instance_setup(ModelInstance *m, double startTime, bool stopTimeDefined,
                      double stopTime) {
    if (!isfinite(startTime) || (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))) {
        logError(m, "illegal experiment: startTime=%g, stopTime=%g", startTime, stopTime);
        return fail(m);
    }
    m->startTime = startTime;
    m->time = startTime;
    m->v[0] = startTime;
    m->stopTimeDefined = stopTimeDefined;
    m->stopTime = stopTime;
    return OK;
}

Status instance_enter_initialization(ModelInstance *m) {
    m->state = StateInitializationMode;
    m->dirty = true;
    return OK;
}

static Status initialize(ModelInstance *m) {
    Status s = model_initialize(m);
    if (s > Warning) return fail(m);
    m->dirty = false;
    return s;
}

Status instance_exit_initialization(ModelInstance *m) {
    Status s = OK;
    if (m->dirty) s = initialize(m);
    if (s > Warning) return s;
    m->state = m->modelExchange ? StateEventMode : StateStepMode;  /* FMI: ME leaves in event mode */
    logEvent(m, "initialised at t=%g", m->time);
    return s;
}

Status instance_terminate(ModelInstance *m) {
    m->state = StateTerminated;
    return OK;
}

static const char *TYPE_NAMES[] = {"Real/Float64", "Integer/Int32/Enumeration", "Boolean"};

static Status wrong_type(ModelInstance *m, const char *function, unsigned int vr,
                         VariableType type) {
    logError(m, "%s: variable '%s' (value reference %u) is of type %s, not %s", function,
             modelVariables[vr].name, vr, TYPE_NAMES[modelVariables[vr].type],
             TYPE_NAMES[type]);
    return fail(m);
}

Status instance_get_float64(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, double value[]) {
    return instance_get_values(m, function, TypeReal, vr, nvr, value);
}

Status instance_set_float64(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, const double value[]) {
    return instance_set_values(m, function, TypeReal, vr, nvr, value);
}

Status instance_get_values(ModelInstance *m, const char *function, VariableType type,
                           const unsigned int vr[], size_t nvr, double value[]) {
    size_t i;
    if (nvr > 0 && (!vr || !value)) {
        logError(m, "%s: NULL argument", function);
        return fail(m);
    }
    if (m->state == StateInitializationMode && m->dirty) {
        Status s = initialize(m);
        if (s > Warning) return s;
    }
#if MODEL_FEEDTHROUGH
    if (m->state == StateStepMode) {  /* outputs that follow the inputs set since the step */
        Status s = model_outputs(m);
        if (s > Warning) return fail(m);
    }
#endif
#ifdef MODEL_EXCHANGE
    for (i = 0; i < nvr; i++) {  /* der(...) variables: computed for the states as they are */
        if (vr && vr[i] >= FIRST_DERIVATIVE_VR && vr[i] < FIRST_DERIVATIVE_VR + NUMBER_OF_STATES
            && !(m->state & (StateInstantiated | StateError))) {
            Status s = instance_update_derivatives(m);
            if (s > Warning) return s;
            break;
        }
    }
#endif
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= NUMBER_OF_VARIABLES) {
            logError(m, "%s: unknown value reference %u", function, vr[i]);
            return fail(m);
        }
        if (modelVariables[vr[i]].type != type) return wrong_type(m, function, vr[i], type);
        value[i] = vr[i] == 0 ? m->time : m->v[vr[i]];
    }
    return OK;
}

Status instance_set_values(ModelInstance *m, const char *function, VariableType type,
                           const unsigned int vr[], size_t nvr, const double value[]) {
    size_t i;
    if (nvr > 0 && (!vr || !value)) {
        logError(m, "%s: NULL argument", function);
        return fail(m);
    }
    for (i = 0; i < nvr; i++) {
        const VariableInfo *info;
        double x = value[i];
        if (vr[i] >= NUMBER_OF_VARIABLES) {
            logError(m, "%s: unknown value reference %u", function, vr[i]);
            return fail(m);
        }
        info = &modelVariables[vr[i]];
        if (info->type != type) return wrong_type(m, function, vr[i], type);
        if (info->causality == CausalityParameter) {
            if (!(m->state & (StateInstantiated | StateInitializationMode))) {
                logError(m, "%s: parameter '%s' is fixed and can only be set before "
                            "initialization is finished", function, info->name);
                return fail(m);
            }
        } else if (info->causality != CausalityInput) {
            logError(m, "%s: variable '%s' (value reference %u) cannot be set", function,
                     info->name, vr[i]);
            return fail(m);
        }
        if (!isfinite(x)) {
            logError(m, "%s: '%s' must be finite, got %g", function, info->name, x);
            return fail(m);
        }
        if (x < info->min || x > info->max) {
            logError(m, "%s: '%s' = %g is outside [%g, %g]", function, info->name, x,
                     info->min, info->max);
            return fail(m);
        }
        m->v[vr[i]] = x;
        /* a parameter, or an input before the end of initialization (initial outputs may
         * depend on inputs: see initialDependencies in runner/fmubuild.py), invalidates
         * the initial outputs computed so far */
        if (info->causality == CausalityParameter || !(m->state & StateStepMode))
            m->dirty = true;
    }
    return OK;
}

Status instance_no_variables(ModelInstance *m, const char *function, const char *type,
                             size_t nvr) {
    if (nvr == 0) return OK;
    logError(m, "%s: this FMU has no variables of type %s", function, type);
    return fail(m);
}

Status instance_do_step(ModelInstance *m, double t, double h) {
    Status s;
    double tol = 1e-9 * (fabs(m->time) > 1.0 ? fabs(m->time) : 1.0);
    if (m->modelExchange) {
        logError(m, "doStep: the instance was instantiated for Model Exchange");
        return fail(m);
    }
    if (!(h > 0.0) || !isfinite(h)) {
        logError(m, "doStep: communication step size must be > 0, got %g", h);
        return fail(m);
    }
    if (!isfinite(t) || fabs(t - m->time) > tol) {
        logError(m, "doStep: currentCommunicationPoint %.17g does not match the FMU time %.17g",
                 t, m->time);
        return fail(m);
    }
    if (m->stopTimeDefined && t + h > m->stopTime + tol) {
        logError(m, "doStep: step to %g would pass the stop time %g", t + h, m->stopTime);
        return fail(m);
    }
    m->time = t;  /* absorb rounding differences between importer and FMU clocks */
    s = model_do_step(m, h);
    if (s > Warning) return fail(m);
    m->time = t + h;
    m->v[0] = m->time;
    return s;
}

Status check_parameters(ModelInstance *m, const char *model, const ParameterCheck checks[],
                        size_t n) {
    size_t k;
    for (k = 0; k < n; k++) {
        double x = m->v[checks[k].vr];
        if (checks[k].strict ? !(x > 0.0) : !(x >= 0.0)) {
            logError(m, "%s: parameter '%s' = %g must be %s", model, checks[k].name, x,
                     checks[k].strict ? "> 0" : ">= 0");
            return Error;
        }
    }
    return OK;
}

Status instance_unsupported(ModelInstance *m, const char *function) {
    if (!m) return Error;
    logError(m, "%s is not supported by this FMU", function);
    return Error;  /* the instance stays usable */
}

/* ---- FMU state snapshots ------------------------------------------------------------- */

typedef struct {
    double time;
    ModelState state;
    bool dirty;
    double v[NUMBER_OF_VARIABLES];
} Snapshot;  /* followed by modelDataSize bytes */

size_t instance_state_size(void) { return sizeof(Snapshot) + modelDataSize; }

Status instance_get_state(ModelInstance *m, void **state) {
    Snapshot *s;
    if (!state) {
        logError(m, "getFMUState: NULL argument");
        return fail(m);
    }
    s = (Snapshot *)(*state ? *state : malloc(instance_state_size()));
    if (!s) {
        logError(m, "getFMUState: out of memory");
        return fail(m);
    }
    s->time = m->time;
    s->state = m->state;
    s->dirty = m->dirty;
    memcpy(s->v, m->v, sizeof(s->v));
    memcpy((unsigned char *)s + sizeof(Snapshot), m->data, modelDataSize);
    *state = s;
    return OK;
}

Status instance_set_state(ModelInstance *m, const void *state) {
    const Snapshot *s = (const Snapshot *)state;
    if (!s) {
        logError(m, "setFMUState: NULL state");
        return fail(m);
    }
    m->time = s->time;
    m->state = s->state;
    m->dirty = s->dirty;
    memcpy(m->v, s->v, sizeof(m->v));
    memcpy(m->data, (const unsigned char *)s + sizeof(Snapshot), modelDataSize);
    return OK;
}

void instance_free_state(void *state) { free(state); }

Status instance_serialize_state(ModelInstance *m, const void *state, unsigned char *buffer,
                                size_t size) {
    if (!state || !buffer || size != instance_state_size()) {
        logError(m, "serializeFMUState: bad state or buffer size %zu (expected %zu)", size,
                 instance_state_size());
        return fail(m);
    }
    memcpy(buffer, state, size);
    return OK;
}

Status instance_deserialize_state(ModelInstance *m, const unsigned char *buffer, size_t size,
                                  void **state) {
    if (!buffer || !state || size != instance_state_size()) {
        logError(m, "deserializeFMUState: bad buffer size %zu (expected %zu)", size,
                 instance_state_size());
        return fail(m);
    }
    if (!*state) *state = malloc(size);
    if (!*state) {
        logError(m, "deserializeFMUState: out of memory");
        return fail(m);
    }
    memcpy(*state, buffer, size);
    return OK;
}
