/* Integrator  dy/dt = u  with a faulty second output (legcosim fault-handling test FMU).
 *
 * y(t+h) = y(t) + u h (exact for u held over the step); z = y at every output time
 * t < t_bad - h/2 (t < t_bad for the initial output), and from then on z = NaN (kind 0),
 * +Inf (kind 1) or -Inf (kind 2). Every call returns OK: the FMU does not notice, the
 * importer has to.
 */
#include <math.h>

#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

static double bad_value(ModelInstance *m) {
    if (V(kind) >= 1.5) return -HUGE_VAL;
    if (V(kind) >= 0.5) return HUGE_VAL;
    return NAN;
}

Status model_initialize(ModelInstance *m) {
    V(y) = 0.0;
    V(z) = m->time >= V(t_bad) ? bad_value(m) : V(y);
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    V(y) += V(u) * h;
    V(z) = V(y);
    if (m->time + h >= V(t_bad) - 0.5 * h) V(z) = bad_value(m);
    return OK;
}
