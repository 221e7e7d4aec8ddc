"""Bounded QP allocation (`allocation` config `qp`, blocks/leg/qp.py).

Facts checked: without an active bound scipy's path (SLSQP + exact polish) equals the
closed-form weighted 2-norm allocation of Appendix A.5; with a unilateral biarticular muscle
it equals the Eq. 3.23 fold (the exact optimum with T_bi >= 0); with active bounds the result
satisfies the KKT conditions and beats every feasible point of a dense scan of the solution
line; an unreachable demand gets the nearest reachable joint torque; the block in a diagram
equals mono_bi where no bound is active.
"""
from __future__ import annotations

import numpy as np
import pytest

from legcosim.blocks.leg.allocation import Allocation, allocate_2norm, unilateral
from legcosim.blocks.leg.qp import BoundedQP

A = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
M = np.array([2.0, 3.0, 1.5])


@pytest.mark.parametrize("tau", [[0.5, 1.0], [1.0, -0.3], [2.5, 3.5], [-1.2, -2.0]])
def test_scipy_path_equals_closed_form_without_active_bounds(tau):
    q = BoundedQP(A, M)
    T = q.solve_scipy(tau)
    want = allocate_2norm(tau, M)
    assert np.all(np.abs(want) < M)  # the case: no bound active
    assert np.max(np.abs(T - want)) <= 1e-12


@pytest.mark.parametrize("tau", [[-1.0, 2.0], [0.3, -0.8], [-2.0, -1.0]])
def test_unilateral_bi_equals_the_eq_3_23_fold(tau):
    q = BoundedQP(A, M, lo=[-M[0], -M[1], 0.0])
    T = q.solve_scipy(tau)
    want = unilateral(allocate_2norm(tau, M))
    assert want[2] == 0.0 and np.all(np.abs(want) <= M)
    assert np.max(np.abs(T - want)) <= 1e-12


def _line_scan(tau, lo, hi, n=200001):
    """Independent optimum: every T with A T = tau is T_p + s (1, 1, -1)."""
    Tp = np.array([tau[0], tau[1], 0.0])
    s = np.linspace(-10, 10, n)
    T = Tp[None, :] + s[:, None] * np.array([1.0, 1.0, -1.0])[None, :]
    ok = np.all((T >= lo - 1e-12) & (T <= hi + 1e-12), axis=1)
    f = np.sum((T / M) ** 2, axis=1)
    f[~ok] = np.inf
    return T[np.argmin(f)], float(np.min(f))


@pytest.mark.parametrize("tau", [[3.4, 1.0], [2.9, -1.0], [-2.9, 1.0], [3.3, 4.2], [0.5, 4.4]])
def test_active_bounds_beat_a_dense_scan(tau):
    lo = -M
    assert np.any(np.abs(allocate_2norm(tau, M)) > M)  # the case: a bound is active
    q = BoundedQP(A, M, lo=lo)
    T = q.solve(tau)
    assert np.allclose(A @ T, tau, atol=1e-10)
    assert np.all(T <= M + 1e-12) and np.all(T >= lo - 1e-12)
    f = float(np.sum((T / M) ** 2))
    Ts, fs = _line_scan(tau, lo, M)
    assert f <= fs + 1e-12
    assert np.max(np.abs(T - Ts)) < 1e-3  # the scan's grid step is 1e-4
    # the 2-norm allocation followed by clipping (the thesis) misses the demand here
    clipped = np.clip(allocate_2norm(tau, M), -M, M)
    assert np.max(np.abs(A @ clipped - tau)) > 1e-3


def test_unreachable_demand_gets_the_nearest_reachable_torque():
    q = BoundedQP(A, M)
    T = q.solve([10.0, 10.0])
    assert np.allclose(T, M)  # every actuator at its maximum: tau = (3.5, 4.5)
    T = q.solve([10.0, -10.0])
    # nearest point of the zonotope to (10, -10): T0 = 2, T1 = -3, T2 chosen by the norm
    assert np.allclose(A @ T, [2.0 + T[2], -3.0 + T[2]])
    assert abs(T[0] - 2.0) < 1e-9 and abs(T[1] + 3.0) < 1e-9


def test_block_config_qp_equals_mono_bi_inside_the_bounds():
    kw = dict(leg="stance", T_max=list(M))
    qp = Allocation("a", **kw, config="qp")
    mb = Allocation("b", **kw, config="mono_bi")
    for b in (qp, mb):
        b.in_widths, b.out_widths = [2], [3]
        b.setup()
    rng = np.random.default_rng(1)
    for _ in range(200):
        tau = rng.uniform(-2.0, 2.0, 2)
        a, = qp.outputs(0.0, tau)
        b, = mb.outputs(0.0, tau)
        T = allocate_2norm(tau, M)
        if np.all(np.abs(T) < M) and T[2] >= 0:
            assert np.max(np.abs(a - b)) <= 1e-12
        assert np.all(a <= M + 1e-12) and a[2] >= -1e-12
        assert np.allclose(A @ a, tau, atol=1e-9) or np.any(np.abs(np.abs(a) - M) < 1e-9)
