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

The kernel (:func:`bounded_qp`, plain float loops that numba compiles; the block's Python
path runs the same functions) solves both stages exactly by their active sets. In the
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


def _point(stage, B, n, m, xlo, b, state, x, mu, gscale, w):
    """The point of one active set (``state[i]``: 0 free, 1 at the lower bound, 2 at the
    upper one; the fixed entries are put at their bounds in x), with r = b - B_fixed x_fixed:

    * stage 2: the minimum of |x|^2 on {B x = b} with the free entries unbounded:
      x_F = B_F^T lam, (B_F B_F^T) lam = r (m x m), the bound multipliers into mu (0 where
      free); needs at least m free entries;
    * stage 1: the least-squares point, (B_F^T B_F) x_F = B_F^T r (nf x nf), at most m free
      entries (the gradient's violations scaled by ``gscale``).

    Both systems by Gaussian elimination with partial pivoting (a pivot below QP_PIVOT times
    the largest entry: dependent columns). Returns the violation of the module docstring's
    conditions (math.inf: the free columns do not span / are dependent). Scratch:
    ``w[:n + 3*m + m*m]``."""
    r = w[:m]
    for j in range(m):
        r[j] = b[j]
    nf = 0
    for i in range(n):
        st = state[i]
        if st == 0:
            nf += 1
        else:
            v = xlo[i] if st == 1 else 1.0
            x[i] = v
            for j in range(m):
                r[j] = r[j] - B[j * n + i] * v
    idx = w[m:m + n]  # stage 1: the free entries
    if stage == 2:
        if nf < m:
            return math.inf
        k = m
        z = r  # r, then lam
        a = w[2 * m + n:2 * m + n + m * m]
        for j in range(m):
            for c in range(j, m):
                s = 0.0
                for i in range(n):
                    if state[i] == 0:
                        s = s + B[j * n + i] * B[c * n + i]
                a[j * m + c] = s
                a[c * m + j] = s
    else:
        if nf > m:
            return math.inf
        k = nf
        z = w[m + n:m + n + nf]  # B_F^T r, then x_F
        a = w[2 * m + n:2 * m + n + nf * nf]
        q = 0
        for i in range(n):
            if state[i] == 0:
                idx[q] = i
                q += 1
        for q in range(nf):
            iq = int(idx[q])
            for c in range(q, nf):
                ic = int(idx[c])
                s = 0.0
                for j in range(m):
                    s = s + B[j * n + iq] * B[j * n + ic]
                a[q * nf + c] = s
                a[c * nf + q] = s
            s = 0.0
            for j in range(m):
                s = s + B[j * n + iq] * r[j]
            z[q] = s
    if k > 0:  # a z = (the right side in z): z becomes the solution
        big = 0.0
        for i in range(k * k):
            if abs(a[i]) > big:
                big = abs(a[i])
        if big == 0.0:
            return math.inf
        for c in range(k):
            p = c
            pv = abs(a[c * k + c])
            for i in range(c + 1, k):
                if abs(a[i * k + c]) > pv:
                    p = i
                    pv = abs(a[i * k + c])
            if pv <= QP_PIVOT * big:
                return math.inf
            if p != c:
                for j in range(k):
                    tmp = a[c * k + j]
                    a[c * k + j] = a[p * k + j]
                    a[p * k + j] = tmp
                tmp = z[c]
                z[c] = z[p]
                z[p] = tmp
            for i in range(c + 1, k):
                f = a[i * k + c] / a[c * k + c]
                for j in range(c, k):
                    a[i * k + j] = a[i * k + j] - f * a[c * k + j]
                z[i] = z[i] - f * z[c]
        for c in range(k - 1, -1, -1):
            s = z[c]
            for j in range(c + 1, k):
                s = s - a[c * k + j] * z[j]
            z[c] = s / a[c * k + c]
    viol = 0.0
    if stage == 2:
        for i in range(n):
            g = 0.0
            for j in range(m):
                g = g + B[j * n + i] * z[j]
            st = state[i]
            if st == 0:
                x[i] = g
                mu[i] = 0.0
                e = g - 1.0
                if xlo[i] - g > e:
                    e = xlo[i] - g
            else:
                mu[i] = x[i] - g
                e = (mu[i] if st == 2 else -mu[i]) / (1.0 + abs(g))
            if e > viol:
                viol = e
        return viol
    for q in range(nf):
        iq = int(idx[q])
        x[iq] = z[q]
        e = z[q] - 1.0
        if xlo[iq] - z[q] > e:
            e = xlo[iq] - z[q]
        if e > viol:
            viol = e
    d = w[2 * m + n + m * m:3 * m + n + m * m]
    for j in range(m):
        s = -b[j]
        for i in range(n):
            s = s + B[j * n + i] * x[i]
        d[j] = s
    for i in range(n):
        st = state[i]
        if st != 0:
            g = 0.0
            for j in range(m):
                g = g + B[j * n + i] * d[j]
            e = (g if st == 2 else -g) / gscale
            if e > viol:
                viol = e
    return viol


def qp_workspace(n, m):
    """The number of scratch floats :func:`bounded_qp` needs for n actuators and m rows."""
    return 7 * n + 4 * m + m * m


