"""Sharing two joint torques among three muscles (thesis Sec. 3.2.4, Eq. 3.18-3.25, App. A).

Vector order (``blocks.leg``): tau = [tau_fixed, tau_knee] and T = [T_fixed_mono, T_knee_mono,
T_bi] with tau[0] = T[0] + T[2], tau[1] = T[1] + T[2]; stance T = [T4, T2, T5] (tau = [tau3,
tau2], Eq. 3.18), swing T = [T1, T2, T3] (tau = [tau1, tau2], Eq. 3.3).

Weighted 2-norm allocation: minimise sum_i (T_i / M_i)^2 subject to the two joint torques.
With w_i = M_i^2 the Lagrange conditions T = W A^T lambda, A T = tau give

    S = w0 w1 + w0 w2 + w1 w2
    T0 = (tau0 w0 w1 + (tau0 - tau1) w0 w2) / S
    T1 = (tau1 w0 w1 + (tau1 - tau0) w1 w2) / S
    T2 = (tau0 w1 w2 + tau1 w0 w2) / S

which is Appendix A.5 with x = T_knee_mono, y = T_fixed_mono, z = T_bi, A.5's tau1 = knee and
tau2 = fixed joint. Eq. 3.19-3.21 as printed swap tau2 and tau3 (their T2 + T5 is tau3, which
contradicts both 3.18 and 3.22). With equal maxima (Eq. 3.22 stance, 3.25 swing):

    T0 = (2 tau0 - tau1)/3,   T1 = (2 tau1 - tau0)/3,   T2 = (tau0 + tau1)/3.

Unilateral biarticular muscle (stance e5 only pulls, T5 = e5 r_j >= 0; Eq. 3.23-3.24):
if T2 < 0 then T0 += T2, T1 += T2, T2 = 0, else unchanged. This keeps both joint torques and
is the exact optimum of the problem with the constraint T2 >= 0 (with T2 = 0 the monoarticular
torques are forced to tau, and the problem is convex).

Hip pair and hip-knee biarticular pair of the stance leg (#1, #3; ``hip_pair``, Sec. 3.3.1,
Eq. 3.30, Fig. 3.8). The stance leg's hip is not a joint of the stance plant: the pelvis
translates without rotating (the frame the swing leg's theta1 is measured in), so #1 and #3
may put no net torque on it, T1 = -T3 (Eq. 3.30). Their sum is then a pure knee torque T3.
The demand is routed as the thesis says:

    * the torque of F_parallel (Eq. 3.29-3.30, ``tau_par`` = -J^T F_parallel u: zero at the
      ankle, a knee torque) is rejected by #1, #2, #3 only; the rest, tau - tau_par, is shared
      by #2, #4, #5 (Eq. 3.22-3.24, with the Eq. 3.23 fold of a negative T5);
    * #2 takes its share plus the F_parallel knee torque up to its capacity, and what is left
      of that knee demand goes to #3 with T1 = -T3 (Fig. 3.8: "T2 as high as possible; when it
      is above the maximum, T3 and T1 should be activated"):

          want = T2 + tau_par[1],   T2* = clip(want, M2),   T3 = clip(want - T2*, M13),
          T1 = -T3                 (M13 = min(M1, M3), so that T1 = -T3 holds when clipped).

Output order with the hip pair: T = [T4, T2, T5, T1, T3]; unsaturated, tau[0] = T4 + T5 and
tau[1] = T2 + T5 + T3 (the hip torques T1 + T3 cancel).

Saturation: each T_i is clipped to [-M_i, M_i] ([0, M_2] for a unilateral biarticular muscle);
the conventional leg clips tau itself. Saturation after the allocation is what the thesis does;
it does not reach the whole set of joint torques the muscles could produce (a hexagon, Fig.
2.7), see ``table_4_3``.
"""
from __future__ import annotations

import numpy as np

from ..base import REQUIRED, Block, BlockError, Param, Port
from ..kernel import Kernel, KernelBlock
from .kinematics import LEGS
from .qp import allocation_layout, bounded_qp, qp_scaled, qp_workspace

CONFIGS = ("conventional", "mono_bi", "mono_only", "qp")


