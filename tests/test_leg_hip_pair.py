"""The stance leg's hip pair #1 (e1/f1) and hip-knee biarticular pair #3 (e3/f3).

Facts checked: the moment arms are those of Eq. 3.1 / 3.46 on the stance geometry (finite
differences of wire lengths computed from the leg's forward kinematics); the torques are the
negative gradient of the wires' elastic energy with the free pelvis at its balance; the
allocation keeps T1 = -T3 (Eq. 3.30) and routes the knee overflow beyond #2 to #3 (Fig. 3.8);
the Eq. 3.23 fold of a negative T5 is unchanged; the hip gets no net torque.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from legcosim.blocks.leg import allocation as Al
from legcosim.blocks.leg.allocation import Allocation
from legcosim.blocks.leg.kinematics import fk_stance
from legcosim.blocks.leg.muscle import (MuscleForce, MuscleReference, _balance_sum,
                                        pelvis_balance, wire_layout)

R = 0.03
DEG = math.pi / 180.0
L1 = L2 = 0.2


def thigh_direction(q):
    """Direction knee -> hip from +x, from the positions (not from theta3 + theta2)."""
    hip = fk_stance(q, L1, L2)
    knee = np.array([L2 * math.cos(q[0]), L2 * math.sin(q[0])])
    d = hip - knee
    return math.atan2(d[1], d[0])


def knee_flexion(q):
    """Angle from the shank direction to the thigh direction (positive = flexion)."""
    knee = np.array([L2 * math.cos(q[0]), L2 * math.sin(q[0])])
    shank = math.atan2(knee[1], knee[0])
    return thigh_direction(q) - shank


def shortening(q):
    """How far e1 and e3 are wound onto their pulleys at pose q with the pelvis upright:
    r * hip angle (e1, Eq. 3.1) and r * (hip angle + knee angle) (e3, Eq. 3.46)."""
    psi = thigh_direction(q)
    return np.array([R * psi, R * (psi + knee_flexion(q))])


def test_moment_arms_by_finite_differences():
    names, S, src, _ = wire_layout("stance", hip=True)
    assert names == ("e4", "f4", "e2", "f2", "e5", "e1", "f1", "e3", "f3")
    assert src[5:] == (3, 3, 4, 4)
    h = 1e-6
    for q in ([95 * DEG, 10 * DEG], [80 * DEG, 22 * DEG], [75 * DEG, 5 * DEG]):
        q = np.array(q)
        J = np.zeros((2, 2))
        for j in range(2):
            dq = np.zeros(2)
            dq[j] = h
            J[:, j] = (shortening(q + dq) - shortening(q - dq)) / (2 * h)
        arms = R * S
        assert arms[5] == pytest.approx(J[0], abs=1e-8)      # e1
        assert arms[7] == pytest.approx(J[1], abs=1e-8)      # e3
        assert arms[6] == pytest.approx(-J[0], abs=1e-8)     # f1 opposes e1
        assert arms[8] == pytest.approx(-J[1], abs=1e-8)     # f3 opposes e3


def test_reference_displacements_follow_the_arms():
    m = MuscleReference(leg="stance", hip=True, f_pre=0.0, dt=1e-4)
    m.setup()
    T = np.array([0.5, -0.3, 0.2, -0.4, 0.4])
    q = np.array([85 * DEG, 12 * DEG])
    h = 1e-6
    x0 = m.outputs(0.0, T, q, np.zeros(2))[0]
    x1 = m.outputs(0.0, T, q + np.array([h, 0.0]), np.zeros(2))[0]
    x2 = m.outputs(0.0, T, q + np.array([0.0, h]), np.zeros(2))[0]
    fd = np.column_stack([(x1 - x0) / h, (x2 - x0) / h])
    assert fd[5:] == pytest.approx(R * np.array([[1, 1], [-1, -1], [1, 2], [-1, -2]]), abs=1e-7)
    # tensions of the pairs: (e - f) r_j = T1 and T3 (Eq. 3.1)
    f = m.outputs(0.0, T, q, np.zeros(2))[2]
    assert (f[5] - f[6]) * R == pytest.approx(T[3], abs=1e-12)
    assert (f[7] - f[8]) * R == pytest.approx(T[4], abs=1e-12)
    assert min(f) >= 0.0


def test_pelvis_balance_is_exact():
    rng = np.random.default_rng(3)
    for _ in range(500):
        c = rng.uniform(-40, 40, 4)
        hb = [1.0, -1.0, 1.0, -1.0]
        k = rng.uniform(0.5, 200.0)
        z = pelvis_balance(c, hb, k)
        g = sum(h * max(0.0, ci + k * h * z) for ci, h in zip(c, hb))
        assert abs(g) < 1e-9 * (1 + np.abs(c).sum())
    # every wire slack around z = 0: the pelvis stays (z = 0)
    assert pelvis_balance([-1.0, -1.0, -2.0, -2.0], [1, -1, 1, -1], 10.0) == 0.0


def _bracket_by_sorting(c, hb, k):
    """The breakpoints' bracket of the root as a scan of the sorted breakpoints: the last
    with sum <= 0 and the first with sum >= 0 (the form pelvis_balance had before its
    kernel form, which finds them without sorting)."""
    lo, hi = -math.inf, math.inf
    for p in sorted(-c[i] / (k * hb[i]) for i in range(len(c))):
        g = _balance_sum(c, hb, k, p)
        if g <= 0.0:
            lo = p
        if g >= 0.0 and hi == math.inf:
            hi = p
    return lo, hi


def test_pelvis_balance_brackets_like_a_sorted_scan_bit_for_bit():
    """pelvis_balance finds the bracket [lo_z, hi_z] without sorting (a kernel takes no
    lists): the same numbers as the sorted scan, ties and signed zeros included, so the
    root it returns is the sorted scan's bit for bit."""
    rng = np.random.default_rng(17)
    for n in range(3000):
        if n % 2:
            c, k = rng.integers(-3, 4, 4).astype(float), float(rng.integers(1, 4))  # ties
        else:
            c, k = rng.uniform(-40, 40, 4), rng.uniform(0.5, 200.0)
        if n % 5 == 0:
            c[rng.integers(0, 4)] = -0.0
        hb = [1.0, -1.0, 1.0, -1.0] if n % 3 else [-1.0, 1.0, 1.0, -1.0]
        lo, hi = _bracket_by_sorting(list(c), hb, k)
        z = pelvis_balance(tuple(c), tuple(hb), k)
        if lo >= hi:
            want = min(max(0.0, hi), lo)
        else:
            z1, z2 = ((hi - 1.0, hi) if lo == -math.inf else
                      (lo, lo + 1.0) if hi == math.inf else (lo, hi))
            g1, g2 = _balance_sum(c, hb, k, z1), _balance_sum(c, hb, k, z2)
            want = min(max(0.0, z1), z2) if g2 == g1 else z1 - g1 * (z2 - z1) / (g2 - g1)
        assert math.copysign(1.0, z) == math.copysign(1.0, want) and z == want