def bounded_qp(B, n, m, xlo, tau, x, w):
    """The two-stage problem in x = T/M (B = A diag(M), m x n flat row-major; bounds
    xlo <= x <= 1; tau: m): the solution into ``x[:n]``. ``w``: scratch of at least
    :func:`qp_workspace` floats (nothing is read from it before it is written).

    In the order of the module docstring, four phases (each ends the solve when it reaches
    the optimum):

    0. stage 2 on b = tau by primal-dual active-set steps from the closed form (all entries
       free): the bounds the point violates become active, a bound whose multiplier has the
       wrong sign is released; the best point into x, its active set into ``guess``;
    1. stage 1 on tau by enumerating the active sets nearest to ``guess`` (the bounds that
       phase 0's best point reached) first, into x1; its joint torque is the target (tau
       itself when it is within QP_REACH of it);
    2. stage 2 on the target by the steps of phase 0;
    3. stage 2 on the target by enumerating the sets nearest to phase 2's ``guess``.

    An enumeration visits the sets at distance 0 (stage 1 only), 1, ... n from ``guess``: at
    distance ``dist`` the entries in a bit mask of ``dist`` bits differ from ``guess``, entry
    i by 1 or 2 states (0 free, 1 lower, 2 upper, cyclically) as the next bit of ``sub``
    says; it stops at the first set within QP_TOL, else keeps the one of least violation."""
    guess = w[:n]
    x1 = w[n:2 * n]
    target = w[2 * n:2 * n + m]
    state = w[2 * n + m:3 * n + m]
    nxt = w[3 * n + m:4 * n + m]
    cx = w[4 * n + m:5 * n + m]
    mu = w[5 * n + m:6 * n + m]
    rest = w[6 * n + m:]
    for i in range(n):
        x[i] = 0.0
        guess[i] = 0.0
    b = tau
    best = math.inf
    gscale = 1.0
    for ph in range(4):
        for i in range(n):
            state[i] = 0.0
            nxt[i] = 0.0
            cx[i] = 0.0
            mu[i] = 0.0
        if ph == 0 or ph == 2:  # stage 2 by steps
            best = math.inf
            for _ in range(2 * n + 2):
                v = _point(2, B, n, m, xlo, b, state, cx, mu, 1.0, rest)
                if v < best:
                    best = v
                    for i in range(n):
                        x[i] = cx[i]
                        guess[i] = state[i]
                if v <= QP_TOL or v == math.inf:
                    break
                same = True
                for i in range(n):
                    st = state[i]
                    nw = st
                    if st == 0:
                        if cx[i] > 1.0 + QP_TOL:
                            nw = 2.0
                        elif cx[i] < xlo[i] - QP_TOL:
                            nw = 1.0
                    elif (st == 1 and mu[i] < -QP_TOL) or (st == 2 and mu[i] > QP_TOL):
                        nw = 0.0
                    nxt[i] = nw
                    if nw != st:
                        same = False
                if same:
                    break
                for i in range(n):
                    state[i] = nxt[i]
            if best <= QP_TOL:
                break
            if ph == 0:  # stage 1's start and scale
                for i in range(n):  # the bounds that stage 2's best step reached
                    guess[i] = 2.0 if x[i] >= 1.0 else (1.0 if x[i] <= xlo[i] else 0.0)
                    x1[i] = 0.0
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
            continue
        stage = 1 if ph == 1 else 2  # an enumeration
        xo = x1 if ph == 1 else x
        gs = gscale if ph == 1 else 1.0
        if ph == 1:
            best = math.inf
        done = False
        for dist in range(1 if stage == 2 else 0, n + 1):
            for mask in range(1 << n):
                bits = 0
                rem = mask
                while rem:
                    bits += rem & 1
                    rem = rem >> 1
                if bits != dist:
                    continue
                for sub in range(1 << dist):
                    nf = 0
                    nd = 0
                    for i in range(n):
                        st = int(guess[i])
                        if (mask >> i) & 1:
                            st = (st + 1 + ((sub >> nd) & 1)) % 3
                            nd += 1
                        state[i] = st
                        if st == 0:
                            nf += 1
                    if (nf < m) if stage == 2 else (nf > m):
                        continue
                    v = _point(stage, B, n, m, xlo, b, state, cx, mu, gs, rest)
                    if v < best:
                        best = v
                        for i in range(n):
                            xo[i] = cx[i]
                        if v <= QP_TOL:
                            done = True
                            break
                if done:
                    break
            if done:
                break
        if ph == 1:  # stage 1's joint torque: the target
            dist2 = 0.0
            norm = 0.0
            for j in range(m):
                s = 0.0
                for i in range(n):
                    s = s + B[j * n + i] * x1[i]
                target[j] = s
                dist2 = dist2 + (s - tau[j]) * (s - tau[j])
                norm = norm + tau[j] * tau[j]
            if math.sqrt(dist2) <= QP_REACH * (1.0 + math.sqrt(norm)):
                for j in range(m):
                    target[j] = tau[j]
            b = target
    for i in range(n):
        if x[i] > 1.0:
            x[i] = 1.0
        elif x[i] < xlo[i]:
            x[i] = xlo[i]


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
               np.zeros(qp_workspace(n, m)))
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
        """The kernel's solution (:func:`qp_allocate`)."""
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
