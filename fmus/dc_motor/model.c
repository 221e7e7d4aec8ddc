/* dc_motor: Maxon RE40 DC motor with transmission, position PD + disturbance observer,
 * current loop and 24 V / 5 A limits (thesis Sec. 3.4.3-3.4.4, Fig. 3.10, Fig. 3.11,
 * App. B). The C twin of the Python block `dc_motor` (blocks/leg/motor.py): its docstring is
 * the specification and this file repeats it operation for operation (same IEEE-754 double
 * operations in the same order; the build uses -ffp-contract=off).
 *
 * Plant (Eq. 3.47 with the external torque of Eq. B.1; corrected sign convention: tau_ex is
 * the torque the load exerts on the motor, signed like theta), motor side, z = (theta, omega, i):
 *     J theta'' + b theta' = Kt i + tau_ex,   L i' + R i = V - Ke theta'
 *     z' = A z + B (V, tau_ex),  A = [[0,1,0],[0,-b/J,Kt/J],[0,-Ke/L,-R/L]],
 *                                B = [[0,0],[0,1/J],[1/L,0]]
 * Exact ZOH over the communication step h: [[Phi, Gam], [0, I]] = expm([[A, B], [0, 0]] h)
 * (expm.h: scaling and squaring, Taylor core); Phi[:,0] = e1 by structure. Recomputed
 * whenever h changes (variable communication steps are allowed).
 * Transmission: x = ratio theta, v = ratio omega, tau_ex = ratio load.
 * Constants: Kp = wp^2, Kd = 2 zeta wp, ag = exp(-g_dob h), ae = exp(-R h/L),
 *     Kc = R (ae - exp(-wc h)) / (1 - ae)  (sampled current-loop pole at exp(-wc h)).
 * Step (position mode; see motor.py for the full listing):
 *     tau_hat = w + g Jn om;  r = ref/ratio (r_prev = r at the first step)
 *     a_star = Kp (r - th) + Kd ((r - r_prev)/h - om)
 *     i_ref = clamp((Jn a_star - tau_hat)/Ktn  [dob]  or  Jn a_star/Ktn, +-i_max)
 *     V = clamp(R i_ref + Ke om + Kc (i_ref - i), +-V_max)   (voltage mode: V = clamp(ref))
 *     hard current limit: if the predicted i[k+1] leaves +-i_max, V lands it on the limit
 *     w = ag w + (1 - ag)(-Ktn i - g Jn om);  (th, om, i) = exact ZOH step
 * start = 1 ('reference'): at initialisation th = ref/ratio (ref is read in initialization
 * mode: ModelStructure/InitialUnknowns declares x's dependency on it); the first step starts
 * in static equilibrium under its load: i = clamp(-ratio load/Kt, +-i_max), w = -Ktn i.
 *
 * String/bool parameters of the Python block are numeric codes here: start 0 'x0' /
 * 1 'reference', mode 0 'position' / 1 'voltage', dob 1 true / 0 false. Jn = 0 / Ktn = 0
 * stand for the Python default None (= J / Kt).
 */
#include <math.h>

#include "expm.h"
#include "model.h"

struct ModelData {
    /* discretisation for the step size h (h = 0: not computed yet) */
    double h;
    double p01, p02, p11, p12, p21, p22, g0V, g0T, g1V, g1T, g2V, g2T;
    double ag, one_m_ag, Kc, inv_dt;
    /* constants independent of h */
    double Kp, Kd, gJn, Jn, Ktn, inv_ratio;
    int position, reference, dob;
    /* state */
    double th, om, i, w, Vl, rprev;
    int first;
};

const size_t modelDataSize = sizeof(struct ModelData);

#define D ((struct ModelData *)m->data)

static int is_code(double x) { return x == 0.0 || x == 1.0; }

Status model_initialize(ModelInstance *m) {
    struct ModelData *d = D;
    static const ParameterCheck checks[] = {
        {VR_J, "J", 1}, {VR_b, "b", 0}, {VR_Kt, "Kt", 1}, {VR_Ke, "Ke", 1}, {VR_L, "L", 1},
        {VR_R, "R", 1}, {VR_Jn, "Jn", 0}, {VR_Ktn, "Ktn", 0}, {VR_ratio, "ratio", 1},
        {VR_wp, "wp", 1}, {VR_zeta, "zeta", 1}, {VR_g_dob, "g_dob", 1}, {VR_wc, "wc", 1},
        {VR_V_max, "V_max", 1}, {VR_i_max, "i_max", 1}};
    if (check_parameters(m, "dc_motor", checks, sizeof(checks) / sizeof(checks[0])) != OK)
        return Error;
    if (!is_code(V(start)) || !is_code(V(dob)) || !is_code(V(mode))) {
        logError(m, "dc_motor: start, dob and mode are codes 0 or 1 (start = %g, dob = %g, "
                    "mode = %g)", V(start), V(dob), V(mode));
        return Error;
    }
    if (V(start) == 1.0 && V(mode) != 0.0) {
        logError(m, "dc_motor: start = 1 (reference) needs mode = 0 (position)");
        return Error;
    }
    d->Jn = V(Jn) == 0.0 ? V(J) : V(Jn);
    d->Ktn = V(Ktn) == 0.0 ? V(Kt) : V(Ktn);
    d->Kp = V(wp) * V(wp);
    d->Kd = 2.0 * V(zeta) * V(wp);
    d->gJn = V(g_dob) * d->Jn;
    d->inv_ratio = 1.0 / V(ratio);
    d->position = V(mode) == 0.0;
    d->reference = V(start) == 1.0;
    d->dob = V(dob) == 1.0;
    d->h = 0.0;  /* discretise at the first step */
    /* initial state */
    d->th = d->reference ? V(ref) * d->inv_ratio : V(x0) / V(ratio);
    d->om = 0.0;
    d->i = 0.0;
    d->w = 0.0;
    d->Vl = 0.0;
    d->rprev = 0.0;
    d->first = 1;
    V(x) = V(ratio) * d->th;
    V(v) = V(ratio) * d->om;
    V(i) = d->i;
    V(V) = d->Vl;
    V(tau_hat) = d->w + d->gJn * d->om;
    return OK;
}

