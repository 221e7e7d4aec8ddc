/* leg_plant: the rigid two-link leg, D(q) qdd + C(q, qd) qd + g(q) = tau + J^T F - b qd,
 * integrated with classic RK4 (n_sub sub-steps per communication step, inputs held).
 * The C twin of the Python block `leg_plant` (blocks/leg/plant.py, constants from
 * blocks/leg/dynamics.py and kinematics.py): the same IEEE-754 double operations in the same
 * order (the build uses -ffp-contract=off, no fused multiply-add), so the two agree to
 * rounding. D, C, g are Eq. 3.13 (stance) and the corrected Eq. 3.16-3.17 (swing); see
 * dynamics.py for the derivation and the thesis' typos (3.14-3.17).
 *
 * Chain constants (dynamics.chain_dynamics): stance s = 1, a = shank (m2, l2, lc2, I2),
 * b = thigh (m1, l1, lc1, I1); swing s = -1, a = thigh, b = shank. I_i = m_i (r_i^2/4 +
 * l_i^2/12) (Eq. 3.11); lc = -1 means l/2.
 *     alpha = Ia + ma lca^2 + Ib + mb (la^2 + lcb^2),  beta = mb la lcb,  delta = Ib + mb lcb^2
 *     G0 = s g (ma lca + mb la),  G1 = s g mb lcb,  sla = s la,  slb = s lb
 * f(q0, q1, w0, w1) = (w0, w1, a0, a1):
 *     d11 = alpha + 2 beta c1, d12 = delta + beta c1, h = beta s1, g1 = G1 c01
 *     Q0 = (sla c0 + slb c01) fz - (sla s0 + slb s01) fx,  Q1 = slb c01 fz - slb s01 fx
 *     r0 = tau0 + Q0 - b w0 + h (2 w0 + w1) w1 - G0 c0 - g1,  r1 = tau1 + Q1 - b w1 - h w0^2 - g1
 *     det = d11 delta - d12^2,  a0 = (delta r0 - d12 r1)/det,  a1 = (d11 r1 - d12 r0)/det
 * Swing: F is replaced by (0, 0).
 *
 * String parameters of the Python block are numeric codes: leg 0 'stance' / 1 'swing',
 * start 0 'params' / 1 'reference' (q, qd start at the inputs q_init, qd_init set in
 * initialization mode; ModelStructure/InitialUnknowns declares the dependency).
 */
#include <math.h>

#include "model.h"

struct ModelData {
    double sla, slb, alpha, beta, delta, G0, G1, b;
    int use_force, n_sub;
    double x[4];
};

const size_t modelDataSize = sizeof(struct ModelData);

#define D ((struct ModelData *)m->data)

Status model_initialize(ModelInstance *m) {
    struct ModelData *d = D;
    double lc1, lc2, I1, I2, s, ma, la, lca, Ia, mb, lb, lcb, Ib;
    static const ParameterCheck checks[] = {
        {VR_m1, "m1", 1}, {VR_m2, "m2", 1}, {VR_l1, "l1", 1}, {VR_l2, "l2", 1},
        {VR_r1, "r1", 0}, {VR_r2, "r2", 0}, {VR_g, "g", 0}, {VR_damping, "damping", 0}};
    if (check_parameters(m, "leg_plant", checks, sizeof(checks) / sizeof(checks[0])) != OK)
        return Error;
    if (!(V(lc1) >= 0.0 || V(lc1) == -1.0) || !(V(lc2) >= 0.0 || V(lc2) == -1.0)) {
        logError(m, "leg_plant: lc1 = %g, lc2 = %g: each must be >= 0, or -1 for half the "
                    "link length", V(lc1), V(lc2));
        return Error;
    }
    if (!(V(leg) == 0.0 || V(leg) == 1.0) || !(V(start) == 0.0 || V(start) == 1.0)) {
        logError(m, "leg_plant: leg (0 stance, 1 swing) and start (0 params, 1 reference) are "
                    "codes 0 or 1; got leg = %g, start = %g", V(leg), V(start));
        return Error;
    }
    if (!(V(n_sub) >= 1.0 && V(n_sub) <= 1e6 && V(n_sub) == floor(V(n_sub)))) {
        logError(m, "leg_plant: n_sub = %g must be an integer >= 1", V(n_sub));
        return Error;
    }
    /* Links (kinematics.Links) and chain_dynamics */
    lc1 = V(lc1) == -1.0 ? 0.5 * V(l1) : V(lc1);
    lc2 = V(lc2) == -1.0 ? 0.5 * V(l2) : V(lc2);
    I1 = V(m1) * (V(r1) * V(r1) / 4.0 + V(l1) * V(l1) / 12.0);
    I2 = V(m2) * (V(r2) * V(r2) / 4.0 + V(l2) * V(l2) / 12.0);
    if (V(leg) == 0.0) {
        s = 1.0;
        ma = V(m2); la = V(l2); lca = lc2; Ia = I2;
        mb = V(m1); lb = V(l1); lcb = lc1; Ib = I1;
    } else {
        s = -1.0;
        ma = V(m1); la = V(l1); lca = lc1; Ia = I1;
        mb = V(m2); lb = V(l2); lcb = lc2; Ib = I2;
    }
    d->alpha = Ia + ma * lca * lca + Ib + mb * (la * la + lcb * lcb);
    d->beta = mb * la * lcb;
    d->delta = Ib + mb * lcb * lcb;
    d->G0 = s * V(g) * (ma * lca + mb * la);
    d->G1 = s * V(g) * mb * lcb;
    d->sla = s * la;
    d->slb = s * lb;
    d->b = V(damping);
    d->use_force = V(leg) == 0.0;
    d->n_sub = (int)V(n_sub);
    if (V(start) == 1.0) {
        d->x[0] = V(q_init_1); d->x[1] = V(q_init_2);
        d->x[2] = V(qd_init_1); d->x[3] = V(qd_init_2);
    } else {
        d->x[0] = V(q0_1); d->x[1] = V(q0_2);
        d->x[2] = V(qd0_1); d->x[3] = V(qd0_2);
    }
    V(q_1) = d->x[0]; V(q_2) = d->x[1];
    V(qd_1) = d->x[2]; V(qd_2) = d->x[3];
    return OK;
}

