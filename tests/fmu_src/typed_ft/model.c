/* Typed direct feedthrough (legcosim test FMU): y = x n, m = n + 1, nb = !b at the same
 * communication point (model_outputs runs before every get in step mode). */
#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_outputs(ModelInstance *m) {
    V(y) = V(x) * V(n);
    V(m) = V(n) + 1.0;
    V(nb) = V(b) != 0.0 ? 0.0 : 1.0;
    return OK;
}

Status model_initialize(ModelInstance *m) {
    return model_outputs(m);
}

Status model_do_step(ModelInstance *m, double h) {
    (void)h;
    return model_outputs(m);
}
