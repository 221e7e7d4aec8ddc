"""Leg kinematics: forward/inverse kinematics, Jacobian, rates and accelerations."""
import math

import numpy as np
import pytest

from legcosim.blocks.leg import kinematics as K
from legcosim.blocks.leg.kinematics import LegFK, LegIK

DEG = math.pi / 180
RNG = np.random.default_rng(7)
LEGS = ("stance", "swing")


def e(a):
    return np.array([math.cos(a), math.sin(a)])


def fk_by_links(leg, q, l1, l2):
    """The end point by adding link vectors (the angle definitions of blocks.leg)."""
    if leg == "stance":        # ankle -> knee along theta3, knee -> hip along theta3 + theta2
        return l2 * e(q[0]) + l1 * e(q[0] + q[1])
    # hip -> knee is minus (knee -> hip at theta1), knee -> ankle is minus (ankle -> knee)
    return -l1 * e(q[0]) - l2 * e(q[0] + q[1])


def random_q(branch):
    q1 = branch * RNG.uniform(0.05, 3.0)
    return np.array([RNG.uniform(-math.pi, math.pi), q1])


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("leg", LEGS)
def test_fk_matches_link_vectors(leg):
    for _ in range(20):
        l1, l2 = RNG.uniform(0.1, 0.5, 2)
        q = RNG.uniform(-3, 3, 2)
        assert np.allclose(K.fk(leg, q, l1, l2), fk_by_links(leg, q, l1, l2), atol=1e-15)


def test_thesis_pose():
    # shank at 95 deg, knee 10 deg: hip at x = -0.0692 m, z = 0.3924 m (thesis-notes)
    p = K.fk_stance([95 * DEG, 10 * DEG])
    assert p == pytest.approx([-0.06919, 0.39242], abs=1e-5)
    assert K.ik_stance(p) == pytest.approx([95 * DEG, 10 * DEG], abs=1e-12)


@pytest.mark.parametrize("leg", LEGS)
@pytest.mark.parametrize("branch", (1, -1))
def test_ik_inverts_fk_both_branches_unequal_links(leg, branch):
    # unequal links: the offset angle of Eq. 3.7 (l1, l2 swapped) would fail here
    for _ in range(50):
        l1, l2 = RNG.uniform(0.1, 0.5, 2)
        q = random_q(branch)
        qi = K.ik(leg, K.fk(leg, q, l1, l2), l1, l2, branch)
        assert wrap(qi[0] - q[0]) == pytest.approx(0, abs=1e-9)
        assert qi[1] == pytest.approx(q[1], abs=1e-9)


def test_thesis_offset_formula_is_wrong_for_unequal_links():
    l1, l2 = 0.3, 0.15
    q = np.array([80 * DEG, 30 * DEG])
    x, z = K.fk_stance(q, l1, l2)
    printed = math.atan2(z, x) - math.atan2(l2 * math.sin(q[1]), l1 + l2 * math.cos(q[1]))
    assert abs(printed - q[0]) > 1e-2
    assert K.ik_stance((x, z), l1, l2)[0] == pytest.approx(q[0], abs=1e-12)


def test_eq_3_7_half_angle_knee():
    l1 = l2 = 0.2
    for th2 in (0.1, 0.5, 1.7):
        x, z = K.fk_stance([1.2, th2], l1, l2)
        r2 = x * x + z * z
        half = 2 * math.atan(math.sqrt(((l1 + l2) ** 2 - r2) / (r2 - (l1 - l2) ** 2)))
        assert half == pytest.approx(th2, abs=1e-12)


@pytest.mark.parametrize("leg", LEGS)
def test_jacobian_finite_differences_and_det(leg):
    h = 1e-6
    for _ in range(20):
        l1, l2 = RNG.uniform(0.1, 0.5, 2)
        q = RNG.uniform(-3, 3, 2)
        J = K.jacobian(leg, q, l1, l2)
        Jn = np.column_stack([(fk_by_links(leg, q + h * d, l1, l2)
                               - fk_by_links(leg, q - h * d, l1, l2)) / (2 * h)
                              for d in np.eye(2)])
        assert np.allclose(J, Jn, atol=1e-9)
        assert np.linalg.det(J) == pytest.approx(l1 * l2 * math.sin(q[1]), abs=1e-14)


@pytest.mark.parametrize("leg", LEGS)
def test_jdot_qd_finite_differences(leg):
    h = 1e-6
    for _ in range(20):
        q = RNG.uniform(-3, 3, 2)
        qd = RNG.uniform(-5, 5, 2)
        Jd = (K.jacobian(leg, q + h * qd) - K.jacobian(leg, q - h * qd)) / (2 * h)
        assert np.allclose(K.jdot_qd(leg, q, qd), Jd @ qd, atol=1e-8)


