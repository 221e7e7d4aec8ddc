"""End-point force polytopes of the stance leg (thesis Sec. 2.4, Fig. 2.7 / 2.8) and the static
load capacity they imply.

Statics. With the stance Jacobian J (``blocks.leg.kinematics.jacobian_stance``, columns in q
order [theta3, theta2]) a hip force F that the leg exerts on its load needs the joint torques
tau = J^T F (virtual work). The actuators produce tau = A T with

    conventional: A = I (2 motors),       T_i in [-tau_max, tau_max]
    mono-bi:      A = [[1, 0, 1],          T = [T4, T2, T5] in [-T_max, T_max]^3 (Fig. 2.7), or
                       [0, 1, 1]]          with the one-way e5: T5 in [0, T_max]   (the stance leg)

    mono-bi + hip pairs (the diagrams' stance leg, ``mono_bi_hip``): #1 and #3 with T1 = -T3
                  (the free pelvis, Eq. 3.30) add T3 to the knee only:
                  A = [[1, 0, 1, 0], [0, 1, 1, 1]], T = [T4, T2, T5, T3],
                  |T3| <= M13 = min(M1, M3)

so the reachable hip forces are the zonotope F = J^-T A T over the box of T (a convex polygon:
the image of the box's corners, ``scipy.spatial.ConvexHull``). J is invertible away from the
straight knee (det J = l1 l2 sin theta2).

Derived facts (checked in tests/test_repro.py):
* conventional: the parallelogram J^-T [-tau_max, tau_max]^2; its support function in a
  direction d is h(d) = tau_max (|(J^-1 d)_0| + |(J^-1 d)_1|).
* bilateral mono-bi: the joint-torque set is the hexagon |tau_0| <= 2 T_max, |tau_1| <= 2 T_max,
  |tau_0 - tau_1| <= 2 T_max (vertices T_max (2,2), (0,2), (-2,0), (-2,-2), (0,-2), (2,0)).
  With the equal-total-torque design of Table 4.3a (T_max = 2/3 tau_max) it contains the
  conventional parallelogram scaled by exactly 2/3 (tight at the opposite-sign corners
  (tau_max, -tau_max), where |tau_0 - tau_1| = 2 tau_max), and is contained in the
  conventional one scaled by exactly 4/3 (tight at the equal-sign corners: Table 4.3a's
  4/3 tau_max). The same holds for the force polytopes, J^-T being linear.
* one-way e5 (T5 >= 0): the hexagon with vertices T_max (2,2), (0,2), (-1,1), (-1,-1), (1,-1),
  (2,0): in the (-,-) quadrant it is only the monoarticular box [-T_max, T_max]^2.
* with the hip pairs the one-way hexagon is swept along the knee axis by +-M13 (a Minkowski
  sum with the segment {0} x [-M13, M13]): the knee range grows by M13 each way, the ankle
  range is unchanged.

The vertical load F_ext = (0, -F) at the hip must be met by the leg pushing (0, +F): the largest
static load is the largest F with tau_0(t) + F g(q) in the joint-torque set, where
g = J^T (0, 1) = (x_hip, l1 cos(theta2 + theta3)) is the torque per newton of load
(``blocks.leg.force``: tau_ff = F (x_hip, l1 cos(th2 + th3))) and tau_0 the inverse-dynamics
torque of the motion. ``static_capacity`` evaluates it along a trajectory, for the ideal
polytope (any allocation within the limits) and for the allocation the diagrams use
(2-norm, one-way e5 rule, then clipping: what it delivers unclipped is a smaller set).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from legcosim.blocks.leg import allocation as _alloc
from legcosim.blocks.leg import kinematics as _kin

#: actuator-to-joint matrices tau = A T
A_CONV = np.eye(2)
A_MONO_BI = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
A_MONO_BI_HIP = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 1.0, 1.0]])   # [T4, T2, T5, T3]


def limits_box(config: str, t_max: float, one_way_bi: bool = False, t_hip: float | None = None):
    """(A, lo, hi) of an actuator configuration: ``conventional`` (t_max = tau_max per joint),
    ``mono_bi`` (t_max = T_max per muscle; ``one_way_bi``: T5 in [0, T_max]) or
    ``mono_bi_hip`` (mono_bi plus the hip pairs' knee torque T3 within +-t_hip, default
    t_max: M13 = min(M1, M3))."""
    if config == "conventional":
        return A_CONV, np.full(2, -t_max), np.full(2, t_max)
    if config in ("mono_bi", "mono_bi_hip"):
        n = 3 if config == "mono_bi" else 4
        lo = np.full(n, -float(t_max))
        hi = np.full(n, float(t_max))
        if one_way_bi:
            lo[2] = 0.0
        if config == "mono_bi":
            return A_MONO_BI, lo, hi
        th = float(t_max if t_hip is None else t_hip)
        lo[3], hi[3] = -th, th
        return A_MONO_BI_HIP, lo, hi
    raise ValueError(f"unknown configuration {config!r}")


def box_corners(lo, hi) -> np.ndarray:
    """All 2^n corners of the box [lo, hi] (rows)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    n = lo.size
    idx = (np.arange(2 ** n)[:, None] >> np.arange(n)[None, :]) & 1
    return np.where(idx == 1, hi, lo)


