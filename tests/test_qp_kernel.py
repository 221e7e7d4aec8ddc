"""The bounded-QP kernel (blocks/leg/qp.py: both stages by exact active sets in plain float
loops) against scipy's independent path and the KKT conditions, and in the case1_muscle
diagram: compiled, bit for bit the interpreted loop; along a whole run near the threshold,
the same trace as the scipy path the block used before the kernel.

Facts checked on seeded random problems of the block's three layouts (swing, unilateral
stance, stance with the hip pair; random maxima, demands inside the bounds, with active bounds
and out of reach): T equals scipy's (BVLS + SLSQP, polished) to 1e-9; the KKT conditions of
both stages hold to 1e-12 (checked by numpy code of their own: feasibility, stage 1's gradient
signs, stage 2's stationarity and bound-multiplier signs with multipliers found by least
squares); a reachable demand is met (A T = tau to rounding), an unreachable one gets
lsq_linear's nearest reachable joint torque; the stage-2 enumeration alone (phase 3 of
``bounded_qp``) finds the optimum from the farthest start; the ``allocation`` block's kernel
(config qp) gives ``BoundedQP.solve`` to the bit.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from legcosim.blocks.leg import allocation, qp
from legcosim.blocks.leg.qp import BoundedQP, allocation_layout
from legcosim.runner.api import library as api
from legcosim.runner.engine import jit

from ._loops import LEG_CASES, assert_leg_outcome, run_file_both

ROOT = Path(__file__).resolve().parents[1]
LAYOUTS = {"swing": (False, False), "stance": (False, True), "hip_pair": (True, True)}


def _problems(hip_pair, unilateral, count=300, seed=7):
    """(A, M, lo, tau): maxima 0.5..3; demands that are the joint torques of a point of the
    box near a vertex (often with active bounds at the optimum) or near its centre (mostly
    inside the bounds), and normal ones four maxima wide (mostly out of reach); with the hip
    pair the pelvis row's demand is set to 0 (as in the block) in most."""
    rng = np.random.default_rng(seed + 10 * hip_pair + unilateral)
    A = np.array(allocation_layout(hip_pair))
    m, n = A.shape
    for k in range(count):
        M = rng.uniform(0.5, 3.0, n)
        if k % 4 == 0:
            M[:] = M[0]  # equal maxima, as in the shipped diagrams
        lo = -M.copy()
        if unilateral:
            lo[2] = 0.0
        kind = k % 3
        if kind == 2:  # mostly out of reach
            tau = rng.normal(0.0, 4.0 * M.mean(), m)
        elif kind == 1:  # reachable: a point of the box near its centre
            tau = A @ (lo + (M - lo) * rng.uniform(0.35, 0.65, n))
        else:  # reachable: a point of the box near a vertex (bounds active at the optimum)
            u = np.clip(rng.integers(0, 2, n) + rng.normal(0.0, 0.15, n), 0.0, 1.0)
            tau = A @ (lo + (M - lo) * u)
        if hip_pair and k % 5:
            tau[2] = 0.0
        yield A, M, lo, tau


def kkt(A, M, lo, tau, T):
    """Violations (feasibility, stage 1, stage 2) of the two-stage problem's optimality
    conditions at T, in x = T/M (B = A diag(M)); stage 2's multipliers: least squares on the
    free columns plus any bound ones (a vertex of the multiplier set), the best found."""
    B = A * M
    x, xlo = T / M, lo / M
    m, n = B.shape
    at_lo, at_hi = x <= xlo + 1e-12, x >= 1.0 - 1e-12
    free = ~(at_lo | at_hi)
    feas = max(0.0, float(np.max(xlo - x)), float(np.max(x - 1.0)))
    g = B.T @ (B @ x - tau) / (np.max(np.abs(B)) * (np.max(np.abs(B)) + np.max(np.abs(tau))))
    s1 = max([0.0] + list(np.abs(g[free])) + list(-g[at_lo]) + list(g[at_hi]))
    bound = np.flatnonzero(~free)
    s2 = math.inf
    for r in range(len(bound) + 1):
        for J in itertools.combinations(bound, r):
            cols = free.copy()
            cols[list(J)] = True
            if np.linalg.matrix_rank(B[:, cols]) < m:
                continue
            lam = np.linalg.lstsq(B[:, cols].T, x[cols], rcond=None)[0]
            g2 = B.T @ lam
            mu = (x - g2) / (1.0 + np.abs(g2))
            rest_lo, rest_hi = at_lo & ~cols, at_hi & ~cols
            v = max([0.0] + list(np.abs((x - g2)[cols])) + list(-mu[rest_lo]) +
                    list(mu[rest_hi]))
            s2 = min(s2, v)
    return feas, s1, s2


def _lsq_target(A, M, lo, tau):
    from scipy.optimize import lsq_linear

    return A @ lsq_linear(A, tau, bounds=(lo, M), method="bvls", tol=1e-14).x


@pytest.mark.parametrize("layout", LAYOUTS)
def test_kernel_equals_scipy_and_satisfies_kkt(layout):
    seen = {"inside": 0, "active": 0, "unreachable": 0}
    for A, M, lo, tau in _problems(*LAYOUTS[layout]):
        q = BoundedQP(A, M, lo)
        T = q.solve(tau)
        Ts = q.solve_scipy(tau)
        assert np.max(np.abs(T - Ts)) <= 1e-9 * np.max(M), (tau, M, T, Ts)
        feas, s1, s2 = kkt(A, M, lo, tau, T)
        assert max(feas, s1, s2) <= 1e-12, (tau, M, T, feas, s1, s2)
        target = _lsq_target(A, M, lo, tau)
        if np.linalg.norm(target - tau) <= 1e-9 * (1.0 + np.linalg.norm(tau)):
            assert np.max(np.abs(A @ T - tau)) <= 1e-12 * (1.0 + np.max(np.abs(tau)))
            K = q._K @ tau
            seen["inside" if np.all((K <= M) & (K >= lo)) else "active"] += 1
        else:  # the nearest reachable joint torque (unique; the actuator torques need not be)
            assert np.max(np.abs(A @ T - target)) <= 1e-9 * np.max(M)
            seen["unreachable"] += 1
    assert min(seen.values()) >= 40, seen  # every kind of problem was met