def allocation_matrix(M):
    """K (3x2) with T = K tau for the weighted 2-norm allocation with maxima M (3)."""
    w0, w1, w2 = (float(m) * float(m) for m in M)
    S = w0 * w1 + w0 * w2 + w1 * w2
    return np.array([[(w0 * w1 + w0 * w2) / S, -w0 * w2 / S],
                     [-w1 * w2 / S, (w0 * w1 + w1 * w2) / S],
                     [w1 * w2 / S, w0 * w2 / S]])


def allocate_2norm(tau, M):
    """Appendix A.5 (correct form of Eq. 3.19-3.21): T minimising sum (T_i/M_i)^2."""
    w0, w1, w2 = (float(m) * float(m) for m in M)
    t0, t1 = float(tau[0]), float(tau[1])
    S = w0 * w1 + w0 * w2 + w1 * w2
    return np.array([(t0 * w0 * w1 + (t0 - t1) * w0 * w2) / S,
                     (t1 * w0 * w1 + (t1 - t0) * w1 * w2) / S,
                     (t0 * w1 * w2 + t1 * w0 * w2) / S])


def allocate_equal(tau):
    """Eq. 3.22 (stance) / 3.25 (swing): the 2-norm allocation for equal maxima."""
    t0, t1 = float(tau[0]), float(tau[1])
    return np.array([(2.0 * t0 - t1) / 3.0, (2.0 * t1 - t0) / 3.0, (t0 + t1) / 3.0])


def allocate_legon(tau3, tau2):
    """Eq. 3.22 in the thesis' names: returns (T2, T4, T5)."""
    T4, T2, T5 = allocate_equal((tau3, tau2))
    return T2, T4, T5


def allocate_legoff(tau1, tau2):
    """Eq. 3.25 in the thesis' names: returns (T1, T2, T3)."""
    T1, T2, T3 = allocate_equal((tau1, tau2))
    return T1, T2, T3


def unilateral(T):
    """Eq. 3.23-3.24: move a negative biarticular torque onto the two monoarticular muscles."""
    T0, T1, T2 = (float(v) for v in T)
    if T2 < 0.0:
        return np.array([T0 + T2, T1 + T2, 0.0])
    return np.array([T0, T1, T2])


def saturate(T, M, unilateral_bi=False):
    """Clip each T_i to [-M_i, M_i] (the biarticular one to [0, M_2] when unilateral)."""
    T = np.asarray(T, float)
    M = np.asarray(M, float)
    lo = -M.copy()
    if unilateral_bi and T.size == 3:
        lo[2] = 0.0
    return np.minimum(np.maximum(T, lo), M)


def mono_bi_core(k00, k01, k10, k11, k20, k21, unilateral, t0, t1):
    """``T = K tau`` on floats (K = ``allocation_matrix``); with ``unilateral`` a negative
    biarticular torque T2 is added to T0 and T1 and set to 0 (Eq. 3.23-3.24)."""
    T0 = k00 * t0 + k01 * t1
    T1 = k10 * t0 + k11 * t1
    T2 = k20 * t0 + k21 * t1
    if unilateral != 0.0 and T2 < 0.0:
        T0 += T2
        T1 += T2
        T2 = 0.0
    return T0, T1, T2


def knee_overflow(T2, tau_par_knee, M2, M13):
    """Fig. 3.8 / Eq. 3.30: #2 takes the knee demand T2 + tau_par_knee up to its capacity M2,
    the rest goes to the hip-knee biarticular #3 (within M13) with T1 = -T3.
    Returns (T2*, T1, T3)."""
    want = float(T2) + float(tau_par_knee)
    t2 = M2 if want > M2 else (-M2 if want < -M2 else want)
    rest = want - t2
    t3 = M13 if rest > M13 else (-M13 if rest < -M13 else rest)
    return t2, -t3, t3