def hull_polygon(points) -> np.ndarray:
    """The vertices of the convex hull of 2-D ``points``, counter-clockwise."""
    pts = np.asarray(points, float)
    h = ConvexHull(pts)
    return pts[h.vertices]


def torque_polygon(A, lo, hi) -> np.ndarray:
    """The joint torques A T reachable with T in [lo, hi] (vertices, counter-clockwise)."""
    return hull_polygon(box_corners(lo, hi) @ np.asarray(A, float).T)


def force_polygon(q, A, lo, hi, l1: float = _kin.L1, l2: float = _kin.L2) -> np.ndarray:
    """Hip forces F = J(q)^-T A T reachable with T in [lo, hi] (vertices, counter-clockwise)."""
    J = _kin.jacobian_stance(q, l1, l2)
    M = np.linalg.solve(J.T, np.asarray(A, float))          # J^-T A
    return hull_polygon(box_corners(lo, hi) @ M.T)


def support(vertices, d) -> float:
    """Support function max_{v in P} d . v of a polygon given by its vertices."""
    return float(np.max(np.asarray(vertices, float) @ np.asarray(d, float)))


def halfplanes(vertices) -> tuple[np.ndarray, np.ndarray]:
    """(N, b) with P = {x : N x <= b} for a counter-clockwise convex polygon."""
    V = np.asarray(vertices, float)
    E = np.roll(V, -1, axis=0) - V
    N = np.column_stack([E[:, 1], -E[:, 0]])                 # outward normals for CCW order
    N /= np.linalg.norm(N, axis=1)[:, None]
    return N, np.einsum("ij,ij->i", N, V)


def contains(outer, inner, tol: float = 1e-9) -> bool:
    """Whether the convex polygon ``outer`` contains every vertex of ``inner``."""
    N, b = halfplanes(outer)
    return bool(np.all(np.asarray(inner, float) @ N.T <= b + tol))


def max_scale_inside(outer, inner) -> float:
    """The largest s with s * inner inside outer (both containing the origin)."""
    N, b = halfplanes(outer)
    p = np.asarray(inner, float) @ N.T                      # (n_inner, n_facets)
    with np.errstate(divide="ignore"):
        r = np.where(p > 1e-15, b[None, :] / np.where(p > 1e-15, p, 1.0), np.inf)
    return float(r.min())


def ray_exit(vertices, start, direction) -> float:
    """Largest t >= 0 with start + t direction inside the polygon (start must be inside;
    returns a negative number if it is not, 0 if it is on the boundary moving out)."""
    N, b = halfplanes(vertices)
    s = np.asarray(start, float)
    d = np.asarray(direction, float)
    slack = b - N @ s
    if np.any(slack < -1e-12):
        return -1.0
    nd = N @ d
    out = nd > 1e-15
    if not np.any(out):
        return math.inf
    return float(np.min(slack[out] / nd[out]))


def load_direction_torque(q, l1: float = _kin.L1, l2: float = _kin.L2) -> np.ndarray:
    """g(q) = J^T (0, 1): the joint torques [tau3, tau2] per newton of vertical hip load
    (rows for an (n, 2) array of q)."""
    q = np.atleast_2d(np.asarray(q, float))
    c0 = np.cos(q[:, 0])
    c01 = np.cos(q[:, 0] + q[:, 1])
    return np.column_stack([l2 * c0 + l1 * c01, l1 * c01])


def delivered(tau, config: str, M, unilateral_bi: bool = True, tol: float = 1e-9,
              tau_par=None) -> np.ndarray:
    """For rows of joint torques ``tau`` (n, 2): whether the ``allocation`` block (same
    mapping as ``blocks.leg.allocation.Allocation``) delivers them without clipping any
    actuator, i.e. whether A allocate(tau) = tau.

    ``mono_bi_hip`` / ``mono_only_hip`` (``hip_pair``, M = [M4, M2, M5, M1, M3]): tau - tau_par
    is allocated as by mono_bi / mono_only, #2 takes its share plus F_parallel's knee torque
    tau_par[:, 1] and the hip-knee pair #3 the rest up to M13 = min(M1, M3) (``knee_overflow``):
    the knee clips only beyond M2 + M13. ``tau_par`` (rows, default 0) is F_parallel's torque
    (``blocks.leg.force.tau_parallel``)."""
    tau = np.atleast_2d(np.asarray(tau, float))
    M = np.asarray(M, float)
    if config in ("conventional", "mono_only"):
        return np.all(np.abs(tau) <= M[:2] + tol, axis=1)
    hip = config in ("mono_bi_hip", "mono_only_hip")
    tp = np.zeros_like(tau) if tau_par is None or not hip else \
        np.broadcast_to(np.asarray(tau_par, float), tau.shape)
    base = tau - tp
    if config == "mono_only_hip":
        T = np.column_stack([base[:, 0], base[:, 1], np.zeros(len(base))])
    else:
        K = _alloc.allocation_matrix(M[:3])
        T = base @ K.T
        if unilateral_bi:
            neg = T[:, 2] < 0.0
            T[neg, 0] += T[neg, 2]
            T[neg, 1] += T[neg, 2]
            T[neg, 2] = 0.0
    if not hip:
        return np.all(np.abs(T) <= M + tol, axis=1)
    T[:, 0] += tp[:, 0]
    T[:, 1] += tp[:, 1]
    knee_cap = M[1] + min(M[3], M[4])
    return ((np.abs(T[:, 0]) <= M[0] + tol) & (np.abs(T[:, 1]) <= knee_cap + tol)
            & (np.abs(T[:, 2]) <= M[2] + tol))


