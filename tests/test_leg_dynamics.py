"""Leg dynamics against an independent sympy Euler-Lagrange derivation."""
import math

import numpy as np
import pytest
import sympy as sp

from legcosim.blocks.leg import dynamics as Dy
from legcosim.blocks.leg.dynamics import InverseDynamics
from legcosim.blocks.leg.kinematics import Links

RNG = np.random.default_rng(11)
LEGS = ("stance", "swing")


def _lagrange(leg):
    """tau(q, qd, qdd, params) from COM positions and cylinder inertias."""
    q0, q1, w0, w1, a0, a1 = sp.symbols("q0 q1 w0 w1 a0 a1")
    m1, m2, l1, l2, c1, c2, r1, r2, g = sp.symbols("m1 m2 l1 l2 c1 c2 r1 r2 g", positive=True)
    I1 = m1 * (r1 ** 2 / 4 + l1 ** 2 / 12)
    I2 = m2 * (r2 ** 2 / 4 + l2 ** 2 / 12)
    E = lambda a: sp.Matrix([sp.cos(a), sp.sin(a)])  # noqa: E731
    if leg == "stance":   # shank from the ankle at theta3 = q0, thigh at q0 + q1
        p_shank = c2 * E(q0)
        p_thigh = l2 * E(q0) + c1 * E(q0 + q1)
        bodies = [(m2, I2, p_shank, w0), (m1, I1, p_thigh, w0 + w1)]
    else:                 # hip at the origin; knee -> hip at theta1 = q0
        p_thigh = -c1 * E(q0)
        p_shank = -(l1 * E(q0) + c2 * E(q0 + q1))
        bodies = [(m1, I1, p_thigh, w0), (m2, I2, p_shank, w0 + w1)]
    qs, ws, As = (q0, q1), (w0, w1), (a0, a1)
    Tk = 0
    V = 0
    for m, I, p, om in bodies:
        v = sum((sp.diff(p, qq) * ww for qq, ww in zip(qs, ws)), sp.zeros(2, 1))
        Tk += m * (v.T * v)[0] / 2 + I * om ** 2 / 2
        V += m * g * p[1]
    L = Tk - V
    tau = []
    for qq, ww in zip(qs, ws):
        dLdw = sp.diff(L, ww)
        ddt = sum(sp.diff(dLdw, x) * xd for x, xd in zip(qs + ws, ws + As))
        tau.append(ddt - sp.diff(L, qq))
    args = (q0, q1, w0, w1, a0, a1, m1, m2, l1, l2, c1, c2, r1, r2, g)
    return sp.lambdify(args, tau, "math"), sp.lambdify(args[:4] + args[6:], Tk + V, "math")


SYM = {leg: _lagrange(leg) for leg in LEGS}


def random_links():
    m1, m2 = RNG.uniform(0.5, 5, 2)
    l1, l2 = RNG.uniform(0.1, 0.5, 2)
    return Links(m1, m2, l1, l2, RNG.uniform(0.2, 0.8) * l1, RNG.uniform(0.2, 0.8) * l2,
                 RNG.uniform(0.01, 0.05), RNG.uniform(0.01, 0.05), 9.81)


def pvals(L):
    return (L.m1, L.m2, L.l1, L.l2, L.c1, L.c2, L.r1, L.r2, L.g)