def elastic_energy(blk, x, q, beta):
    """sum K/2 max(dx, 0)^2 of the stance wires for a pelvis rotated by beta (B = 0)."""
    E = 0.0
    for w, (s, xi) in enumerate(zip(blk.S, x)):
        dx = xi - R * (s @ q)
        if w >= 5:                                   # hip wires: hip angle psi - beta
            dx += R * blk.side[w] * beta
        E += 0.5 * blk.K * max(dx, 0.0) ** 2
    return E


def test_torque_is_the_energy_gradient_with_the_pelvis_free():
    blk = MuscleForce(leg="stance", hip=True, B=0.0, dt=1e-4)
    blk.setup()
    rng = np.random.default_rng(7)
    q = np.array([85 * DEG, 15 * DEG])
    for _ in range(5):
        x = R * (blk.S @ q) + rng.uniform(-2e-4, 1e-3, blk.n_wires)
        f, tau, load = blk.outputs(0.0, x, np.zeros(9), q, np.zeros(2))

        def Emin(qq):
            # the massless pelvis settles where the energy is smallest (dE/dbeta = 0)
            from scipy.optimize import minimize_scalar
            return minimize_scalar(lambda b: elastic_energy(blk, x, qq, b),
                                   bounds=(-0.5, 0.5), method="bounded",
                                   options={"xatol": 1e-12}).fun

        h = 1e-6
        grad = [(Emin(q + d) - Emin(q - d)) / (2 * h) for d in (np.array([h, 0]),
                                                                np.array([0, h]))]
        assert tau == pytest.approx(-np.array(grad), rel=1e-4, abs=1e-6)
        # no net hip torque: the hip arms of e1 f1 e3 f3 balance
        hip = R * (f[5] - f[6] + f[7] - f[8])
        assert hip == pytest.approx(0.0, abs=1e-9)
        assert load == pytest.approx(-f)


def test_hip_pair_torque_is_a_knee_torque_over_a_run():
    """With damping the pelvis angle is a state; the hip stays balanced at every tick and the
    pair's torque on the ankle is zero."""
    blk = MuscleForce(leg="stance", hip=True, dt=1e-4)
    blk.setup()
    q = np.array([85 * DEG, 15 * DEG])
    x = R * (blk.S @ q) + 1e-4
    x[7] += 5e-4                                     # e3 pulled in harder than e1
    for k in range(2000):
        qk = q + np.array([0.02, -0.03]) * math.sin(k * 1e-3)
        qd = np.array([0.02, -0.03]) * math.cos(k * 1e-3)
        f, tau, _ = blk.outputs(k * 1e-4, x, np.zeros(9), qk, qd)
        blk.update(k * 1e-4, x, np.zeros(9), qk, qd)
        assert R * (f[5] - f[6] + f[7] - f[8]) == pytest.approx(0.0, abs=1e-9)
        pair = R * blk.S[5:].T @ f[5:]
        assert pair[0] == pytest.approx(0.0, abs=1e-9)
        assert pair[1] == pytest.approx(R * (f[7] - f[8]), abs=1e-12)
    assert blk.pelvis_angle != 0.0
    assert blk.pelvis_angle == blk.state[0]          # beta, the block's state (s = [beta, beta'])