def parallel_torque_per_newton(q, l1: float = _kin.L1, l2: float = _kin.L2) -> np.ndarray:
    """F_parallel's joint torques per newton of downward hip load (rows): tau_par / F, zero at
    the ankle (``blocks.leg.force.tau_parallel``, Eq. 3.30)."""
    from legcosim.blocks.leg import force as _force

    q = np.atleast_2d(np.asarray(q, float))
    return np.array([_force.tau_parallel(qi, (0.0, -1.0), l1, l2) for qi in q])


def delivered_polygon(config: str, M, unilateral_bi: bool = True, n: int = 720) -> np.ndarray:
    """Boundary of the joint torques the allocation delivers unclipped, traced radially (the
    set is star-shaped about the origin: the mapping is positively homogeneous). Points
    counter-clockwise; not necessarily convex. (For the hip configurations: with
    tau_par = 0, i.e. the knee overflow of the 2-norm share alone.)"""
    ang = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    lo = np.zeros(n)
    hi = np.full(n, 10.0 * float(np.max(M)))
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        ok = delivered(d * mid[:, None], config, M, unilateral_bi)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    return d * lo[:, None]


def static_capacity(q, tau0, config: str, M, unilateral_bi: bool = True,
                    F_max: float = 300.0, dF: float = 0.05) -> dict:
    """Largest static vertical hip load along a trajectory.

    ``q`` (n, 2) stance angles and ``tau0`` (n, 2) the torques of the motion without load.
    Returns arrays ``ideal`` (the polytope: any actuator torques within the limits) and
    ``allocation`` (the diagrams' allocation delivering without clipping; first exit when
    scanning F upwards in steps of dF), both per sample, in N. The hip configurations
    (``mono_bi_hip``, ``mono_only_hip``: M = [M4, M2, M5, M1, M3]) include #1/#3 as the
    diagrams do (T1 = -T3, F_parallel's knee torque and the knee overflow to #3).
    """
    q = np.atleast_2d(np.asarray(q, float))
    tau0 = np.atleast_2d(np.asarray(tau0, float))
    g = load_direction_torque(q)
    M = np.asarray(M, float)
    if config == "conventional" or config == "mono_only":
        A, lo, hi = limits_box("conventional", 1.0)
        lo, hi = -M[:2], M[:2]
    elif config == "mono_only_hip":      # [T4, T2, T3]: tau = (T4, T2 + T3)
        m13 = min(M[3], M[4])
        A = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
        lo, hi = -np.array([M[0], M[1], m13]), np.array([M[0], M[1], m13])
    elif config == "mono_bi_hip":
        A, lo, hi = limits_box("mono_bi_hip", 1.0, one_way_bi=unilateral_bi)
        m = np.array([M[0], M[1], M[2], min(M[3], M[4])])
        lo = np.where(lo < 0, -m, 0.0)
        hi = m
    else:
        A, lo, hi = limits_box("mono_bi", 1.0, one_way_bi=unilateral_bi)
        lo = np.where(lo < 0, -M, 0.0)
        hi = M
    poly = torque_polygon(A, lo, hi)
    ideal = np.array([max(ray_exit(poly, t0, gi), 0.0) for t0, gi in zip(tau0, g)])
    Fs = np.arange(0.0, F_max + dF, dF)
    gp = parallel_torque_per_newton(q) if config.endswith("_hip") else np.zeros_like(g)
    alloc = np.empty(len(q))
    for k in range(len(q)):
        ok = delivered(tau0[k][None, :] + Fs[:, None] * g[k][None, :], config, M, unilateral_bi,
                       tau_par=Fs[:, None] * gp[k][None, :])
        bad = np.flatnonzero(~ok)
        alloc[k] = Fs[bad[0] - 1] if bad.size and bad[0] > 0 else (0.0 if bad.size else F_max)
    return {"ideal": ideal, "allocation": alloc}


__all__ = ["A_CONV", "A_MONO_BI", "A_MONO_BI_HIP", "limits_box", "box_corners", "hull_polygon",
           "torque_polygon", "force_polygon", "support", "halfplanes", "contains",
           "max_scale_inside", "ray_exit", "load_direction_torque", "delivered",
           "parallel_torque_per_newton", "delivered_polygon", "static_capacity"]
