/* y = k u in direct feedthrough (legcosim test FMU): model_outputs runs before every get in
 * step mode, so y follows the input set at the same communication point. */
#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_outputs(ModelInstance *m) {
    V(y) = V(k) * V(u);
    return OK;
}

Status model_initialize(ModelInstance *m) {
    return model_outputs(m);
}

Status model_do_step(ModelInstance *m, double h) {
    (void)h;
    return model_outputs(m);
}
