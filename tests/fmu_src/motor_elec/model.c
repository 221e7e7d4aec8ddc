/* Electrical part of a DC motor (legcosim test FMU): L di/dt = v - R i - k w.
 *
 * Exact zero-order-hold step with v and w held over [t, t+h]:
 *     i(t+h) = i_eq + (i(t) - i_eq) exp(-R h / L),   i_eq = (v - k w) / R.
 * The outputs tau = k i and I = i depend on the state only; der_i on the inputs too.
 */
#include <math.h>

#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

static void derived(ModelInstance *m) {
    V(der_i) = (V(v) - V(R) * V(i) - V(k) * V(w)) / V(L);
    V(tau) = V(k) * V(i);
    V(I) = V(i);
}

Status model_initialize(ModelInstance *m) {
    static const ParameterCheck checks[] = {{VR_R, "R", 1}, {VR_L, "L", 1}};
    if (check_parameters(m, "motor_elec", checks, 2) != OK) return Error;
    derived(m);
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    double ieq = (V(v) - V(k) * V(w)) / V(R);
    V(i) = ieq + (V(i) - ieq) * exp(-V(R) * h / V(L));
    derived(m);
    return OK;
}