def allocate(tau, M, config="mono_bi", unilateral_bi=False, saturate_=True, tau_par=None):
    """The ``allocation`` block's mapping as a plain function. With ``tau_par`` (the F_parallel
    torques) and 5 maxima [M4, M2, M5, M1, M3] it returns [T4, T2, T5, T1, T3] (hip pair)."""
    M = np.asarray(M, float)
    tau = np.asarray(tau, float)
    if tau_par is not None:
        tp = np.asarray(tau_par, float)
        base = allocate(tau - tp, M[:3], config, unilateral_bi, saturate_=False)
        if config == "mono_bi" and unilateral_bi:
            base = unilateral(base)
        T4 = base[0] + tp[0]
        T5 = base[2] if config == "mono_bi" else 0.0
        if saturate_:
            T4 = float(saturate([T4], M[:1])[0])
            T5 = float(saturate([0.0, 0.0, T5], M[:3], unilateral_bi)[2])
            T2, T1, T3 = knee_overflow(base[1], tp[1], M[1], min(M[3], M[4]))
        else:
            T2, T1, T3 = base[1] + tp[1], 0.0, 0.0
        return np.array([T4, T2, T5, T1, T3])
    if config == "conventional":
        T = tau.copy()
        return saturate(T, M[:2]) if saturate_ else T
    if config == "mono_only":
        T = np.array([tau[0], tau[1], 0.0])
        if saturate_:
            T[:2] = saturate(T[:2], M[:2])
        return T
    T = allocate_2norm(tau, M)
    if unilateral_bi:
        T = unilateral(T)
    return saturate(T, M, unilateral_bi) if saturate_ else T


# ---------------------------------------------------------------------------------------------
# Table 4.3
# ---------------------------------------------------------------------------------------------

#: actuator-to-joint matrices A (tau = A T) of Sec. 4.3.1 (Eq. 4.1, 4.3, 4.5)
TABLE_CONFIGS = {
    "conventional": np.array([[1.0, 0.0], [0.0, 1.0]]),
    "mono-mono": np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]]),
    "mono-bi": np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]),
}


def max_equal_joint_torque(A, M):
    """Largest tau such that tau = (tau, tau) = A T with |T_i| <= M_i (an LP): the corner of
    the reachable set in the equal-sign direction."""
    from scipy.optimize import linprog

    A = np.asarray(A, float)
    M = np.asarray(M, float)
    n = A.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0                                  # maximise tau
    A_eq = np.hstack([A, -np.ones((2, 1))])
    bounds = [(-m, m) for m in M] + [(0.0, None)]
    res = linprog(c, A_eq=A_eq, b_eq=np.zeros(2), bounds=bounds, method="highs")
    if not res.success:
        raise RuntimeError(res.message)
    return float(res.x[-1])


def max_equal_joint_torque_2norm(A, M):
    """Largest tau for which the (unsaturated) weighted 2-norm allocation of (tau, tau) keeps
    every |T_i| <= M_i: what allocation followed by saturation can deliver."""
    A = np.asarray(A, float)
    W = np.diag(np.asarray(M, float) ** 2)
    K = W @ A.T @ np.linalg.inv(A @ W @ A.T)
    per_unit = K @ np.ones(2)
    return float(np.min(np.asarray(M, float) / np.abs(per_unit)))


def table_4_3(tau_max=1.0):
    """Table 4.3a/4.3b computed from the actuator configurations.

    a) every configuration gets the same total actuator torque 2 tau_max, split equally
       (M = 2 tau_max / n_actuators); b) the equal actuator maxima are chosen so that the
       maximum possible joint torque is tau_max. "Maximum possible joint torque" is the largest
       equal joint torque at both joints that the actuators can produce within their maxima
       (``max_equal_joint_torque``). The ``*_2norm`` entries give the same quantities for the
       thesis' 2-norm allocation followed by saturation, which for mono-bi reaches only
       tau_max in (a) and needs 2 tau_max total in (b).

    Returns {"a": {config: row}, "b": {config: row}} with rows of ``actuator_max``,
    ``max_joint_torque``, ``total_actuator_torque``, ``max_joint_torque_2norm``,
    ``total_actuator_torque_2norm``.
    """
    out = {"a": {}, "b": {}}
    for name, A in TABLE_CONFIGS.items():
        n = A.shape[1]
        ones = np.ones(n)
        unit = max_equal_joint_torque(A, ones)            # homogeneous of degree 1 in M
        unit2 = max_equal_joint_torque_2norm(A, ones)
        m_a = 2.0 * tau_max / n
        out["a"][name] = {"actuator_max": m_a,
                          "max_joint_torque": unit * m_a,
                          "total_actuator_torque": n * m_a,
                          "max_joint_torque_2norm": unit2 * m_a,
                          "total_actuator_torque_2norm": n * m_a}
        m_b = tau_max / unit
        out["b"][name] = {"actuator_max": m_b,
                          "max_joint_torque": tau_max,
                          "total_actuator_torque": n * m_b,
                          "max_joint_torque_2norm": tau_max,
                          "total_actuator_torque_2norm": n * tau_max / unit2}
    return out


