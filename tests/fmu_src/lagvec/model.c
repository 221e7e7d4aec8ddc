/* Two independent first-order lags  tau_i * dy_i/dt = u_i - y_i  (legcosim test FMU for
 * vector ports). Exact zero-order hold: y_i(t+h) = u_i + (y_i - u_i) exp(-h / tau_i).
 * The outputs start at their start values (initial="exact").
 */
#include <math.h>

#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_initialize(ModelInstance *m) {
    if (!(V(tau_1) > 0.0) || !(V(tau_2) > 0.0)) {
        logError(m, "time constants tau[1] = %g and tau[2] = %g must be > 0", V(tau_1), V(tau_2));
        return Error;
    }
    return OK;
}

Status model_do_step(ModelInstance *m, double h) {
    V(y_1) = V(u_1) + (V(y_1) - V(u_1)) * exp(-h / V(tau_1));
    V(y_2) = V(u_2) + (V(y_2) - V(u_2)) * exp(-h / V(tau_2));
    return OK;
}
