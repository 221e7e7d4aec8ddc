/* Mechanical part of a DC motor (legcosim test FMU): J dw/dt = tau - b w, dphi/dt = w.
 *
 * Exact zero-order-hold step with tau held over [t, t+h], a = exp(-b h / J):
 *     w(t+h)   = w_eq + (w(t) - w_eq) a,                 w_eq = tau / b
 *     phi(t+h) = phi(t) + w_eq h + (w(t) - w_eq) (J / b) (1 - a).
 * The outputs omega = w and angle = phi depend on the states only.
 */
#include <math.h>

#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

static void derived(ModelInstance *m) {
    V(der_phi) = V(w);
    V(der_w) = (V(tau) - V(b) * V(w)) / V(J);
    V(omega) = V(w);
    V(angle) = V(phi);
}

Status model_initialize(ModelInstance *m) {
    static const ParameterCheck checks[] = {{VR_J, "J", 1}, {VR_b, "b", 1}};
    if (check_parameters(m, "motor_mech", checks, 2) != OK) return Error;
    derived(m);
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    double weq = V(tau) / V(b), a = exp(-V(b) * h / V(J));
    V(phi) += weq * h + (V(w) - weq) * (V(J) / V(b)) * (1.0 - a);
    V(w) = weq + (V(w) - weq) * a;
    derived(m);
    return OK;
}
