"""Bounded quadratic-program torque allocation (the thesis' future work, Sec. 5: "optimal
torque distribution with the actuator limits").

Problem (actuator torques T, n entries; joint-torque map A, m x n of full row rank; maxima M;
lower bounds lo, 0 for a muscle that only pulls, -M otherwise)::

    stage 1:  tau* = A T1,  T1 = argmin ||A T - tau||^2      s.t. lo <= T <= M
    stage 2:  T    = argmin sum_i (T_i / M_i)^2              s.t. A T = tau*, lo <= T <= M

Stage 1 is only needed when tau is outside the set of joint torques the actuators can give
(the zonotope A [lo, M]): tau* is then the reachable joint torque nearest to the demand; for
a reachable tau, tau* = tau. Stage 2 is the thesis' weighted 2-norm allocation with the bounds
as constraints instead of clipping afterwards.

The kernel (:func:`bounded_qp`, plain float loops over arrays that numba compiles; the
block's Python path runs the same function) solves both stages exactly by their active sets. In the
variables x = T / M (B = A diag(M), bounds lo/M <= x <= 1) an active set fixes some x_i at a
bound and leaves the others free:

* stage 2 on a set whose free columns span R^m: the minimum of |x|^2 on {B x = b} is
  x_F = B_F^T lam with (B_F B_F^T) lam = b - B_fixed x_fixed (Lagrange, the closed form of
  ``allocation.allocate_2norm`` on the free entries). It is the optimum iff the free x_i lie
  within their bounds and the bound multipliers mu_i = x_i - (B^T lam)_i have their signs
  (>= 0 at a lower bound, <= 0 at an upper one): the KKT conditions, sufficient because the
  problem is convex. Such a set always exists (the constraints are linear, so multipliers
  exist; B has full row rank, so their polyhedron has a vertex, where m independent columns
  are "free": x_F's plus bound entries whose mu is 0), also when tau* lies on the boundary.
* stage 1 on a set whose free columns are independent: x_F solves the normal equations
  (B_F^T B_F) x_F = B_F^T (tau - B_fixed x_fixed); optimal iff x_F is within its bounds and
  the gradient g = B^T (B x - tau) is >= 0 at a lower bound, <= 0 at an upper one (a vertex
  of the solution set has independent free columns, so one such set is optimal).

Order (deterministic: the same float operations in Python and compiled): stage 2 on tau by a
few primal-dual active-set steps from the unconstrained closed form (the bounds it violates
become active, a bound whose multiplier has the wrong sign is released); if none satisfies
the conditions within ``QP_TOL``, stage 1 by enumerating the active sets (entry i's state is
digit i of a base-3 counter: free, lower, upper), then stage 2 on tau* (or on tau if it is
reachable to ``QP_REACH``, as before) by the same steps and, failing them, by enumeration.
An enumeration stops at the first set that satisfies the conditions; if rounding leaves none
within the tolerance, the set with the smallest violation is taken (first in order on ties).

:func:`bounded_qp` works in a scratch array it is given (the allocation block's state; nothing
is read from it before it is written, so it carries nothing from one call to the next and no
tick allocates). Its phases, the point of an active set, the elimination and the steps are
module-level functions (:func:`_phase`, :func:`_point`, :func:`_eliminate`, ...) that the
engine compiles with it as helpers of the block's kernel; they run the float operations of
the one function they were split from, in its order (the traces are bit for bit the same).
They are called, not inlined: a solve takes a quarter to a half longer than the one
function did (about 1.5 to 2.2 us; only the ``qp`` configuration solves at all), while
numba's ``inline="always"`` on the four that run for every active set would double the
compile of every muscle diagram's allocation kernel (43 to 92 CPU-s for a first
``case1_muscle``), which every first run pays.

:meth:`BoundedQP.solve_scipy` solves the same problem independently: scipy's bounded least
squares (``lsq_linear``, BVLS) and SLSQP, then an exact KKT polish on the active set SLSQP
found (kept only if it checks). The tests compare the kernel with it.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["BoundedQP", "allocation_layout", "bounded_qp", "qp_allocate", "qp_scaled",
           "qp_workspace", "QP_TOL", "QP_REACH"]

#: an active set is accepted when its bound violation and its multiplier-sign violation
#: (normalised: x = T/M, mu relative to 1 + |B^T lam|) are at most this
QP_TOL = 1e-12
#: the demand counts as reachable when stage 1's A T1 is this close to it (relative)
QP_REACH = 1e-9
#: a pivot below this times the largest entry makes a system singular (dependent columns)
QP_PIVOT = 1e-12


def allocation_layout(hip_pair: bool):
    """The ``allocation`` block's A (tau = A T): [[ankle], [knee]] over [T4, T2, T5] (swing
    [T1, T2, T3]); with the hip pair over [T4, T2, T5, T1, T3] and a third row, the pelvis
    balance T1 + T3 (demand 0: #1 and #3 put no net torque on the hip, Eq. 3.30)."""
    if hip_pair:
        return [[1.0, 0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0, 1.0]]
    return [[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]


def qp_workspace(n, m):
    """The number of scratch floats :func:`bounded_qp` needs for n actuators and m rows."""
    return 6 * n + 4 * m + m * m


def bounded_qp(B, n, m, xlo, tau, x, w, start):
    """The two-stage problem in x = T/M (B = A diag(M), m x n flat row-major; bounds
    xlo <= x <= 1; tau: m): the solution into ``x[:n]``; returns the violation of the
    optimality conditions it reached (<= QP_TOL unless rounding left none within it). ``w``:
    scratch of at least :func:`qp_workspace` floats (nothing is read from it before it is
    written, except with ``start`` 3; its layout: :func:`_layout`). ``start``: 0 (the solve);
    3 runs only phase 3 on tau from the active set in ``w[:n]`` (for the tests).

    In the order of the module docstring, four phases (:func:`_phase`; the solve ends with
    the first phase that reaches the optimum):

    0. stage 2 on b = tau by primal-dual active-set steps from the closed form (every entry
       free): the bounds the point violates become active, a bound whose multiplier has the
       wrong sign is released (at most 2n + 2 points); the best point into x, its active set
       into ``guess``;
    1. stage 1 on tau by enumerating the active sets nearest to ``guess`` (the bounds that
       phase 0's best point reached, :func:`_stage1_start`) first, into x1; its joint torque
       B x1 is the target (tau itself when within QP_REACH of it, :func:`_target`);
    2. stage 2 on the target by the steps of phase 0;
    3. stage 2 on the target by enumerating the sets nearest to phase 2's ``guess``.

    Then x is clipped to its bounds (a free entry may exceed one by QP_TOL)."""
    for i in range(n):
        x[i] = 0.0
        if start == 0:
            w[i] = 0.0  # guess (GS = 0)
    b = tau
    best = math.inf
    gscale = 1.0
    for ph in range(start, 4):
        best = _phase(B, n, m, xlo, b, x, w, ph, best, gscale)
        if ph == 0 or ph == 2:
            if best <= QP_TOL:
                break
            if ph == 0:
                gscale = _stage1_start(B, n, m, xlo, tau, x, w)
        elif ph == 1:
            _target(B, n, m, tau, w)
            b = w[2 * n:2 * n + m]  # the target (TG)
    for i in range(n):
        if x[i] > 1.0:
            x[i] = 1.0
        elif x[i] < xlo[i]:
            x[i] = xlo[i]
    return best


def _layout(n, m):
    """The offsets into :func:`bounded_qp`'s scratch ``w``: guess, x1 (n each), the target
    (m), the active set, its point, its multipliers (n each), r / lam / stage 1's B x - tau
    (m), the free entries (n), stage 1's right side / solution (m), the system (m*m)::

        GS, X1, TG, ST, CX, MU, R, ID, Z1, AA"""
    return (0, n, 2 * n, 2 * n + m, 3 * n + m, 4 * n + m, 5 * n + m, 5 * n + 2 * m,
            6 * n + 2 * m, 6 * n + 3 * m)


def _phase(B, n, m, xlo, b, x, w, ph, best, gscale):
    """Phase ``ph`` of :func:`bounded_qp` on ``b``; returns the least violation so far
    (``best``: carried into phase 3 from phase 2, else reset). The best point goes into x
    (phase 1: x1), with the steps its active set into guess. The steps (phases 0, 2) start
    from the closed form (every entry free): a free entry beyond a bound (by QP_TOL) becomes
    active there, a bound whose multiplier has the wrong sign (by QP_TOL) is released, until
    a point is within QP_TOL, the set stays the same or 2n + 2 points were made. An
    enumeration (phases 1, 3) visits the sets of :func:`_next_set` until one is within
    QP_TOL. The point of each set: :func:`_point`."""
    GS, X1, _, ST, CX, MU, _, _, _, _ = _layout(n, m)
    steps = ph == 0 or ph == 2
    stage = 1 if ph == 1 else 2
    for i in range(n):
        w[ST + i] = 0.0
        w[CX + i] = 0.0
        w[MU + i] = 0.0
    if ph != 3:
        best = math.inf
    it = 0  # steps: the points so far
    dist = 1 if stage == 2 else 0  # enumeration: the next set (dist, mask, sub)
    mask = 0
    bits = 0
    sub = -1
    while True:
        # -- the next active set into state
        if steps:
            if it == 2 * n + 2:
                break
            it += 1
        else:
            left, dist, mask, bits, sub = _next_set(w, n, m, stage, dist, mask, bits, sub)
            if left:
                break
        # -- its point into cx (and mu), its violation v
        v = _point(B, n, m, xlo, b, w, stage, gscale)
        # -- the best point so far; the next step
        if v < best:
            best = v
            for i in range(n):
                if ph == 1:
                    w[X1 + i] = w[CX + i]
                else:
                    x[i] = w[CX + i]
                if steps:
                    w[GS + i] = w[ST + i]
            if not steps and v <= QP_TOL:
                break
        if steps:
            if v <= QP_TOL or v == math.inf:
                break
            same = True  # the step: a free entry beyond a bound becomes active there, a
            for i in range(n):  # bound whose multiplier has the wrong sign is released
                st = w[ST + i]
                nw = st
                if st == 0:
                    if w[CX + i] > 1.0 + QP_TOL:
                        nw = 2.0
                    elif w[CX + i] < xlo[i] - QP_TOL:
                        nw = 1.0
                elif (st == 1 and w[MU + i] < -QP_TOL) or (st == 2 and w[MU + i] > QP_TOL):
                    nw = 0.0
                if nw != st:
                    w[ST + i] = nw
                    same = False
            if same:
                break
    return best


def _next_set(w, n, m, stage, dist, mask, bits, sub):
    """An enumeration's next active set into state: ``(left, dist, mask, bits, sub)``, left
    when none is left. It visits the sets at distance 0 (stage 1 only), 1, ... n from
    ``guess``: at distance ``dist`` the entries in a bit mask of ``dist`` bits (``bits``:
    those of ``mask``; masks in increasing order) differ from ``guess``, entry i by 1 or 2
    states (0 free, 1 lower, 2 upper, cyclically) as the next bit of ``sub`` says; it skips
    the sets with too few (stage 2: < m) or too many (stage 1: > m) free entries."""
    GS, _, _, ST, _, _, _, _, _, _ = _layout(n, m)
    while True:
        sub += 1
        while sub >= (1 << dist) or bits != dist:  # the next mask of dist bits
            sub = 0
            mask += 1
            if mask == 1 << n:
                mask = 0
                dist += 1
                if dist > n:
                    return True, dist, mask, bits, sub
            bits = 0
            rem = mask
            while rem:
                bits += rem & 1
                rem = rem >> 1
        nf = 0
        nd = 0
        for i in range(n):
            si = int(w[GS + i])
            if (mask >> i) & 1:
                si = (si + 1 + ((sub >> nd) & 1)) % 3
                nd += 1
            w[ST + i] = si
            if si == 0:
                nf += 1
        if not ((nf < m) if stage == 2 else (nf > m)):
            return False, dist, mask, bits, sub


def _point(B, n, m, xlo, b, w, stage, gscale):
    """The point of the active set in state (the fixed entries at their bounds) into cx
    (stage 2: and its multipliers into mu), and its violation (inf: the set is skipped).
    With r = b - B_fixed x_fixed and the free entries F:

    * stage 2: the minimum of |x|^2 on {B x = b}: x_F = B_F^T lam, (B_F B_F^T) lam = r
      (m x m; needs |F| >= m), the bound multipliers mu_i = x_i - (B^T lam)_i;
    * stage 1: the least-squares point, (B_F^T B_F) x_F = B_F^T r (|F| x |F|, |F| <= m);
      the gradient g = B^T (B x - tau) at the bounds, scaled by ``gscale``.

    The system by :func:`_eliminate`; the violation by :func:`_violation`."""
    _, _, _, ST, CX, _, R, ID, Z1, AA = _layout(n, m)
    for j in range(m):  # r; the fixed entries at their bounds, the free ones listed at ID
        w[R + j] = b[j]
    nf = 0
    for i in range(n):
        st = w[ST + i]
        if st == 0:
            w[ID + nf] = i
            nf += 1
        else:
            bound = xlo[i] if st == 1 else 1.0
            w[CX + i] = bound
            for j in range(m):
                w[R + j] = w[R + j] - B[j * n + i] * bound
    ok = nf >= m if stage == 2 else nf <= m
    k = m if stage == 2 else nf  # the system's size, its right side at z
    z = R if stage == 2 else Z1
    if ok:  # the system into AA (stage 1: its right side B_F^T r into Z1)
        L = nf if stage == 2 else m  # the Gram sums' length
        for q in range(k):
            for c in range(q, k):
                s = 0.0
                for el in range(L):
                    if stage == 2:  # B_F B_F^T: rows q, c over the free columns
                        i = int(w[ID + el])
                        s = s + B[q * n + i] * B[c * n + i]
                    else:  # B_F^T B_F: free columns q, c over the rows
                        s = s + B[el * n + int(w[ID + q])] * B[el * n + int(w[ID + c])]
                w[AA + q * k + c] = s
                w[AA + c * k + q] = s
            if stage == 1:
                iq = int(w[ID + q])
                s = 0.0
                for j in range(m):
                    s = s + B[j * n + iq] * w[R + j]
                w[Z1 + q] = s
    if ok and k > 0:  # A z = (the right side in z): z becomes the solution
        ok = _eliminate(w, n, m, z, k)
    v = math.inf
    if ok:
        v = _violation(B, n, m, xlo, b, w, stage, nf, gscale)
    return v


def _eliminate(w, n, m, z, k):
    """The k x k system at AA solved for its right side at ``z`` (in place) by Gaussian
    elimination with partial pivoting; False when singular (a pivot at most QP_PIVOT times
    the largest entry: dependent columns)."""
    AA = _layout(n, m)[9]
    big = 0.0
    for i in range(k * k):
        e = abs(w[AA + i])
        if e > big:
            big = e
    if big == 0.0:
        return False
    for c in range(k):
        p = c
        pv = abs(w[AA + c * k + c])
        for i in range(c + 1, k):
            e = abs(w[AA + i * k + c])
            if e > pv:
                p = i
                pv = e
        if pv <= QP_PIVOT * big:
            return False
        if p != c:
            for j in range(k):
                tmp = w[AA + c * k + j]
                w[AA + c * k + j] = w[AA + p * k + j]
                w[AA + p * k + j] = tmp
            tmp = w[z + c]
            w[z + c] = w[z + p]
            w[z + p] = tmp
        for i in range(c + 1, k):
            f = w[AA + i * k + c] / w[AA + c * k + c]
            for j in range(c, k):
                w[AA + i * k + j] = w[AA + i * k + j] - f * w[AA + c * k + j]
            w[z + i] = w[z + i] - f * w[z + c]
    for c in range(k - 1, -1, -1):
        s = w[z + c]
        for j in range(c + 1, k):
            s = s - w[AA + c * k + j] * w[z + j]
        w[z + c] = s / w[AA + c * k + c]
    return True


def _violation(B, n, m, xlo, b, w, stage, nf, gscale):
    """The point from the solved system (stage 1: x_F from Z1 into cx, then B x - tau into r;
    stage 2: x_F = B_F^T lam into cx, mu into MU) and its violation: of the bounds by the
    free entries, of the signs by the bound multipliers (>= 0 at a lower bound, <= 0 at an
    upper one; relative to 1 + |B^T lam|) or by the gradient (stage 1, over ``gscale``)."""
    _, _, _, ST, CX, MU, R, ID, Z1, _ = _layout(n, m)
    v = 0.0
    if stage == 1:  # x_F; then B x - tau into r
        for q in range(nf):
            iq = int(w[ID + q])
            zq = w[Z1 + q]
            w[CX + iq] = zq
            e = zq - 1.0
            if xlo[iq] - zq > e:
                e = xlo[iq] - zq
            if e > v:
                v = e
        for j in range(m):
            s = -b[j]
            for i in range(n):
                s = s + B[j * n + i] * w[CX + i]
            w[R + j] = s
    for i in range(n):  # B^T lam (stage 2), the gradient (stage 1)
        g = 0.0
        for j in range(m):
            g = g + B[j * n + i] * w[R + j]
        st = w[ST + i]
        if stage == 1:
            e = 0.0 if st == 0 else (g if st == 2 else -g) / gscale
        elif st == 0:
            w[CX + i] = g
            w[MU + i] = 0.0
            e = g - 1.0
            if xlo[i] - g > e:
                e = xlo[i] - g
        else:
            mu = w[CX + i] - g
            w[MU + i] = mu
            e = (mu if st == 2 else -mu) / (1.0 + abs(g))
        if e > v:
            v = e
    return v


def _stage1_start(B, n, m, xlo, tau, x, w):
    """After phase 0: stage 1's start, guess = the bounds phase 0's best point x reached,
    x1 = 0; returns the gradient's scale bmax (bmax + max|tau|) (1 if that is 0)."""
    GS, X1, _, _, _, _, _, _, _, _ = _layout(n, m)
    bmax = 0.0
    for i in range(m * n):
        if abs(B[i]) > bmax:
            bmax = abs(B[i])
    tmax = 0.0
    for j in range(m):
        if abs(tau[j]) > tmax:
            tmax = abs(tau[j])
    gscale = bmax * (bmax + tmax)
    if gscale == 0.0:
        gscale = 1.0
    for i in range(n):
        w[GS + i] = 2.0 if x[i] >= 1.0 else (1.0 if x[i] <= xlo[i] else 0.0)
        w[X1 + i] = 0.0
    return gscale


def _target(B, n, m, tau, w):
    """After phase 1: stage 1's joint torque B x1 into TG, or tau when within QP_REACH of
    it (stage 2's b)."""
    _, X1, TG, _, _, _, _, _, _, _ = _layout(n, m)
    dist2 = 0.0
    norm = 0.0
    for j in range(m):
        s = 0.0
        for i in range(n):
            s = s + B[j * n + i] * w[X1 + i]
        w[TG + j] = s
        dist2 = dist2 + (s - tau[j]) * (s - tau[j])
        norm = norm + tau[j] * tau[j]
    if math.sqrt(dist2) <= QP_REACH * (1.0 + math.sqrt(norm)):
        for j in range(m):
            w[TG + j] = tau[j]


def qp_scaled(A, M, lo):
    """``(B, xlo)`` of :func:`bounded_qp` for A (m x n, flat row-major), maxima M and lower
    bounds lo (n each): B = A diag(M), xlo = lo/M (floats, in this order of operations)."""
    n = len(M)
    m = len(A) // n
    B = [0.0] * (m * n)
    for j in range(m):
        for i in range(n):
            B[j * n + i] = float(A[j * n + i]) * float(M[i])
    xlo = [float(lo[i]) / float(M[i]) for i in range(n)]
    return B, xlo


def qp_allocate(A, M, lo, tau):
    """T (a list) for joint torques ``tau`` (m), A (m x n, flat row-major), maxima M and
    lower bounds lo (n each): :func:`bounded_qp` in T's units (T = x M)."""
    n = len(M)
    m = len(tau)
    B, xlo = qp_scaled(A, M, lo)
    x = np.zeros(n)
    bounded_qp(np.array(B), n, m, np.array(xlo), np.array(tau, dtype=float), x,
               np.zeros(qp_workspace(n, m)), 0)
    return [float(x[i]) * float(M[i]) for i in range(n)]


class BoundedQP:
    """min sum (T/M)^2 s.t. A T = tau (or the nearest reachable tau), lo <= T <= M."""

    def __init__(self, A, M, lo=None):
        self.A = np.atleast_2d(np.asarray(A, float))
        self.M = np.asarray(M, float).reshape(-1)
        m, n = self.A.shape
        if self.M.size != n:
            raise ValueError(f"{n} actuators but {self.M.size} maxima")
        self.hi = self.M.copy()
        self.lo = -self.M.copy() if lo is None else np.asarray(lo, float).reshape(n)
        self.w = self.M ** 2  # W = diag(M^2): the inverse weights of the objective
        AW = self.A * self.w
        self._K = AW.T @ np.linalg.inv(AW @ self.A.T)  # closed form T = K tau
        self._args = ([float(v) for v in self.A.ravel()], [float(v) for v in self.M],
                      [float(v) for v in self.lo])

    def solve(self, tau) -> np.ndarray:
        """The kernel's solution (:func:`qp_allocate`, run by Python)."""
        A, M, lo = self._args
        tau = [float(v) for v in np.asarray(tau, float).reshape(-1)]
        return np.array(qp_allocate(A, M, lo, tau))

    # -- the independent path: scipy, then an exact polish -----------------------------------
    def _kkt(self, tau, free, fixed_vals):
        """Minimise sum (T/M)^2 over the free entries with the others fixed (exact)."""
        T = fixed_vals.copy()
        r = tau - self.A[:, ~free] @ T[~free]
        Af = self.A[:, free]
        wf = self.w[free]
        AW = Af * wf
        S = AW @ Af.T
        lam = np.linalg.lstsq(S, r, rcond=None)[0]
        T[free] = wf * (Af.T @ lam)
        return T, lam

    def solve_scipy(self, tau, polish: bool = True) -> np.ndarray:
        """The two stages by scipy: ``lsq_linear`` (BVLS) and SLSQP (then :meth:`_polish`)."""
        from scipy.optimize import lsq_linear, minimize

        tau = np.asarray(tau, float).reshape(-1)
        st1 = lsq_linear(self.A, tau, bounds=(self.lo, self.hi), method="bvls", tol=1e-14)
        target = tau
        if np.linalg.norm(self.A @ st1.x - tau) > QP_REACH * (1.0 + np.linalg.norm(tau)):
            target = self.A @ st1.x
        x0 = np.clip(self._K @ target, self.lo, self.hi)
        inv_w = 1.0 / self.w
        res = minimize(lambda T: float(np.sum(T * T * inv_w)), x0,
                       jac=lambda T: 2.0 * T * inv_w, method="SLSQP",
                       bounds=list(zip(self.lo, self.hi)),
                       constraints=[{"type": "eq", "fun": lambda T: self.A @ T - target,
                                     "jac": lambda T: self.A}],
                       options={"ftol": 1e-15, "maxiter": 200})
        T = np.clip(res.x, self.lo, self.hi)
        return self._polish(target, T) if polish else T

    def _polish(self, tau, T):
        """Exact optimum on the active set that ``T`` suggests (kept only if it checks)."""
        scale = np.maximum(self.M, 1e-300)
        at_hi = np.abs(T - self.hi) <= 1e-7 * scale
        at_lo = np.abs(T - self.lo) <= 1e-7 * scale
        free = ~(at_hi | at_lo)
        fixed = np.where(at_hi, self.hi, np.where(at_lo, self.lo, 0.0))
        if not free.any():
            return fixed if np.allclose(self.A @ fixed, tau, atol=1e-9) else T
        Tp, lam = self._kkt(tau, free, fixed)
        tol = 1e-12 * scale
        if np.any(Tp > self.hi + tol) or np.any(Tp < self.lo - tol):
            return T
        if not np.allclose(self.A @ Tp, tau, rtol=1e-10, atol=1e-10):
            return T
        # bound multipliers: grad f - A^T lam = mu (mu <= 0 at an upper bound, >= 0 at lower)
        mu = 2.0 * Tp / self.w - self.A.T @ (2.0 * lam)
        if np.any(mu[at_hi] > 1e-9) or np.any(mu[at_lo] < -1e-9):
            return T
        return np.clip(Tp, self.lo, self.hi)
