/* A bouncing ball, h' = v, v' = g, bouncing with v -> -e v at h = 0 (the model of the test
 * FMUs ball and ball_noinit; their model.c includes it). Each step is the exact free fall
 * over [t, t+h]; a step that ends below the floor ends on it, the speed reversed and
 * multiplied by e (an event on the communication grid: what a fixed-step co-simulation FMU
 * without event location does).
 */
#ifndef LEGCOSIM_BALL_CS_H
#define LEGCOSIM_BALL_CS_H

#include "model.h"

struct ModelData {
    int unused;
};

const size_t modelDataSize = sizeof(struct ModelData);

Status model_initialize(ModelInstance *m) {
    V(h) = V(h0);
    V(v) = V(v0);
    return OK;
}

Status model_do_step(ModelInstance *m, double dt) {
    double v = V(v) + V(g) * dt;
    double h = V(h) + V(v) * dt + 0.5 * V(g) * dt * dt;
    if (h <= 0.0 && v < 0.0) {
        h = 0.0;
        v = -V(e) * v;
    }
    V(h) = h;
    V(v) = v;
    return OK;
}

#endif
