"""Bounded quadratic-program torque allocation (the thesis' future work, Sec. 5: "optimal
torque distribution with the actuator limits").

Problem (actuator torques T, n entries; joint-torque map A, m x n; maxima M; lower bounds lo,
0 for a muscle that only pulls, -M otherwise)::

    stage 1:  tau* = A T1,  T1 = argmin ||A T - tau||^2      s.t. lo <= T <= M
    stage 2:  T    = argmin sum_i (T_i / M_i)^2              s.t. A T = tau*, lo <= T <= M

Stage 1 is only needed when tau is outside the set of joint torques the actuators can give
(the zonotope A [lo, M]): tau* is then the reachable joint torque nearest to the demand; for
a reachable tau, tau* = tau. Stage 2 is the thesis' weighted 2-norm allocation with the bounds
as constraints instead of clipping afterwards.

Without active bounds the optimum is the closed form of the equality-constrained problem
(Lagrange: T = W A^T (A W A^T)^-1 tau with W = diag(M^2); ``allocation.allocate_2norm`` for
the 2 x 3 case), because the problem is convex and that point satisfies its KKT conditions;
:meth:`BoundedQP.solve` returns it directly when it is within the bounds. Otherwise stage 1
is scipy's bounded least squares (``lsq_linear``, BVLS) and stage 2 scipy's SLSQP, whose
result is then polished: with the bounds SLSQP found active held fixed, the remaining
equality-constrained problem is solved exactly by its KKT system (the same closed form on the
free variables), and the active set is checked (feasibility and the signs of the bound
multipliers) before the polished point replaces SLSQP's. ``solve(..., fast=False)`` always
goes through scipy (the tests use it to check scipy's path against the closed form).
"""
from __future__ import annotations

import numpy as np

__all__ = ["BoundedQP"]


class BoundedQP:
    """min sum (T/M)^2 s.t. A T = tau (or the nearest reachable tau), lo <= T <= hi."""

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

    # -- the closed form, on a subset of free actuators --------------------------------------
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

    def solve(self, tau, fast: bool = True) -> np.ndarray:
        tau = np.asarray(tau, float).reshape(-1)
        if fast:
            T0 = self._K @ tau
            if np.all(T0 <= self.hi) and np.all(T0 >= self.lo):
                return T0
        from scipy.optimize import lsq_linear, minimize

        st1 = lsq_linear(self.A, tau, bounds=(self.lo, self.hi), method="bvls", tol=1e-14)
        target = tau
        if np.linalg.norm(self.A @ st1.x - tau) > 1e-9 * (1.0 + np.linalg.norm(tau)):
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
        return self._polish(target, T)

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