def test_the_kkt_check_rejects_the_clipped_allocation():
    """The checker has teeth: the thesis' 2-norm allocation followed by clipping violates the
    conditions wherever a bound is active and the demand is reachable."""
    bad = 0
    for A, M, lo, tau in _problems(False, True, count=90):
        q = BoundedQP(A, M, lo)
        K = q._K @ tau
        reachable = np.linalg.norm(_lsq_target(A, M, lo, tau) - tau) <= 1e-9
        if np.all((K <= M) & (K >= lo)) or not reachable:
            continue
        assert max(kkt(A, M, lo, tau, np.clip(K, lo, M))) > 1e-6
        bad += 1
    assert bad >= 10


@pytest.mark.parametrize("layout", LAYOUTS)
def test_enumeration_finds_the_active_set_from_any_start(layout):
    """Stage 2's enumeration (phase 3 of ``bounded_qp``, the fallback when the active-set
    steps stop short) reaches the optimum that the steps found, from the farthest start
    (every entry at its upper bound)."""
    for A, M, lo, tau in itertools.islice(_problems(*LAYOUTS[layout], seed=11), 120):
        T = BoundedQP(A, M, lo).solve(tau)
        m, n = A.shape
        B = (A * M).ravel()
        xlo = lo / M
        b = A @ T
        x = np.zeros(n)
        w = np.zeros(qp.qp_workspace(n, m))
        w[:n] = 2.0  # the start: every entry at its upper bound
        v = qp.bounded_qp(B, n, m, xlo, b, x, w, 3)
        assert v <= qp.QP_TOL
        assert np.max(np.abs(x * M - T)) <= 1e-9 * np.max(M)


def test_the_kernel_is_the_block_s_solver_bit_for_bit():
    """``BoundedQP.solve`` (``qp_allocate``: B = A diag(M), xlo = lo/M, T = x M) is what the
    ``allocation`` block's kernel computes for config qp, to the bit, in every layout."""
    from legcosim.blocks.leg.allocation import Allocation

    for layout, (hip, uni) in LAYOUTS.items():
        for A, M, lo, tau in itertools.islice(_problems(hip, uni, seed=3), 60):
            blk = Allocation(leg="stance" if uni else "swing", config="qp", T_max=M,
                             hip_pair=hip)
            blk.setup()
            if hip and tau[2] != 0.0:
                continue  # the block's pelvis row demands 0
            u = (tau[:2], np.zeros(2)) if hip else (tau[:2],)
            (T,) = blk.outputs(0.0, *u)
            want = BoundedQP(A, M, lo).solve(tau)
            assert np.array_equal(T.view(np.int64), want.view(np.int64)), layout


QP = ["alloc_st.config=qp", "alloc_sw.config=qp"]


@pytest.mark.skipif(not jit.available(), reason="numba is a dependency")
@pytest.mark.parametrize("case", LEG_CASES)
def test_case1_muscle_qp_compiled_equals_interpreted_bit_for_bit(case):
    over, t_end = LEG_CASES[case]
    _, _, c = run_file_both(str(ROOT / "diagrams" / "case1_muscle.yaml"), over + QP, t_end)
    assert_leg_outcome(c, case, t_end)


def _scipy_bounded_qp(B, n, m, xlo, tau, x, w, start):
    """``qp.bounded_qp`` (the block's QP, in x = T/M: B = A diag(M), bounds xlo <= x <= 1) as
    the block did it before the kernel: the closed form when it is within the bounds, else
    scipy (``BoundedQP.solve_scipy``), on the same problem (A = B, M = 1, lo = xlo)."""
    q = BoundedQP(np.reshape(B, (m, n)), np.ones(n), xlo)
    x0 = q._K @ np.asarray(tau)
    if np.all(x0 <= q.hi) and np.all(x0 >= q.lo):
        x[:n] = x0
    else:
        x[:n] = q.solve_scipy(np.asarray(tau))
    return 0.0


@pytest.mark.skipif(not jit.available(), reason="numba is a dependency")
def test_case1_muscle_qp_run_near_the_threshold_equals_the_scipy_path(monkeypatch):
    """A whole 1 s run at 69 N (the QP threshold is about there; the stance demand is out of
    reach on hundreds of ticks): the compiled kernel's run and the interpreted run with scipy
    allocating end the same way and their traces agree to 1e-9."""
    path = str(ROOT / "diagrams" / "case1_muscle.yaml")
    over = ["force.F=69"] + QP
    _, c = api.run(path, overrides=over, engine="compiled")
    monkeypatch.setattr(allocation, "bounded_qp", _scipy_bounded_qp)  # (the python engine)
    _, s = api.run(path, overrides=over, engine="python")
    assert (s.status, s.failed_at, s.failed_block) == (c.status, c.failed_at, c.failed_block)
    x, y = s.traces.to_numpy(), c.traces.to_numpy()
    assert x.shape == y.shape
    scale = np.maximum(1.0, np.max(np.abs(x), axis=0))
    assert np.max(np.abs(x - y) / scale) <= 1e-9
