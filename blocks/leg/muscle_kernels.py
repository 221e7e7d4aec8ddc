"""The kernels of the muscle blocks (``blocks.leg.muscle``): ``muscle_reference`` (and
``muscle_reference_cc``, the same functions) and ``muscle_force``, as plain functions over the
arrays p, s, u, y (``blocks.kernel``), with the layouts of their p and s, and the pelvis
balance of the stance hip wires. One pair of functions per block type serves every instance:
the leg, ``bi``, ``hip``, ``extensor_sign``, the start and the co-contraction are numbers in p
(flags 1.0/0.0, the wire count, per-wire moment arms and roles), and the functions loop over
the wires. The equations are the blocks' (their class docstrings); the functions keep the
IEEE operations and their order of the blocks' earlier kernel text, bit for bit.
"""
from __future__ import annotations

import math


def _balance_sum(c, hb, k, z):
    """sum_w hb_w max(0, c_w + k hb_w z) (summed in wire order)."""
    g = 0.0
    for i in range(len(c)):
        v = c[i] + k * hb[i] * z
        g += hb[i] * (v if v > 0.0 else 0.0)
    return g


def pelvis_balance(c, hb, k):
    """The z with sum_w hb_w max(0, c_w + k hb_w z) = 0 (k > 0, hb_w = +-1): the pelvis
    balance of the stance hip wires. The sum is nondecreasing and piecewise linear in z, so
    the root is found exactly between its breakpoints z_w = -c_w / (k hb_w): lo_z, the
    largest breakpoint where the sum is <= 0, and hi_z, the smallest where it is >= 0 (a tie
    of equal breakpoints: the later wire for lo_z, the earlier for hi_z, as an ascending
    stable sort of the breakpoints would give); where the sum is zero on an interval (every
    wire slack) the z of that interval closest to 0 is returned. Plain float arithmetic over
    sequences (lists, tuples, arrays; a kernel helper of ``muscle_force``, which passes
    tuples of four)."""
    lo_z = -math.inf                           # g <= 0 on (-inf, lo_z], g >= 0 on [hi_z, inf)
    hi_z = math.inf
    for i in range(len(c)):
        p = -c[i] / (k * hb[i])
        gv = _balance_sum(c, hb, k, p)
        if gv <= 0.0 and p >= lo_z:
            lo_z = p
        if gv >= 0.0 and p < hi_z:
            hi_z = p
    if lo_z >= hi_z:                           # g == 0 on [hi_z, lo_z]
        return min(max(0.0, hi_z), lo_z)
    # g is linear between lo_z and hi_z (or beyond the last breakpoint on one side)
    if lo_z == -math.inf:                      # root left of every breakpoint
        z1 = hi_z - 1.0
        z2 = hi_z
    elif hi_z == math.inf:                     # root right of every breakpoint
        z1 = lo_z
        z2 = lo_z + 1.0
    else:
        z1 = lo_z
        z2 = hi_z
    g1 = _balance_sum(c, hb, k, z1)
    g2 = _balance_sum(c, hb, k, z2)
    if g2 == g1:
        return min(max(0.0, z1), z2)
    return z1 - g1 * (z2 - z1) / (g2 - g1)


# -- muscle_reference: the layout of p and s ---------------------------------------------
# flags and constants (MuscleReference.pack), then RW_STRIDE numbers per wire from R_WIRES
(R_N, R_NT, R_BI, R_UNI, R_HIP, R_ESNEG, R_STEADY, R_CC, R_PRE_TAU, R_INV_R, R_F_PRE, R_K,
 R_QZ0, R_QZ1, R_P00, R_P01, R_P10, R_P11, R_G0, R_G1, R_WIRES) = range(21)
RW_A0, RW_A1, RW_SRC, RW_HOW, RW_MASK, RW_STRIDE = range(6)  # per wire, from R_WIRES + w*5
R_FIRST, R_DX = 0, 1                    # s: first, dx_w at R_DX + w, dx'_w at R_DX + n + w
# the processed torques of reference_torques, in its tuple's order
R_T0, R_T1, R_T2M, R_T3, R_T4, R_T2 = range(6)


