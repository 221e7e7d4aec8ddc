"""The one zero-order-hold discretisation (``blocks.discrete.zoh``): closed forms, a 50-digit
matrix exponential, scipy's ``cont2discrete``, and that every block discretising a linear
system uses it."""
import math

import mpmath
import numpy as np
import pytest
from scipy.signal import cont2discrete

from legcosim.blocks.discrete import zoh


def test_closed_forms():
    # first-order lag T x' = -x + K u: Phi = exp(-dt/T), Gamma = K (1 - exp(-dt/T))
    T, K, dt = 0.05, 3.0, 1e-3
    Phi, Gam = zoh(np.array([[-1 / T]]), np.array([[K / T]]), dt)
    assert abs(Phi[0, 0] - math.exp(-dt / T)) < 1e-16
    assert abs(Gam[0, 0] - K * -math.expm1(-dt / T)) < 1e-15
    # double integrator x'' = u: Phi = [[1, dt], [0, 1]], Gamma = [dt^2/2, dt] (exact)
    Phi, Gam = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 0.01)
    np.testing.assert_allclose(Phi, [[1.0, 0.01], [0.0, 1.0]], rtol=0, atol=1e-17)
    np.testing.assert_allclose(Gam, [[0.5e-4], [0.01]], rtol=1e-15, atol=0)
    # undamped oscillator x'' = -w^2 x + u
    w, dt = 7.0, 0.02
    Phi, Gam = zoh(np.array([[0.0, 1.0], [-w * w, 0.0]]), np.array([[0.0], [1.0]]), dt)
    c, s = math.cos(w * dt), math.sin(w * dt)
    np.testing.assert_allclose(Phi, [[c, s / w], [-w * s, c]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(Gam[:, 0], [(1 - c) / w**2, s / w], rtol=1e-13, atol=0)


def _mp_zoh(A, B, dt):
    n, m = B.shape
    mpmath.mp.dps = 50
    M = mpmath.zeros(n + m, n + m)
    for r in range(n):
        for c in range(n):
            M[r, c] = mpmath.mpf(float(A[r, c])) * mpmath.mpf(dt)
        for c in range(m):
            M[r, n + c] = mpmath.mpf(float(B[r, c])) * mpmath.mpf(dt)
    E = mpmath.expm(M)
    return (np.array([[float(E[r, c]) for c in range(n)] for r in range(n)]),
            np.array([[float(E[r, c]) for c in range(n, n + m)] for r in range(n)]))


@pytest.mark.parametrize("seed", range(6))
def test_matches_a_50_digit_matrix_exponential_and_cont2discrete(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 5)), int(rng.integers(1, 3))
    A = rng.normal(scale=20.0, size=(n, n))
    B = rng.normal(size=(n, m))
    dt = float(10 ** rng.uniform(-4, -2))
    Phi, Gam = zoh(A, B, dt)
    Pm, Gm = _mp_zoh(A, B, dt)
    scale = max(1.0, np.abs(Pm).max())
    assert np.abs(Phi - Pm).max() < 1e-14 * scale
    assert np.abs(Gam - Gm).max() < 1e-14 * scale * max(1.0, np.abs(Gm).max())
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(n), np.zeros((n, m))), dt, method="zoh")
    np.testing.assert_allclose(Phi, Ad, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Gam, Bd, rtol=1e-13, atol=1e-18)


def test_the_blocks_use_this_one_helper():
    from legcosim.blocks.generic import StateSpace, TransferFunction
    from legcosim.blocks.leg import motor, muscle
    from legcosim.blocks.leg.motor import DCMotor, motor_matrices

    assert motor.zoh is zoh and muscle.zoh is zoh
    A, B = np.array([[-2.0, 1.0], [0.0, -5.0]]), np.array([[0.0], [1.0]])
    ss = StateSpace(dt=2e-3, A=A, B=B, C=[1.0, 0.0])
    ss.widths([1])
    ss.setup()
    Phi, Gam = zoh(A, B, 2e-3)
    assert np.array_equal(ss._Phi, Phi) and np.array_equal(ss._Gam, Gam)
    tf = TransferFunction(dt=1e-3, num=[1.0], den=[0.1, 1.0])
    tf.setup()
    assert tf._Phi[0, 0] == zoh(np.array([[-10.0]]), np.array([[1.0]]), 1e-3)[0][0, 0]
    m = DCMotor(dt=1e-3)
    m.setup()
    Am, Bm = motor_matrices(m.J, m.b, m.Kt, m.Ke, m.L, m.R)
    Phi, Gam = zoh(Am, Bm, 1e-3)
    assert np.array_equal(m.Phi, Phi) and np.array_equal(m.Gam, Gam)
