/* The equations of the Model Exchange test FMUs ball2 (FMI 2.0) and ball3 (FMI 3.0): a ball
 * bouncing on the floor h = 0 under gravity g plus an input acceleration a, kicked upwards
 * once at a time event.
 *
 *   continuous states  h, v          h' = v,  v' = g + a      (0, 0 while the ball rests)
 *   event indicator    z = h         (1 while the ball rests)
 *   state event        h <= 0 with v < 0: v = -e v, h = 0, bounces += 1, t_bounce = time;
 *                      if then v < v_min the ball rests (h = v = 0)
 *   time event         t = t_kick: v += dv_kick (once; a resting ball starts moving again)
 *   step event         the first completedIntegratorStep at time >= t_step asks for event
 *                      mode; there t_step_event = time (the importer's first integrator
 *                      step that ends at or after t_step: with a fixed output grid, the
 *                      first grid point after it for fmpy and for legcosim alike)
 *
 * Between events the motion is a parabola, so every bounce time has a closed form (the
 * tests compute it). Shared by ball2/model.c and ball3/model.c, which wrap it in the two FMI
 * APIs. */
#ifndef LEGCOSIM_BALL_H
#define LEGCOSIM_BALL_H

enum { VR_time = 0, VR_h, VR_der_h, VR_v, VR_der_v, VR_g, VR_e, VR_v_min, VR_h0, VR_v0,
       VR_t_kick, VR_dv_kick, VR_a, VR_bounces, VR_t_bounce, VR_t_step, VR_t_step_event,
       VR_N };

typedef struct {
    double r[VR_N];      /* every variable, by value reference */
    int kicked, resting, step_pending;
} Ball;

static void ball_defaults(Ball *b) {
    int i;
    for (i = 0; i < VR_N; i++) b->r[i] = 0.0;
    b->r[VR_g] = -9.81; b->r[VR_e] = 0.7; b->r[VR_v_min] = 0.1;
    b->r[VR_h0] = 1.0; b->r[VR_v0] = 0.0; b->r[VR_t_kick] = 1.5; b->r[VR_dv_kick] = 3.0;
    b->r[VR_t_bounce] = -1.0;
    b->r[VR_t_step] = 1.995; b->r[VR_t_step_event] = -1.0;
    b->kicked = 0; b->resting = 0; b->step_pending = 0;
}

static void ball_initialize(Ball *b) {
    b->r[VR_h] = b->r[VR_h0];
    b->r[VR_v] = b->r[VR_v0];
    b->r[VR_bounces] = 0.0;
    b->r[VR_t_bounce] = -1.0;
    b->kicked = b->r[VR_time] > b->r[VR_t_kick];
    b->resting = 0;
    b->step_pending = 0;
    b->r[VR_t_step_event] = -1.0;
}

/* completedIntegratorStep: whether the importer must enter event mode now */
static int ball_step_event(Ball *b) {
    if (b->r[VR_t_step_event] < 0.0 && !b->step_pending && b->r[VR_time] >= b->r[VR_t_step])
        b->step_pending = 1;
    return b->step_pending;
}

static void ball_derivatives(Ball *b) {
    b->r[VR_der_h] = b->resting ? 0.0 : b->r[VR_v];
    b->r[VR_der_v] = b->resting ? 0.0 : b->r[VR_g] + b->r[VR_a];
}

static double ball_indicator(const Ball *b) { return b->resting ? 1.0 : b->r[VR_h]; }

/* One event iteration at the current time; returns whether the states changed. */
static int ball_event(Ball *b, int *next_defined, double *next_time) {
    int changed = 0;
    if (b->step_pending) {
        b->step_pending = 0;
        b->r[VR_t_step_event] = b->r[VR_time];
    }
    if (!b->kicked && b->r[VR_time] >= b->r[VR_t_kick]) {
        b->kicked = 1;
        b->resting = 0;
        b->r[VR_v] += b->r[VR_dv_kick];
        changed = 1;
    }
    if (!b->resting && b->r[VR_h] <= 0.0 && b->r[VR_v] < 0.0) {
        b->r[VR_h] = 0.0;
        b->r[VR_v] = -b->r[VR_e] * b->r[VR_v];
        b->r[VR_bounces] += 1.0;
        b->r[VR_t_bounce] = b->r[VR_time];
        if (b->r[VR_v] < b->r[VR_v_min]) {
            b->resting = 1;
            b->r[VR_v] = 0.0;
        }
        changed = 1;
    }
    *next_defined = !b->kicked;
    *next_time = b->kicked ? 0.0 : b->r[VR_t_kick];
    ball_derivatives(b);
    return changed;
}

#endif