def reference_torques(p, u):
    """The torques the wires serve, from T = u[0:3] (u[0:5] with ``hip``): the Eq. 3.23 fold
    (always without ``bi``; for the stance e5 when T5 < 0), the e5 pretension taken off both
    monoarticular torques, and the sign of ``extensor_sign = -1``. Returns the tuple
    ``(T0, T1, T2m, T3, T4, T2)`` (``R_T0`` ...; T2m is T2 signed like the pairs, T2 the
    unilateral e5's)."""
    T0 = u[0]
    T1 = u[1]
    T2 = u[2]
    T3 = 0.0
    T4 = 0.0
    if p[R_HIP] != 0.0:
        T3 = u[3]
        T4 = u[4]
    if p[R_BI] == 0.0:
        T0 += T2
        T1 += T2
        T2 = 0.0
    elif p[R_UNI] != 0.0:
        if T2 < 0.0:
            T0 += T2
            T1 += T2
            T2 = 0.0
    T0 -= p[R_PRE_TAU]
    T1 -= p[R_PRE_TAU]
    if p[R_ESNEG] != 0.0:
        T0 = -T0
        T1 = -T1
        T2m = -T2
        T3 = -T3
        T4 = -T4
    else:
        T2m = T2
    return (T0, T1, T2m, T3, T4, T2)


def reference_cc(p, u):
    """The co-contraction tension max(c, 0) (input c after T, q_ref, qd_ref; 0 without it)."""
    if p[R_CC] == 0.0:
        return 0.0
    c = u[int(p[R_NT]) + 4]
    return c if c > 0.0 else 0.0


def reference_tension(p, tv, w, cc):
    """f_ref of wire w (the class docstring's tensions) from the processed torques ``tv``:
    e = max(T, 0)/r_j + f_pre (extensor), f = max(-T, 0)/r_j + f_pre (flexor),
    e5 = T5/r_j + f_pre (unilateral); plus ``cc`` on a co-contracted (paired) wire."""
    b = R_WIRES + RW_STRIDE * w
    Tn = tv[int(p[b + RW_SRC])]
    how = p[b + RW_HOW]
    if how > 0.0:
        f = (Tn if Tn > 0.0 else 0.0) * p[R_INV_R] + p[R_F_PRE]
    elif how < 0.0:
        f = (-Tn if Tn < 0.0 else 0.0) * p[R_INV_R] + p[R_F_PRE]
    else:
        f = Tn * p[R_INV_R] + p[R_F_PRE]
    if p[b + RW_MASK] != 0.0:
        f = f + cc
    return f


def reference_start(p, s, tv, cc):
    """At the first call: the filter at rest at dx_w = f_ref_w/K with ``steady_start``
    (else it stays at dx = 0)."""
    if s[R_FIRST] != 0.0:
        s[R_FIRST] = 0.0
        if p[R_STEADY] != 0.0:
            n = int(p[R_N])
            for w in range(n):
                s[R_DX + w] = reference_tension(p, tv, w, cc) / p[R_K]
                s[R_DX + n + w] = 0.0


def reference_outputs(p, s, u, y, t):
    """x_ref, v_ref, f_ref (each n wide; the class docstring)::

        f_ref_w = tensions(T)_w (+ max(c, 0) on paired wires, muscle_reference_cc)
        x_ref_w = a_w . (q_ref - q_zero) + dx_w             (Eq. 3.45/3.46)
        v_ref_w = a_w . qd_ref + dx'_w
    """
    n = int(p[R_N])
    nT = int(p[R_NT])
    tv = reference_torques(p, u)
    cc = reference_cc(p, u)
    reference_start(p, s, tv, cc)
    q0 = u[nT] - p[R_QZ0]
    q1 = u[nT + 1] - p[R_QZ1]
    w0 = u[nT + 2]
    w1 = u[nT + 3]
    for w in range(n):
        b = R_WIRES + RW_STRIDE * w
        a0 = p[b + RW_A0]
        a1 = p[b + RW_A1]
        y[w] = a0 * q0 + a1 * q1 + s[R_DX + w]
        y[n + w] = a0 * w0 + a1 * w1 + s[R_DX + n + w]
        y[2 * n + w] = reference_tension(p, tv, w, cc)