# ---------------------------------------------------------------------------------------------
# block
# ---------------------------------------------------------------------------------------------


class Allocation(KernelBlock, Block):
    """Joint torques to actuator torques (Sec. 3.2.4, Eq. 3.18-3.25, Appendix A.5).

    config "conventional": T = tau clipped to +-T_max per joint (width 2).
    config "mono_bi": T = [T_fixed_mono, T_knee_mono, T_bi] (stance [T4, T2, T5], swing
    [T1, T2, T3]) minimising sum (T_i/T_max_i)^2 subject to tau[0] = T[0] + T[2], tau[1] =
    T[1] + T[2] (Appendix A.5; Eq. 3.19-3.21 swap tau2 and tau3; Eq. 3.22/3.25 for equal
    maxima), then, if ``unilateral_bi`` (default: stance, where e5 only pulls), Eq. 3.23-3.24
    (T_bi < 0 moved onto both monoarticular muscles), then, if ``saturate``, each T_i clipped
    to [-T_max_i, T_max_i] ([0, T_max_2] for a unilateral biarticular muscle).
    config "mono_only": [tau0, tau1, 0] with the monoarticular torques clipped (Sec. 4.3.2's
    leg without the biarticular muscle; T_max may have 2 or 3 entries).
    config "qp": the layout of mono_bi (with ``hip_pair`` too), shared by the bounded
    quadratic program of ``blocks/leg/qp.py``: minimise sum (T_i/T_max_i)^2 subject to the
    joint torques (the nearest reachable ones if tau is out of reach) and the bounds (T_bi >= 0
    if ``unilateral_bi``; with ``hip_pair`` also T1 + T3 = 0, and tau_par is not routed
    separately); equal to mono_bi where no bound is active; ``saturate`` does not apply.
    ``hip_pair`` (stance): adds #1 and #3, T = [T4, T2, T5, T1, T3]; tau - tau_par is shared
    as above, #2 takes its share plus F_parallel's knee torque up to its maximum and the rest
    goes to #3 with T1 = -T3 (Eq. 3.30, Fig. 3.8; see the module docstring).

    One kernel function, :func:`allocation_outputs`, serves every config: the config, the
    flags, the maxima and the constants of ``setup`` are numbers in p (``pack``); config qp
    keeps the solver's scratch in the state s, which carries nothing from one call to the
    next (the block stays a function of its inputs).
    """

    type_name = "allocation"
    kind = "function"
    in_ports = (Port("tau", 2, "N m", "joint torques [fixed joint, knee]"),)
    out_ports = (Port("T", 3, "N m", "actuator torques (width 2 for conventional, else 3)"),)
    params = (Param("leg", "stance", "", "stance ([T4, T2, T5]) or swing ([T1, T2, T3])",
                    kind="str", choices=LEGS),
              Param("config", "mono_bi", "", "conventional, mono_bi or mono_only", kind="str",
                    choices=CONFIGS),
              Param("T_max", REQUIRED, "N m", "per-actuator maximum torque (2 entries for "
                    "conventional, 3 for mono_bi; 2 or 3 for mono_only)", kind="vector",
                    check=lambda v: None if np.all(v > 0) else "entries must be > 0"),
              Param("unilateral_bi", None, "", "biarticular muscle pulls one way only "
                    "(T_bi >= 0); default true for stance, false for swing", kind="bool"),
              Param("saturate", True, "", "clip each actuator torque at its maximum",
                    kind="bool"),
              Param("hip_pair", False, "", "stance only: add the hip pair #1 and the hip-knee "
                    "biarticular pair #3 (input tau_par, T = [T4, T2, T5, T1, T3], T_max with "
                    "5 entries [M4, M2, M5, M1, M3]): F_parallel's torque and the knee demand "
                    "beyond #2's capacity go to #3 with T1 = -T3 (Eq. 3.30, Fig. 3.8)",
                    kind="bool"))

    def __init__(self, name="", dt=1e-3, **values):
        super().__init__(name, dt, **values)
        n = self.T_max.size
        need = {"conventional": (2,), "mono_bi": (3,), "mono_only": (2, 3),
                "qp": (3,)}[self.config]
        if self.hip_pair:
            if self.leg != "stance" or self.config == "conventional":
                raise BlockError("hip_pair needs leg 'stance' and config mono_bi or mono_only",
                                 "hip_pair")
            need = (5,)
        if n not in need:
            raise BlockError(f"T_max needs {' or '.join(map(str, need))} entries for config "
                             f"'{self.config}', got {n}", "T_max")
        if self.unilateral_bi is None:
            self.unilateral_bi = self.leg == "stance"
        width = 2 if self.config == "conventional" else (5 if self.hip_pair else 3)
        self.out_ports = (Port("T", width, "N m", "actuator torques"),)
        if self.hip_pair:
            self.in_ports = self.in_ports + (
                Port("tau_par", 2, "N m", "joint torques of F_parallel (hip_force.tau_par)"),)

    def setup(self):
        M = [float(m) for m in self.T_max]
        self._M = M
        self._lo_bi = 0.0 if self.unilateral_bi else -M[min(2, len(M) - 1)]
        if self.config == "mono_bi":
            K = allocation_matrix(M[:3])
            self._K = tuple(float(v) for v in K.ravel())
        if self.config == "qp":  # B = A diag(M), xlo = lo/M of qp.bounded_qp
            lo = [-m for m in M]
            if self.unilateral_bi:
                lo[2] = 0.0
            A = [v for row in allocation_layout(self.hip_pair) for v in row]
            self._qm = len(A) // len(M)
            self._qB, self._qxlo = qp_scaled(A, M, lo)

    def pack(self):
        """p: the layout of the index constants below the class (``CFG`` .. ``QXLO``), zeros
        in the slots a config does not use; s: the QP's scratch (config ``qp``; x, the demand
        and :func:`qp.qp_workspace`'s floats), else empty."""
        M = self._M
        n = len(M)
        p = [0.0] * P_SIZE
        p[CFG] = float(CONFIGS.index(self.config))
        p[SAT] = 1.0 if self.saturate else 0.0
        p[UNI] = 1.0 if self.unilateral_bi else 0.0
        p[HIP] = 1.0 if self.hip_pair else 0.0
        p[NT] = float(n)
        for i in range(n):
            p[MX + i] = M[i]
        p[LO_BI] = self._lo_bi
        s: list[float] = []
        if self.config == "mono_bi":
            p[KX:KX + 6] = self._K
        if self.config == "qp":
            m = self._qm
            p[QM] = float(m)
            p[QB:QB + m * n] = self._qB
            p[QXLO:QXLO + n] = self._qxlo
            s = [0.0] * (n + m + qp_workspace(n, m))
        return p, s

    KERNEL = None  # set below the class: Kernel(allocation_outputs)


