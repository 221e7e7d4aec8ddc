"""Reference trajectories of the stance hip and the swing ankle."""
import math

import numpy as np
import pytest

from legcosim.blocks.base import BlockError
from legcosim.blocks.leg import kinematics as K
from legcosim.blocks.leg.trajectory import Trajectory, initial_state, reference, reference_joints

DEG = math.pi / 180
KEYS = ("p", "v", "a", "ps", "vs", "as")


@pytest.mark.parametrize("case", (1, 2))
def test_endpoints_are_the_stance_poses(case):
    p0 = reference(0.0, case)["p"]
    p1 = reference(1.0, case)["p"]
    assert p0 == pytest.approx(K.fk_stance([95 * DEG, 10 * DEG]), abs=1e-15)
    assert p1 == pytest.approx(K.fk_stance([75 * DEG, 10 * DEG]), abs=1e-15)
    assert p0 == pytest.approx([-0.0692, 0.3924], abs=1e-4)     # thesis-notes
    assert p1 == pytest.approx([0.0692, 0.3924], abs=1e-4)


def test_case1_keeps_the_knee_fixed_and_rests_at_the_ends():
    L = 0.4 * math.cos(5 * DEG)          # Eq. 3.6 with l1 = l2 = 0.2, theta2 = 10 deg
    for t in np.linspace(0, 1, 41):
        r = reference(t, 1)
        assert np.hypot(*r["p"]) == pytest.approx(L, abs=1e-14)
        q, _, _ = reference_joints(t, 1, "stance")
        assert q[1] == pytest.approx(10 * DEG, abs=1e-9)
    for t in (0.0, 1.0):
        assert reference(t, 1)["v"] == pytest.approx([0, 0], abs=1e-15)
    # theta3 runs monotonically from 95 to 75 degrees
    th3 = [reference_joints(t, 1, "stance")[0][0] for t in np.linspace(0, 1, 21)]
    assert np.all(np.diff(th3) < 0)
    assert th3[0] == pytest.approx(95 * DEG) and th3[-1] == pytest.approx(75 * DEG)


def test_case2_constant_height_and_speed_knee_to_22_deg():
    r0 = reference(0.0, 2)
    for t in np.linspace(0, 1, 21):
        r = reference(t, 2)
        assert r["p"][1] == pytest.approx(r0["p"][1], abs=1e-15)
        assert r["v"] == pytest.approx(r0["v"], abs=1e-15)
        assert r["a"] == pytest.approx([0, 0], abs=1e-15)
    knee = max(reference_joints(t, 2, "stance")[0][1] for t in np.linspace(0, 1, 101))
    # cos(theta2) = (z^2 - l1^2 - l2^2) / (2 l1 l2) at x = 0
    z = r0["p"][1]
    assert knee == pytest.approx(math.acos((z * z - 0.08) / 0.08), abs=1e-12)
    assert 22 * DEG < knee < 23 * DEG


@pytest.mark.parametrize("case", (1, 2))
def test_derivatives_match_finite_differences(case):
    h = 1e-5
    for t in (0.13, 0.5, 0.77):
        rm, r, rp = reference(t - h, case), reference(t, case), reference(t + h, case)
        for p, v, a in (("p", "v", "a"), ("ps", "vs", "as")):
            assert (rp[p] - rm[p]) / (2 * h) == pytest.approx(r[v], abs=1e-8)
            assert (rp[v] - rm[v]) / (2 * h) == pytest.approx(r[a], abs=1e-6)


def _world(r):
    return r["ps"] + r["p"]      # swing ankle in the stance-ankle (world) frame


def _world_v(r):
    return r["vs"] + r["v"]


@pytest.mark.parametrize("case", (1, 2))
def test_swing_ankle_travels_twice_the_hip_and_lifts_1cm(case):
    r0, r1 = reference(0.0, case), reference(1.0, case)
    # starts in the stance end pose relative to the hip, ends in the stance start pose
    assert r0["ps"] == pytest.approx(-r1["p"], abs=1e-15)
    assert r1["ps"] == pytest.approx(-r0["p"], abs=1e-15)
    assert _world(r1)[0] - _world(r0)[0] == pytest.approx(2 * (r1["p"][0] - r0["p"][0]))
    for t in np.linspace(0, 1, 11):
        r = reference(t, case)
        assert _world(r)[1] == pytest.approx(0.01 * math.sin(math.pi * t) ** 2, abs=1e-15)
        # world x: the rest-to-rest cubic of Eq. 3.4 over twice the hip's distance
        s = 3 * t * t - 2 * t ** 3
        assert _world(r)[0] - _world(r0)[0] == pytest.approx(
            2 * (r1["p"][0] - r0["p"][0]) * s, abs=1e-15)
    assert max(_world(reference(t, case))[1] for t in np.linspace(0, 1, 101)) == \
        pytest.approx(0.01, abs=1e-15)