@pytest.mark.parametrize("leg", LEGS)
def test_ik_full_recovers_a_known_joint_motion(leg):
    # q(t) = qa + qb sin(w t): p, v, a from fk by central differences in time
    branch = K.default_branch(leg)
    qa = np.array([1.5 if leg == "stance" else 1.6, branch * 0.6])
    qb = np.array([0.3, 0.2])
    w = 2.0
    qf = lambda t: qa + qb * math.sin(w * t)  # noqa: E731
    pf = lambda t: fk_by_links(leg, qf(t), 0.2, 0.25)  # noqa: E731
    h = 1e-4
    for t in (0.0, 0.4, 1.1):
        p = pf(t)
        v = (pf(t + h) - pf(t - h)) / (2 * h)
        a = (pf(t + h) - 2 * p + pf(t - h)) / (h * h)
        q, qd, qdd = K.ik_full(leg, p, v, a, 0.2, 0.25)
        assert q == pytest.approx(qf(t), abs=1e-12)
        assert qd == pytest.approx(qb * w * math.cos(w * t), abs=1e-7)
        assert qdd == pytest.approx(-qb * w * w * math.sin(w * t), abs=1e-5)


def test_joint_rates_and_accels_helpers():
    q = np.array([1.4, 0.4])
    qd = np.array([0.7, -1.2])
    qdd = np.array([2.0, 3.0])
    J = K.jacobian_stance(q)
    jd = K.jdot_qd("stance", q, qd)
    assert K.joint_rates(J, J @ qd) == pytest.approx(qd, abs=1e-12)
    assert K.joint_accels(J, jd, J @ qdd + jd) == pytest.approx(qdd, abs=1e-12)


def test_swing_default_branch_is_the_stance_shape():
    # the stance leg's end pose (theta3 = 75, theta2 = 10 deg) seen from the hip
    qs = np.array([75 * DEG, 10 * DEG])
    p_swing = -K.fk_stance(qs)
    assert K.ik_swing(p_swing) == pytest.approx([85 * DEG, -10 * DEG], abs=1e-12)


def test_out_of_reach_is_clamped_straight():
    q = K.ik_stance([0.0, 0.5])
    assert q == pytest.approx([math.pi / 2, 0.0], abs=1e-12)


@pytest.mark.parametrize("leg", LEGS)
def test_blocks_round_trip(leg):
    ik = LegIK(leg=leg, l1=0.22, l2=0.18, lc1=0.1)
    fk = LegFK(leg=leg, l1=0.22, l2=0.18)
    ik.setup()
    fk.setup()
    b = K.default_branch(leg)
    q = np.array([1.3, b * 0.4])
    qd = np.array([0.5, -0.8])
    p, v, x, z = fk.outputs(0.0, q, qd)
    assert (x, z) == (p[0], p[1])
    a = np.array([0.3, -0.1])
    q2, qd2, qdd2 = ik.outputs(0.0, p, v, a)
    assert q2 == pytest.approx(q, abs=1e-12)
    assert qd2 == pytest.approx(qd, abs=1e-10)
    J = K.jacobian(leg, q, 0.22, 0.18)
    assert J @ qdd2 + K.jdot_qd(leg, q, qd, 0.22, 0.18) == pytest.approx(a, abs=1e-10)


def test_block_branch_param():
    ik = LegIK(leg="stance", branch=-1)
    ik.setup()
    q, _, _ = ik.outputs(0.0, K.fk_stance([1.2, -0.3]), np.zeros(2), np.zeros(2))
    assert q == pytest.approx([1.2, -0.3], abs=1e-12)
    with pytest.raises(Exception):
        LegIK(branch=2)


def test_table_4_1_is_stated_once_in_code_and_equal_in_the_parameter_file():
    """blocks.leg.kinematics.TABLE_4_1 is the code's Table 4.1; the diagrams' parameter file
    states the same values, and the blocks' defaults are those values."""
    import os

    import yaml

    from legcosim.blocks.leg.kinematics import DEFAULT_LINKS, TABLE_4_1
    from legcosim.runner.loader import diagram

    here = os.path.dirname(__file__)
    with open(os.path.join(here, "..", "diagrams", "params", "thesis.yaml")) as f:
        p = yaml.safe_load(f)["params"]
    assert TABLE_4_1 == {"m1": 3.0, "m2": 3.0, "l1": 0.2, "l2": 0.2, "r": 0.03}
    for k in ("m1", "m2", "l1", "l2"):
        assert p["links"][k] == TABLE_4_1[k]
        assert getattr(DEFAULT_LINKS, k) == TABLE_4_1[k]
    assert p["links"]["r1"] == p["links"]["r2"] == TABLE_4_1["r"]
    assert p["traj"]["knee"] == 0.1745                          # Table 4.1, Case1
    loaded = diagram.load(os.path.join(here, "..", "diagrams", "case1_muscle.yaml"))
    assert loaded.params["mus_st"]["r_j"] == TABLE_4_1["r"]     # r_j is the link radius