# the layout of p (Allocation.pack): config (its index in CONFIGS), the saturate, unilateral_bi
# and hip_pair flags, the number of actuators n; the maxima M (5 slots); lo_bi, the
# biarticular muscle's lower bound (0 if unilateral, else -M_2); mono_bi's K
# (allocation_matrix, row major); qp: the number of rows m, B = A diag(M) (m x n row major,
# 15 slots), xlo = lo/M (5 slots)
CFG, SAT, UNI, HIP, NT = range(5)
MX, LO_BI, KX, QM, QB, QXLO, P_SIZE = 5, 10, 11, 17, 18, 33, 38
CONVENTIONAL, MONO_BI, MONO_ONLY, QP = (float(i) for i in range(4))  # CONFIGS' order


def allocation_outputs(p, s, u, y, t):
    """The class docstring's mapping, T = y from tau = u[0:2] (and tau_par = u[2:4] with the
    hip pair), every config:

    * conventional / mono_only: T = (tau0, tau1[, 0]), each clipped to +-M_i if saturating;
    * mono_bi: T = K tau (Appendix A.5, ``mono_bi_core``), if unilateral the fold of Eq.
      3.23-3.24, then if saturating T_i clipped to [-M_i, M_i] (T_bi to [lo_bi, M_2]);
    * hip pair (mono_bi or mono_only): b = tau - tau_par shared as above (mono_only: (b0,
      b1, 0)), T4 += tau_par0; saturating: T4 clipped to +-M4, T5 to [lo_bi, M5] and
      ``knee_overflow`` (Fig. 3.8, Eq. 3.30) gives T2, T1 = -T3, T3; else T = (T4, T2 +
      tau_par1, T5, 0, 0);
    * qp: x = ``bounded_qp`` (qp.py) of the demand (tau0, tau1) (with the hip pair: and 0,
      the pelvis row T1 + T3 = 0 of Eq. 3.30; tau_par is not routed separately), T_i =
      x_i M_i. Its scratch is s: x (n), the demand (m), the solver's workspace."""
    cfg = p[CFG]
    if cfg == QP:
        n = int(p[NT])
        m = int(p[QM])
        x = s[:n]
        b = s[n:n + m]
        b[0] = u[0]
        b[1] = u[1]
        for j in range(2, m):
            b[j] = 0.0
        bounded_qp(p[QB:QB + m * n], n, m, p[QXLO:QXLO + n], b, x, s[n + m:], 0)
        for i in range(n):
            y[i] = x[i] * p[MX + i]
        return
    t0 = u[0]
    t1 = u[1]
    hip = p[HIP] != 0.0
    sat = p[SAT] != 0.0
    M0 = p[MX]
    M1 = p[MX + 1]
    M2 = p[MX + 2]
    lo = p[LO_BI]
    p0 = 0.0
    p1 = 0.0
    if hip:  # ``allocate(..., tau_par=...)`` on floats: tau - tau_par is shared
        p0 = u[2]
        p1 = u[3]
        t0 = t0 - p0
        t1 = t1 - p1
    if cfg == MONO_BI:
        T0, T1, T2 = mono_bi_core(p[KX], p[KX + 1], p[KX + 2], p[KX + 3], p[KX + 4],
                                  p[KX + 5], p[UNI], t0, t1)
    else:
        T0, T1, T2 = t0, t1, 0.0
    T3 = 0.0  # the hip pair: [T4, T2, T5, T1, T3] = [T0, T1, T2, T3, T4]
    T4 = 0.0
    if hip:
        T0 += p0
        if sat:
            T0 = M0 if T0 > M0 else (-M0 if T0 < -M0 else T0)
            T2 = M2 if T2 > M2 else (lo if T2 < lo else T2)
            T1, T3, T4 = knee_overflow(T1, p1, M1, min(p[MX + 3], p[MX + 4]))
        else:
            T1 = T1 + p1
    elif sat:
        T0 = M0 if T0 > M0 else (-M0 if T0 < -M0 else T0)
        T1 = M1 if T1 > M1 else (-M1 if T1 < -M1 else T1)
        if cfg == MONO_BI:
            T2 = M2 if T2 > M2 else (lo if T2 < lo else T2)
    y[0] = T0
    y[1] = T1
    if len(y) > 2:
        y[2] = T2
    if len(y) > 3:
        y[3] = T3
        y[4] = T4


Allocation.KERNEL = Kernel(allocation_outputs)


__all__ = ["CONFIGS", "knee_overflow", "allocation_matrix", "allocate_2norm", "allocate_equal",
           "allocate_legon", "allocate_legoff", "mono_bi_core", "unilateral", "saturate", "allocate",
           "TABLE_CONFIGS", "max_equal_joint_torque", "max_equal_joint_torque_2norm",
           "table_4_3", "Allocation", "allocation_outputs"]