@pytest.mark.parametrize("leg", LEGS)
def test_inverse_dynamics_matches_euler_lagrange(leg):
    f, _ = SYM[leg]
    for i in range(30):
        L = Links() if i == 0 else random_links()
        q, qd, qdd = RNG.uniform(-3, 3, 2), RNG.uniform(-4, 4, 2), RNG.uniform(-20, 20, 2)
        ref = f(*q, *qd, *qdd, *pvals(L))
        assert Dy.inverse_dynamics(leg, q, qd, qdd, L) == pytest.approx(ref, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("leg", LEGS)
def test_energy_matches_euler_lagrange_and_parts(leg):
    _, En = SYM[leg]
    for _ in range(10):
        L = random_links()
        q, qd = RNG.uniform(-3, 3, 2), RNG.uniform(-4, 4, 2)
        assert Dy.energy(leg, q, qd, L) == pytest.approx(En(*q, *qd, *pvals(L)), abs=1e-12)
        D = Dy.mass_matrix(leg, q, L)
        assert np.allclose(D, D.T) and np.all(np.linalg.eigvalsh(D) > 0)
        assert Dy.bias(leg, q, qd, L) == pytest.approx(
            Dy.inverse_dynamics(leg, q, qd, np.zeros(2), L), abs=1e-12)
        assert Dy.gravity(leg, q, L) == pytest.approx(
            Dy.inverse_dynamics(leg, q, np.zeros(2), np.zeros(2), L), abs=1e-12)


@pytest.mark.parametrize("leg", LEGS)
def test_forward_dynamics_inverts_inverse_dynamics(leg):
    for _ in range(30):
        L = random_links()
        q, qd, qdd = RNG.uniform(-3, 3, 2), RNG.uniform(-4, 4, 2), RNG.uniform(-20, 20, 2)
        tau = Dy.inverse_dynamics(leg, q, qd, qdd, L)
        assert Dy.forward_dynamics(leg, q, qd, tau, L) == pytest.approx(qdd, rel=1e-9,
                                                                         abs=1e-9)


@pytest.mark.parametrize("leg", LEGS)
def test_energy_rate_equals_power(leg):
    # dE/dt = grad_q E . qd + grad_qd E . qdd (central differences) = qd . tau
    h = 1e-6
    for tau_scale in (0.0, 5.0):
        for _ in range(10):
            L = random_links()
            q, qd = RNG.uniform(-3, 3, 2), RNG.uniform(-4, 4, 2)
            tau = tau_scale * RNG.uniform(-1, 1, 2)
            qdd = Dy.forward_dynamics(leg, q, qd, tau, L)
            dE = sum((Dy.energy(leg, q + h * d, qd, L) - Dy.energy(leg, q - h * d, qd, L))
                     / (2 * h) * q_ for d, q_ in zip(np.eye(2), qd))
            dE += sum((Dy.energy(leg, q, qd + h * d, L) - Dy.energy(leg, q, qd - h * d, L))
                      / (2 * h) * a_ for d, a_ in zip(np.eye(2), qdd))
            assert dE == pytest.approx(float(qd @ tau), abs=1e-6)


def test_thesis_3_15_as_printed_is_wrong():
    # Eq. 3.15 adds h th3' and h th2' th3' to the (correct) h th3'^2 of Eq. 3.13
    L = Links()
    q, qd, qdd = np.array([1.5, 0.2]), np.array([-0.8, 1.1]), np.zeros(2)
    h = L.m1 * L.l2 * L.c1 * math.sin(q[1])
    tau2 = Dy.inverse_dynamics("stance", q, qd, qdd, L)[1]
    g2 = L.m1 * L.c1 * L.g * math.cos(q[0] + q[1])
    assert tau2 == pytest.approx(h * qd[0] ** 2 + g2, abs=1e-12)
    printed = h * qd[0] + h * (qd[0] ** 2 + qd[1] * qd[0]) + g2
    assert abs(printed - tau2) > 1e-2


def test_swing_gravity_uses_theta1():
    # Eq. 3.16 prints cos(theta3); with the leg hanging straight down (theta1 = 90 deg, knee 0)
    # gravity needs no torque at all
    L = Links()
    assert Dy.gravity("swing", [math.pi / 2, 0.0], L) == pytest.approx([0, 0], abs=1e-14)
    g = Dy.gravity("swing", [1.2, 0.3], L)
    ref0 = -(L.m1 * L.c1 + L.m2 * L.l1) * L.g * math.cos(1.2) - L.m2 * L.c2 * L.g * math.cos(1.5)
    assert g[0] == pytest.approx(ref0, abs=1e-12)


@pytest.mark.parametrize("leg", LEGS)
def test_block_matches_function(leg):
    b = InverseDynamics(leg=leg, m1=2.0, lc2=0.07)
    b.setup()
    L = Links(m1=2.0, lc2=0.07)
    q, qd, qdd = np.array([1.4, 0.3]), np.array([0.2, -0.5]), np.array([3.0, 1.0])
    (tau,) = b.outputs(0.0, q, qd, qdd)
    assert tau == pytest.approx(Dy.inverse_dynamics(leg, q, qd, qdd, L), abs=1e-14)
    assert tau == pytest.approx(SYM[leg][0](*q, *qd, *qdd, *pvals(L)), abs=1e-9)
