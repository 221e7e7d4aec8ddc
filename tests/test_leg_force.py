"""External hip force: feed-forward torque and the parallel/perpendicular split."""
import math

import numpy as np
import pytest

from legcosim.blocks.leg import force as Fo
from legcosim.blocks.leg import kinematics as K
from legcosim.blocks.leg.force import HipForce

DEG = math.pi / 180
RNG = np.random.default_rng(3)


def random_q():
    return np.array([RNG.uniform(0.8, 2.4), RNG.uniform(0.05, 1.5)])


def random_case():
    """Random link lengths l1, l2 (0.1-0.4 m), a posture q and a hip force F (|F_i| < 100 N)."""
    l1, l2 = RNG.uniform(0.1, 0.4, 2)
    return l1, l2, random_q(), RNG.uniform(-100, 100, 2)


def test_tau_ff_is_minus_the_virtual_work_gradient():
    # generalised force of F at the hip = d(F . p(q))/dq; the cancelling torque is minus that
    h = 1e-6
    for _ in range(30):
        l1, l2, q, F = random_case()
        work = lambda qq: float(F @ K.fk_stance(qq, l1, l2))  # noqa: E731
        grad = np.array([(work(q + h * d) - work(q - h * d)) / (2 * h) for d in np.eye(2)])
        assert Fo.feedforward_torque(q, F, l1, l2) == pytest.approx(-grad, abs=1e-7)


def test_downward_force_torques_and_worst_pose():
    q = np.array([75 * DEG, 10 * DEG])
    F = 50.0
    tau = Fo.feedforward_torque(q, (0.0, -F))
    x_hip = K.fk_stance(q)[0]
    assert tau == pytest.approx([F * x_hip, F * 0.2 * math.cos(85 * DEG)], abs=1e-12)
    assert tau[0] == pytest.approx(0.0692 * F, abs=1e-3)        # ~0.069 m x F (notes)


def test_eq_3_27_rows_are_swapped():
    q = random_q()
    th3, th2 = q
    Fx, Fz = 13.0, -40.0
    l1 = l2 = 0.2
    printed_row1 = l1 * math.sin(th2 + th3) * Fx - l1 * math.cos(th2 + th3) * Fz
    printed_row2 = ((l1 * math.sin(th2 + th3) + l2 * math.sin(th3)) * Fx
                    - (l1 * math.cos(th2 + th3) + l2 * math.cos(th3)) * Fz)
    tau3, tau2 = Fo.feedforward_torque(q, (Fx, Fz))
    assert (tau2, tau3) == pytest.approx((printed_row1, printed_row2), abs=1e-12)


def test_parallel_perpendicular_recompose_and_match_eq_3_29():
    for _ in range(30):
        l1, l2, q, F = random_case()
        par, perp = Fo.split_world(q, F, l1, l2)
        assert par + perp == pytest.approx(F, abs=1e-12)
        u = -K.fk_stance(q, l1, l2) / np.linalg.norm(K.fk_stance(q, l1, l2))
        assert par[0] * u[1] - par[1] * u[0] == pytest.approx(0, abs=1e-12)   # along hip->ankle
        assert perp @ u == pytest.approx(0, abs=1e-12)
        fpar, fperp = Fo.parallel_perpendicular(q, F, l1, l2)
        assert math.hypot(fpar, fperp) == pytest.approx(np.linalg.norm(F))
        assert fpar == pytest.approx(F @ u, abs=1e-12)
    # equal links, downward force: (F cos a, F sin a) with a = th3 + th2/2 - pi/2 (Eq. 3.28)
    q = random_q()
    alpha = q[0] + q[1] / 2 - math.pi / 2
    assert Fo.force_angle(q) == pytest.approx(alpha, abs=1e-12)
    assert Fo.parallel_perpendicular(q, (0, -60.0)) == pytest.approx(
        [60 * math.cos(alpha), 60 * math.sin(alpha)], abs=1e-12)
    # Eq. 3.32 with the sign of a downward force
    assert Fo.split_world(q, (0, -60.0))[1] == pytest.approx(
        [-60 * math.cos(alpha) * math.sin(alpha), -60 * math.sin(alpha) ** 2], abs=1e-12)


def test_split_torques_add_up_and_parallel_needs_no_ankle_torque():
    for _ in range(20):
        l1, l2, q, F = random_case()
        tp = Fo.tau_parallel(q, F, l1, l2)
        tn = Fo.tau_perpendicular(q, F, l1, l2)
        assert tp + tn == pytest.approx(Fo.feedforward_torque(q, F, l1, l2), abs=1e-12)
        assert tp[0] == pytest.approx(0.0, abs=1e-12)
    q = random_q()
    assert Fo.tau_parallel(q, (0, -70.0)) == pytest.approx(
        Fo.tau_parallel_equal_links(q, 70.0), abs=1e-12)


def test_world_force_switches_on_at_t_on():
    t = 0.0
    for _ in range(3000):      # t accumulated like a fixed-step master
        t += 1e-4
    assert t != 0.3
    assert Fo.world_force(t, 50.0, 0.3) == (0.0, -50.0)
    assert Fo.world_force(0.2999, 50.0, 0.3) == (0.0, 0.0)


def test_block():
    b = HipForce(F=40.0, t_on=0.3, l1=0.22)
    b.setup()
    q = np.array([80 * DEG, 15 * DEG])
    F, tau, pp, tp = b.outputs(0.1, q)
    assert np.all(F == 0) and np.all(tau == 0) and np.all(pp == 0) and np.all(tp == 0)
    F, tau, pp, tp = b.outputs(0.5, q)
    assert F == pytest.approx([0, -40.0])
    assert tau == pytest.approx(Fo.feedforward_torque(q, F, 0.22, 0.2), abs=1e-13)
    assert pp == pytest.approx(Fo.parallel_perpendicular(q, F, 0.22, 0.2), abs=1e-13)
    # tau_par: F_parallel's torques (Eq. 3.30): none at the ankle, the part of tau_ff that
    # cancels the component along the leg; for equal links the closed form of Eq. 3.30
    assert tp == pytest.approx(Fo.tau_parallel(q, F, 0.22, 0.2), abs=1e-13)
    assert tp[0] == pytest.approx(0.0, abs=1e-13)
    b2 = HipForce(F=40.0, t_on=0.3)
    b2.setup()
    tp2 = b2.outputs(0.5, q)[3]
    assert tp2 == pytest.approx(Fo.tau_parallel_equal_links(q, 40.0, 0.2), abs=1e-13)
