/* Undamped harmonic oscillator  x'' = -omega^2 x + a  (legcosim test FMU).
 *
 * Exact zero-order-hold discretisation: with a held constant over [t, t+h] the equilibrium
 * is xe = a / omega^2 and, with c = cos(omega h), s = sin(omega h),
 *     x(t+h) = xe + (x - xe) c + (v / omega) s
 *     v(t+h) = -(x - xe) omega s + v c
 * which keeps (x - xe)^2 + (v / omega)^2 constant. c and s are cached for the last h.
 */
#include <math.h>

#include "model.h"

struct ModelData {
    double h, c, s;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_initialize(ModelInstance *m) {
    struct ModelData *d = (struct ModelData *)m->data;
    static const ParameterCheck checks[] = {{VR_omega, "omega", 1}};
    if (check_parameters(m, "oscillator", checks, 1) != OK) return Error;
    d->h = 0.0;
    V(x) = V(x0);
    V(v) = V(v0);
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    struct ModelData *d = (struct ModelData *)m->data;
    const double w = V(omega);
    double xe, dx, v;
    if (h != d->h) {
        d->h = h;
        d->c = cos(w * h);
        d->s = sin(w * h);
    }
    xe = V(a) / (w * w);
    dx = V(x) - xe;
    v = V(v);
    V(x) = xe + dx * d->c + v / w * d->s;
    V(v) = -dx * w * d->s + v * d->c;
    return OK;
}