/* plant.deriv: (w0, w1, a0, a1) */
static void deriv(const struct ModelData *c, double q0, double q1, double w0, double w1,
                  double tau0, double tau1, double fx, double fz, double out[4]) {
    double c0 = cos(q0), s0 = sin(q0), c01 = cos(q0 + q1), s01 = sin(q0 + q1);
    double c1 = cos(q1), s1 = sin(q1);
    double d11 = c->alpha + 2.0 * c->beta * c1;
    double d12 = c->delta + c->beta * c1;
    double h = c->beta * s1;
    double g1 = c->G1 * c01;
    double Q0 = (c->sla * c0 + c->slb * c01) * fz - (c->sla * s0 + c->slb * s01) * fx;
    double Q1 = c->slb * c01 * fz - c->slb * s01 * fx;
    double r0 = tau0 + Q0 - c->b * w0 + h * (2.0 * w0 + w1) * w1 - c->G0 * c0 - g1;
    double r1 = tau1 + Q1 - c->b * w1 - h * w0 * w0 - g1;
    double det = d11 * c->delta - d12 * d12;
    out[0] = w0;
    out[1] = w1;
    out[2] = (c->delta * r0 - d12 * r1) / det;
    out[3] = (d11 * r1 - d12 * r0) / det;
}

Status model_do_step(ModelInstance *m, double dt) {
    struct ModelData *d = D;
    double q0 = d->x[0], q1 = d->x[1], w0 = d->x[2], w1 = d->x[3];
    double t0 = V(tau_1), t1 = V(tau_2), fx, fz;
    double h = dt / d->n_sub, hh = 0.5 * h, h6 = h / 6.0;
    double k1[4], k2[4], k3[4], k4[4];
    int n;
    if (d->use_force) {
        fx = V(F_1);
        fz = V(F_2);
    } else {
        fx = fz = 0.0;
    }
    for (n = 0; n < d->n_sub; n++) {
        deriv(d, q0, q1, w0, w1, t0, t1, fx, fz, k1);
        deriv(d, q0 + hh * k1[0], q1 + hh * k1[1], w0 + hh * k1[2], w1 + hh * k1[3],
              t0, t1, fx, fz, k2);
        deriv(d, q0 + hh * k2[0], q1 + hh * k2[1], w0 + hh * k2[2], w1 + hh * k2[3],
              t0, t1, fx, fz, k3);
        deriv(d, q0 + h * k3[0], q1 + h * k3[1], w0 + h * k3[2], w1 + h * k3[3],
              t0, t1, fx, fz, k4);
        q0 = q0 + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
        q1 = q1 + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
        w0 = w0 + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]);
        w1 = w1 + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]);
    }
    if (!(isfinite(q0) && isfinite(q1) && isfinite(w0) && isfinite(w1))) {
        logError(m, "leg_plant: the state became non-finite at t = %g", m->time + dt);
        return Error;
    }
    d->x[0] = q0; d->x[1] = q1; d->x[2] = w0; d->x[3] = w1;
    V(q_1) = q0; V(q_2) = q1;
    V(qd_1) = w0; V(qd_2) = w1;
    return OK;
}

#ifdef MODEL_EXCHANGE
/* Model Exchange (fmu.yaml: states q[1], q[2], qd[1], qd[2]): the importer's solver
 * integrates f of plant.deriv above, with the inputs as they are set (no RK4 here). */
void model_get_states(ModelInstance *m, double x[]) {
    int i;
    for (i = 0; i < 4; i++) x[i] = D->x[i];
}

void model_set_states(ModelInstance *m, const double x[]) {
    int i;
    for (i = 0; i < 4; i++) D->x[i] = x[i];
    V(q_1) = x[0]; V(q_2) = x[1];
    V(qd_1) = x[2]; V(qd_2) = x[3];
}

Status model_derivatives(ModelInstance *m, double dx[]) {
    struct ModelData *d = D;
    double fx = d->use_force ? V(F_1) : 0.0, fz = d->use_force ? V(F_2) : 0.0;
    deriv(d, d->x[0], d->x[1], d->x[2], d->x[3], V(tau_1), V(tau_2), fx, fz, dx);
    if (!(isfinite(dx[0]) && isfinite(dx[1]) && isfinite(dx[2]) && isfinite(dx[3]))) {
        logError(m, "leg_plant: the derivatives became non-finite at t = %g", m->time);
        return Error;
    }
    return OK;
}
#endif