M = [2.0, 1.5, 2.5, 1.8, 1.8]


def alloc(tau, tau_par, M=M, config="mono_bi"):
    b = Allocation(leg="stance", config=config, hip_pair=True, T_max=M)
    b.setup()
    return b.outputs(0.0, np.asarray(tau, float), np.asarray(tau_par, float))[0]


def test_t1_is_minus_t3_and_block_equals_function():
    rng = np.random.default_rng(11)
    for _ in range(300):
        tau = rng.uniform(-6, 6, 2)
        tp = np.array([0.0, rng.uniform(-4, 4)])
        for cfg in ("mono_bi", "mono_only"):
            T = alloc(tau, tp, config=cfg)
            assert T[3] == -T[4]
            assert abs(T[4]) <= min(M[3], M[4])
            assert T == pytest.approx(Al.allocate(tau, M, cfg, True, True, tau_par=tp),
                                      abs=1e-12)


def test_knee_overflow_rule():
    # demand within #2's capacity: #3 stays off
    T = alloc([0.0, 1.0], [0.0, 0.0], config="mono_only")
    assert T[1] == pytest.approx(1.0) and T[4] == 0.0
    # F_parallel's knee torque goes to #2 first, then the excess to #3 (Fig. 3.8)
    T = alloc([0.0, -2.5], [0.0, -2.0], config="mono_only")
    assert T[1] == pytest.approx(-1.5) and T[4] == pytest.approx(-1.0) and T[3] == 1.0
    # beyond #2 + #3: both at their maxima
    T = alloc([0.0, 9.0], [0.0, 0.0], config="mono_only")
    assert T[1] == 1.5 and T[4] == 1.8
    # unsaturated, the joint torques are reproduced: tau = [T4 + T5, T2 + T5 + T3]
    big = [50.0] * 5
    rng = np.random.default_rng(5)
    for _ in range(200):
        tau = rng.uniform(-6, 6, 2)
        tp = np.array([0.0, rng.uniform(-3, 3)])
        T = alloc(tau, tp, M=big)
        assert [T[0] + T[2], T[1] + T[2] + T[4]] == pytest.approx(tau, abs=1e-12)
        assert T[2] >= 0.0
    # F_parallel is kept away from e4 and e5: they see only tau - tau_par
    T = alloc([1.0, 2.0], [0.0, 1.5], M=big)
    ref = Al.unilateral(Al.allocate_2norm([1.0, 0.5], big[:3]))
    assert [T[0], T[2]] == pytest.approx([ref[0], ref[2]], abs=1e-12)


def test_eq_3_23_fold_unchanged():
    """With no F_parallel and #2 within its capacity, the five-muscle allocation gives the
    three-muscle one (Eq. 3.22-3.24) and leaves #1/#3 off; a negative T5 is folded."""
    rng = np.random.default_rng(2)
    M3 = M[:3]
    old = Allocation(leg="stance", config="mono_bi", T_max=M3)
    old.setup()
    n_fold = 0
    for _ in range(400):
        tau = rng.uniform(-3, 3, 2)
        T3 = old.outputs(0.0, tau)[0]
        raw = Al.allocate_2norm(tau, M3)
        if abs(Al.unilateral(raw)[1]) >= M[1]:
            continue
        T = alloc(tau, [0.0, 0.0])
        assert T[:3] == pytest.approx(T3, abs=1e-12)
        assert T[3] == 0.0 and T[4] == 0.0
        if raw[2] < 0:
            n_fold += 1
            assert T[2] == 0.0
            assert T[0] == pytest.approx(min(M[0], max(-M[0], raw[0] + raw[2])), abs=1e-12)
    assert n_fold > 20


def test_bad_hip_pair_configs():
    from legcosim.blocks.base import BlockError
    with pytest.raises(BlockError, match="hip_pair"):
        Allocation(leg="swing", config="mono_bi", hip_pair=True, T_max=M)
    with pytest.raises(BlockError, match="5"):
        Allocation(leg="stance", config="mono_bi", hip_pair=True, T_max=M[:3])
    with pytest.raises(BlockError, match="stance"):
        MuscleForce(leg="swing", hip=True)
