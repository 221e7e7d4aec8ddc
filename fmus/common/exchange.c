/* legcosim FMU glue: the version-independent part of Model Exchange (see model.h), built
 * only into FMUs whose fmu.yaml names continuous states (config.h defines MODEL_EXCHANGE,
 * NUMBER_OF_STATES and FIRST_DERIVATIVE_VR). The model has no event indicators and no
 * discrete states: event mode only passes through (newDiscreteStates / updateDiscreteStates
 * report nothing to do, and no next time event). The glue's step mode is Model Exchange's
 * continuous-time mode.
 */
#include <math.h>

#include "model.h"

static Status bad(ModelInstance *m, const char *function, const char *what, size_t n,
                  size_t want) {
    logError(m, "%s: %s %zu, this FMU has %zu", function, what, n, want);
    m->state = StateError;
    return Error;
}

Status instance_set_time(ModelInstance *m, double t) {
    if (!isfinite(t)) {
        logError(m, "setTime: time must be finite, got %g", t);
        m->state = StateError;
        return Error;
    }
    m->time = t;
    m->v[0] = t;
    return OK;
}

Status instance_set_states(ModelInstance *m, const char *function, const double x[],
                           size_t nx) {
    size_t i;
    if (nx != NUMBER_OF_STATES || !x) return bad(m, function, "nx =", nx, NUMBER_OF_STATES);
    for (i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            logError(m, "%s: state %zu is %g (not finite)", function, i + 1, x[i]);
            m->state = StateError;
            return Error;
        }
    }
    model_set_states(m, x);
    return OK;
}

Status instance_get_states(ModelInstance *m, const char *function, double x[], size_t nx) {
    if (nx != NUMBER_OF_STATES || !x) return bad(m, function, "nx =", nx, NUMBER_OF_STATES);
    model_get_states(m, x);
    return OK;
}

Status instance_get_derivatives(ModelInstance *m, const char *function, double dx[],
                                size_t nx) {
    size_t i;
    Status s;
    if (nx != NUMBER_OF_STATES || !dx) return bad(m, function, "nx =", nx, NUMBER_OF_STATES);
    s = model_derivatives(m, dx);
    if (s > Warning) {
        m->state = StateError;
        return s;
    }
    for (i = 0; i < nx; i++) m->v[FIRST_DERIVATIVE_VR + i] = dx[i];  /* der(...) variables */
    return s;
}

Status instance_update_derivatives(ModelInstance *m) {
    double dx[NUMBER_OF_STATES];
    return instance_get_derivatives(m, "getReal (derivatives)", dx, NUMBER_OF_STATES);
}

Status instance_get_nominals(ModelInstance *m, const char *function, double x[], size_t nx) {
    size_t i;
    if (nx != NUMBER_OF_STATES || !x) return bad(m, function, "nx =", nx, NUMBER_OF_STATES);
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return OK;
}

Status instance_get_indicators(ModelInstance *m, const char *function, size_t nz) {
    return nz == 0 ? OK : bad(m, function, "number of event indicators", nz, 0);
}

Status instance_enter_event_mode(ModelInstance *m) {
    m->state = StateEventMode;
    return OK;
}

Status instance_enter_continuous_time_mode(ModelInstance *m) {
    m->state = StateStepMode;
    return OK;
}

void instance_no_discrete_states(bool *need, bool *terminate, bool *nominals, bool *values,
                                 bool *next_defined, double *next_time) {
    if (need) *need = false;
    if (terminate) *terminate = false;
    if (nominals) *nominals = false;
    if (values) *values = false;
    if (next_defined) *next_defined = false;
    if (next_time) *next_time = 0.0;
}