@pytest.mark.parametrize("case", (1, 2))
def test_swing_foot_lifts_off_and_touches_down_at_rest(case):
    # Sec. 4.2: the swing leg "lifts the ground ... and touch[es] the ground at the end of its
    # motion": the foot on the ground is at rest there (world velocity 0), so the swing leg
    # leaves in the state the stance leg ends in (relative to the hip, minus the hip's
    # velocity) and lands in the one it starts in; in Case2 that is a moving state
    r0, r1 = reference(0.0, case), reference(1.0, case)
    for r in (r0, r1):
        assert _world_v(r) == pytest.approx([0, 0], abs=1e-15)
    assert r0["vs"] == pytest.approx(-r1["v"], abs=1e-15)
    assert r1["vs"] == pytest.approx(-r0["v"], abs=1e-15)
    q_sw, qd_sw = initial_state(case, "swing")
    q_st, qd_st, _ = reference_joints(1.0, case, "stance")
    # the same leg seen from the hip instead of the ankle: the knee mirrored, the ankle
    # moving relative to the hip as minus the hip relative to the ankle
    assert q_sw[1] == pytest.approx(-q_st[1], abs=1e-12)
    assert K.jacobian("swing", q_sw) @ qd_sw == pytest.approx(
        -(K.jacobian("stance", q_st) @ qd_st), abs=1e-14)
    if case == 2:
        assert np.linalg.norm(r0["vs"]) > 0.1        # the hip's 0.14 m/s, backwards
    else:
        assert qd_sw == pytest.approx([0, 0], abs=1e-15)


def test_case2_swing_leg_stretches_past_the_stance_end_pose_within_reach():
    # the foot rests while the hip moves on: relative to the hip the ankle moves back until
    # its speed turns (12 s (1 - s) = 1, s = 0.092), 6.1 mm behind its start, and the leg
    # comes within 0.9 mm of its full length; the block refuses endpoints that leave no room
    r0 = reference(0.0, 2)
    s_turn = 0.5 - math.sqrt(0.25 - 1 / 12)
    assert reference(s_turn, 2)["vs"][0] == pytest.approx(0.0, abs=1e-15)
    back = r0["ps"][0] - reference(s_turn, 2)["ps"][0]
    assert back == pytest.approx(0.0061, abs=1e-4)
    far = max(np.hypot(*reference(t, 2)["ps"]) for t in np.linspace(0, 1, 2001))
    assert 0.4 - 0.001 < far < 0.4 - 0.0008
    Trajectory(case=2).setup()
    with pytest.raises(BlockError, match="leaves the leg's reach"):
        Trajectory(case=2, knee=0.12).setup()


def test_case1_swing_ankle_is_the_hip_doubled_bit_for_bit():
    # in Case1 the hip's x is itself a rest-to-rest cubic: the ankle's world x is the hip's
    # doubled at every instant, and the block computes it so (x - x0 - x1), whichever
    # ``swing``; in Case2 swing: hip doubles the hip's x too, and its foot slides at 2 v
    x0, x1 = reference(0.0, 1)["p"][0], reference(1.0, 1)["p"][0]
    for t in np.linspace(0, 1, 17):
        r, h = reference(t, 1), reference(t, 1, swing="hip")
        assert r["ps"][0] == r["p"][0] - x0 - x1
        assert r["vs"][0] == r["v"][0] and r["as"][0] == r["a"][0]
        assert all(np.array_equal(r[k], h[k]) for k in KEYS)
        h2 = reference(t, 2, swing="hip")
        assert _world(h2)[0] - _world(reference(0.0, 2))[0] == pytest.approx(
            2 * (h2["p"][0] - x0), abs=1e-15)
        assert _world_v(h2)[0] == pytest.approx(2 * h2["v"][0], abs=1e-15)
    with pytest.raises(ValueError, match="swing"):
        reference(0.0, 2, swing="other")


@pytest.mark.parametrize("case", (1, 2))
def test_held_after_the_step(case):
    r1, r = reference(1.0, case), reference(1.7, case)
    for k in ("p", "ps"):
        assert r[k] == pytest.approx(r1[k], abs=1e-15)
    for k in ("v", "a", "vs", "as"):
        assert r[k] == pytest.approx([0, 0], abs=0)


@pytest.mark.parametrize("case", (1, 2))
@pytest.mark.parametrize("leg", ("stance", "swing"))
def test_initial_state_is_on_the_reference(case, leg):
    q, qd = initial_state(case, leg)
    r = reference(0.0, case)
    p, v = (r["p"], r["v"]) if leg == "stance" else (r["ps"], r["vs"])
    assert K.fk(leg, q) == pytest.approx(p, abs=1e-14)
    assert K.jacobian(leg, q) @ qd == pytest.approx(v, abs=1e-14)
    expect = [95 * DEG, 10 * DEG] if leg == "stance" else [85 * DEG, -10 * DEG]
    assert q == pytest.approx(expect, abs=1e-12)


def test_other_step_duration_and_links():
    q, qd = initial_state(2, "stance", T=0.5, links=K.Links(l1=0.25, l2=0.2))
    r = reference(0.0, 2, T=0.5, l1=0.25, l2=0.2)
    assert K.fk_stance(q, 0.25, 0.2) == pytest.approx(r["p"], abs=1e-14)
    p_end = K.fk_stance([75 * DEG, 10 * DEG], 0.25, 0.2)
    assert r["v"] == pytest.approx((p_end - r["p"]) / 0.5, abs=1e-14)
    assert reference(0.5, 2, T=0.5, l1=0.25, l2=0.2)["p"] == pytest.approx(
        K.fk_stance([75 * DEG, 10 * DEG], 0.25, 0.2), abs=1e-15)


@pytest.mark.parametrize("case", (1, 2))
def test_block_outputs(case):
    b = Trajectory(case=case, T=0.8, lift=0.02)
    b.setup()
    for t in (0.0, 0.3, 0.8, 1.0):
        out = b.outputs(t)
        r = reference(t, case, T=0.8, lift=0.02)
        for k, o in zip(KEYS, out):
            assert o == pytest.approx(r[k], abs=1e-15)
        assert (out[6], out[7]) == (out[0][0], out[0][1])
    with pytest.raises(Exception):
        Trajectory(case=3)
