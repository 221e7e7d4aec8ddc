/* Integrator  dy/dt = u  that fails on purpose (legcosim fault-handling test FMU).
 *
 * With u held over [t, t+h] the step is exact: y(t+h) = y(t) + u h. The step that starts
 * at t >= t_fail - h/2 logs an error and returns Error (the glue then puts the instance in
 * its error state), so an importer with step h sees the failure at the communication point
 * t = t_fail when t_fail is a multiple of h.
 */
#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_initialize(ModelInstance *m) {
    V(y) = V(y0);
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    if (m->time + 0.5 * h >= V(t_fail)) {
        logError(m, "simulated fault: doStep at t = %.17g refused (t_fail = %g)", m->time,
                 V(t_fail));
        return Error;
    }
    V(y) += V(u) * h;
    return OK;
}
