/* First-order lag  tau * dy/dt = u - y  (legcosim test FMU).
 *
 * Exact zero-order-hold discretisation: with u held constant over [t, t+h],
 *     y(t+h) = u + (y(t) - u) * exp(-h / tau).
 * exp(-h/tau) is cached for the last step size.
 */
#include <math.h>

#include "model.h"

struct ModelData {
    double h;   /* step size of the cached factor (0: none) */
    double a;   /* exp(-h / tau) */
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_initialize(ModelInstance *m) {
    struct ModelData *d = (struct ModelData *)m->data;
    static const ParameterCheck checks[] = {{VR_tau, "tau", 1}};
    if (check_parameters(m, "lag", checks, 1) != OK) return Error;
    d->h = 0.0;
    V(y) = V(y0);
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    struct ModelData *d = (struct ModelData *)m->data;
    if (h != d->h) {
        d->h = h;
        d->a = exp(-h / V(tau));
    }
    V(y) = V(u) + (V(y) - V(u)) * d->a;
    return OK;
}