static Status discretise(ModelInstance *m, double h) {
    struct ModelData *d = D;
    double J = V(J), b = V(b), Kt = V(Kt), Ke = V(Ke), L = V(L), R = V(R), ae;
    double M[25] = {0}, E[25];
    int k;
    /* M = [[A, B], [0, 0]] h, state (theta, omega, i), inputs (V, tau_ex) */
    M[0 * 5 + 1] = 1.0;
    M[1 * 5 + 1] = -b / J;
    M[1 * 5 + 2] = Kt / J;
    M[2 * 5 + 1] = -Ke / L;
    M[2 * 5 + 2] = -R / L;
    M[1 * 5 + 4] = 1.0 / J;
    M[2 * 5 + 3] = 1.0 / L;
    for (k = 0; k < 25; k++) M[k] *= h;
    if (expm(M, E, 5) != 0) {
        logError(m, "dc_motor: matrix exponential failed for step size %g", h);
        return Error;
    }
    d->p01 = E[0 * 5 + 1]; d->p02 = E[0 * 5 + 2];
    d->p11 = E[1 * 5 + 1]; d->p12 = E[1 * 5 + 2];
    d->p21 = E[2 * 5 + 1]; d->p22 = E[2 * 5 + 2];
    d->g0V = E[0 * 5 + 3]; d->g0T = E[0 * 5 + 4];
    d->g1V = E[1 * 5 + 3]; d->g1T = E[1 * 5 + 4];
    d->g2V = E[2 * 5 + 3]; d->g2T = E[2 * 5 + 4];
    d->ag = exp(-V(g_dob) * h);
    d->one_m_ag = 1.0 - d->ag;
    ae = exp(-R * h / L);
    d->Kc = R * (ae - exp(-V(wc) * h)) / (1.0 - ae);
    d->inv_dt = 1.0 / h;
    d->h = h;
    if (!(d->g2V > 0.0)) {
        logError(m, "dc_motor: degenerate discretisation at step size %g", h);
        return Error;
    }
    return OK;
}

static double clamp(double x, double lo, double hi) {
    if (x > hi) return hi;
    if (x < lo) return lo;
    return x;
}

Status model_do_step(ModelInstance *m, double h) {
    struct ModelData *d = D;
    double th = d->th, om = d->om, i = d->i;
    double i_max = V(i_max), V_max = V(V_max), ratio = V(ratio);
    double ref = V(ref), load = V(load);
    double Vc, tau, c0, i_next;
    if (h != d->h && discretise(m, h) != OK) return Error;
    if (d->position) {
        double tau_hat = d->w + d->gJn * om;
        double r = ref * d->inv_ratio, a_star, i_ref;
        if (d->first) {
            d->rprev = r;
            d->first = 0;
            if (d->reference) {  /* static equilibrium under the first load */
                i = d->i = clamp(-ratio * load / V(Kt), -i_max, i_max);
                d->w = -d->Ktn * i;
                tau_hat = d->w;
            }
        }
        a_star = d->Kp * (r - th) + d->Kd * ((r - d->rprev) * d->inv_dt - om);
        if (d->dob)
            i_ref = (d->Jn * a_star - tau_hat) / d->Ktn;
        else
            i_ref = d->Jn * a_star / d->Ktn;
        if (i_ref > i_max) i_ref = i_max;
        else if (i_ref < -i_max) i_ref = -i_max;
        Vc = V(R) * i_ref + V(Ke) * om + d->Kc * (i_ref - i);
        d->rprev = r;
    } else {
        Vc = ref;
    }
    if (Vc > V_max) Vc = V_max;
    else if (Vc < -V_max) Vc = -V_max;
    tau = ratio * load;
    c0 = d->p21 * om + d->p22 * i + d->g2T * tau;
    i_next = c0 + d->g2V * Vc;
    if (i_next > i_max) {
        Vc = (i_max - c0) / d->g2V;
        if (Vc > V_max) Vc = V_max;
        else if (Vc < -V_max) Vc = -V_max;
    } else if (i_next < -i_max) {
        Vc = (-i_max - c0) / d->g2V;
        if (Vc > V_max) Vc = V_max;
        else if (Vc < -V_max) Vc = -V_max;
    }
    d->w = d->ag * d->w + d->one_m_ag * (-d->Ktn * i - d->gJn * om);
    d->th = th + d->p01 * om + d->p02 * i + d->g0V * Vc + d->g0T * tau;
    d->om = d->p11 * om + d->p12 * i + d->g1V * Vc + d->g1T * tau;
    d->i = c0 + d->g2V * Vc;
    d->Vl = Vc;
    V(x) = ratio * d->th;
    V(v) = ratio * d->om;
    V(i) = d->i;
    V(V) = d->Vl;
    V(tau_hat) = d->w + d->gJn * d->om;
    return OK;
}
