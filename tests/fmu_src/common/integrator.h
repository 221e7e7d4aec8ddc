/* The integrator dy/dt = u of the fault test FMUs faulty_step and faulty_native (each
 * misbehaves on purpose from t_fail on): no model data, y(0) = y0, and the exact step for u
 * held over [t, t+h], y(t+h) = y(t) + u h. The FMU builder copies this folder's headers into
 * the sources of every FMU built from tests/fmu_src; the model.c that includes it defines
 * model_do_step.
 */
#ifndef INTEGRATOR_H
#define INTEGRATOR_H

#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_initialize(ModelInstance *m) {
    V(y) = V(y0);
    return OK;
}

/* the step that does not misbehave */
static Status integrate(ModelInstance *m, double h) {
    V(y) += V(u) * h;
    return OK;
}

/* the step that starts at t_fail (within half a step) misbehaves */
static int failing_step(const ModelInstance *m, double h) {
    return m->time + 0.5 * h >= V(t_fail);
}

#endif