def reference_update(p, s, u, t):
    """The muscle filter of Eq. 3.44, exact ZOH of f_ref over the sample, per wire::

        (dx, dx')_{k+1} = Phi (dx, dx')_k + Gam f_ref_k
    """
    n = int(p[R_N])
    tv = reference_torques(p, u)
    cc = reference_cc(p, u)
    reference_start(p, s, tv, cc)
    for w in range(n):
        f = reference_tension(p, tv, w, cc)
        dx = s[R_DX + w]
        dxd = s[R_DX + n + w]
        s[R_DX + w] = p[R_P00] * dx + p[R_P01] * dxd + p[R_G0] * f
        s[R_DX + n + w] = p[R_P10] * dx + p[R_P11] * dxd + p[R_G1] * f


# -- muscle_force: the layout of p and s -------------------------------------------------
# then the moment arms a_w0, a_w1 at F_A + 2 w, F_A + 2 w + 1
F_N, F_N0, F_HIP, F_K, F_B, F_QZ0, F_QZ1, F_RJ, F_DT, F_HB, F_A = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 13
F_BETA, F_RATE = 0, 1                   # s (hip only): beta, beta'


def force_pull(p, u, w, n, c0, c1):
    """K x_w + B v_w - a_w . c of wire w: K dx + B dx' before the clip (c = K (q - q_zero)
    + B qd)."""
    K = p[F_K]
    B = p[F_B]
    return K * u[w] + B * u[n + w] - p[F_A + 2 * w] * c0 - p[F_A + 2 * w + 1] * c1


def force_outputs(p, s, u, y, t):
    """f (n), tau (2), load (n) of the class docstring::

        c   = K (q - q_zero) + B qd
        f_w = max(0, K x_w + B v_w - a_w . c)          (= max(0, K dx + B dx'))
        tau = sum_w a_w f_w,   load = -f               (Eq. 3.1-3.3, in wire order)

    With ``hip`` the last four wires' pre-clip forces get kb hb_w (kb = K r_j beta if B > 0,
    else 0), the balance z = pelvis_balance(cw, hb, kz) (kz = B r_j if B > 0, else K r_j) is
    stored (beta' = z if B > 0, else beta = z and beta' = 0), and f_w = max(0, cw_w + kz hb_w z).
    """
    n = int(p[F_N])
    n0 = int(p[F_N0])
    K = p[F_K]
    B = p[F_B]
    c0 = K * (u[2 * n] - p[F_QZ0]) + B * u[2 * n + 2]
    c1 = K * (u[2 * n + 1] - p[F_QZ1]) + B * u[2 * n + 3]
    t0 = 0.0
    t1 = 0.0
    for w in range(n0):
        f = force_pull(p, u, w, n, c0, c1)
        if f < 0.0:
            f = 0.0
        t0 += p[F_A + 2 * w] * f
        t1 += p[F_A + 2 * w + 1] * f
        y[w] = f
        y[n + 2 + w] = -f
    if p[F_HIP] != 0.0:
        # pre-clip forces of e1 f1 e3 f3 at beta (and beta' = 0), then the pelvis balance
        r = p[F_RJ]
        kb = K * r * s[F_BETA] if B > 0.0 else 0.0        # B = 0: z is beta itself
        kz = B * r if B > 0.0 else K * r
        hb = (p[F_HB], p[F_HB + 1], p[F_HB + 2], p[F_HB + 3])
        cw = (force_pull(p, u, n0, n, c0, c1) + kb * hb[0],
              force_pull(p, u, n0 + 1, n, c0, c1) + kb * hb[1],
              force_pull(p, u, n0 + 2, n, c0, c1) + kb * hb[2],
              force_pull(p, u, n0 + 3, n, c0, c1) + kb * hb[3])
        z = pelvis_balance(cw, hb, kz)
        if B > 0.0:
            s[F_RATE] = z
        else:
            s[F_BETA] = z
            s[F_RATE] = 0.0
        for j in range(4):
            w = n0 + j
            f = cw[j] + kz * hb[j] * z
            if f < 0.0:
                f = 0.0
            t0 += p[F_A + 2 * w] * f
            t1 += p[F_A + 2 * w + 1] * f
            y[w] = f
            y[n + 2 + w] = -f
    y[n] = t0
    y[n + 1] = t1


def force_update(p, s, u, t):
    """With ``hip`` and B > 0: beta += dt beta' (the pelvis relaxes to its balance);
    nothing otherwise."""
    if p[F_HIP] != 0.0 and p[F_B] > 0.0:
        s[F_BETA] += p[F_DT] * s[F_RATE]
