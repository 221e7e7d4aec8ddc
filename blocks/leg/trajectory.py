"""Reference trajectories of the stance hip and the swing ankle (thesis Sec. 3.2.2, 4.2).

Reading of "rotating around its ankle from 95 to 75 degrees" (Sec. 4.1): the shank angle
theta3 (from the ground, +x) goes from ``theta3_start`` = 95 deg to ``theta3_end`` = 75 deg.
The endpoints of the hip path are the stance hip (Eq. 3.8) at (theta3, knee) for the fixed knee
angle ``knee`` = 10 deg (Table 4.1): with l1 = l2 = 0.2 m, x0 = -0.0692 m, x1 = +0.0692 m,
z0 = z1 = 0.3924 m. (Reading it as the angle of the ankle-hip line would make Case2's constant
height unreachable for a 0.4 m leg.) Angles are in radians, like everywhere in the package.

Stance hip, relative to the stance ankle (the world origin), s = t/T clamped to [0, 1]:

Case1 (fixed knee): x is the rest-to-rest cubic of Eq. 3.4 (qd_i = qd_f = 0),
    x = x0 + (x1 - x0)(3 s^2 - 2 s^3),  xd = (x1 - x0) 6 s (1 - s)/T,  xdd = (x1 - x0)(6 - 12 s)/T^2
and z keeps |p| = L (Eq. 3.5-3.6, L^2 = l1^2 + l2^2 + 2 l1 l2 cos knee):
    z = sqrt(L^2 - x^2),  zd = -x xd / z,  zdd = -(xd^2 + x xdd + zd^2) / z
(from differentiating x^2 + z^2 = L^2 twice; Eq. 3.5's L sin(acos(x/L)) is the same z).

Case2 (constant height, constant horizontal speed): the straight line between the same
endpoints at constant velocity, x = x0 + (x1 - x0) s, z = z0 + (z1 - z0) s (z0 = z1 for the
thesis' symmetric endpoints, so z is constant); v = (x1 - x0, z1 - z0)/T, a = 0 on [0, T]. The
knee then bends from 10 deg to about 22.4 deg mid-step and back.

Swing leg ("legoff", Sec. 3.2.1, 4.2): the swing ankle "lifts the ground", moves up 1 cm,
"steps forward and touch[es] the ground at the end of its motion", its "horizontal travel
distance ... two times of the horizontal travel distance of hip". A foot that lifts off and
touches down is at rest on the ground at both ends, so its world x is the rest-to-rest cubic of
Eq. 3.4 (qd_i = qd_f = 0) over twice the hip's distance, in the step's time T, and its world z
lifts as lift sin^2(pi s) (zero height and vertical speed at both ends):

    x_a = x_a0 + 2 (x1 - x0)(3 s^2 - 2 s^3),   x_a0 = x0 - x1,   z_a = lift sin^2(pi s)

and relative to the hip (the swing leg's own frame)

    ps = (x_a - x, z_a - z),   vs = (x_a' - xd, z_a' - zd),   as = (x_a'' - xdd, z_a'' - zdd).

In Case1 the hip's x is itself that cubic over the hip's distance, so x_a = x_a0 + 2 (x - x0)
and ps_x = x - x0 - x1, vs_x = xd, as_x = xdd (computed so). In Case2 the hip moves at
constant speed v = (x1 - x0)/T while the foot leaves the ground at rest: relative to the hip
the ankle starts moving back at -v (vs(0) = -v(0), the stance leg's end state: the walking
cycle continues without a jump), swings forward and arrives at -v again, at rest on the ground.
Before it turns (t = 0.092 T) it moves 6.1 mm further back, the leg stretching as the stance
leg would past its end pose, to within 0.9 mm of l1 + l2 with the 10 deg knee (the block's
setup refuses endpoints whose swing path leaves the leg's reach: below 9.4 deg of knee).
``swing: hip`` doubles the hip's x at every instant instead, x_a = x_a0 + 2 (x - x0) (the same
in Case1): it starts and lands the Case2 foot sliding at 2v = 0.28 m/s over the ground and
holds the swing leg against gravity without the forward acceleration a foot leaving the
ground has, so its hip motor starts at twice the current it needs at 0.1-0.3 s
(tests/test_start_in_motion.py).

ps(0) = (-x1, -z0) is the stance leg's end pose seen from the hip and ps(T) = (-x0, -z1) its
start pose: the swing ankle lifts ``lift`` = 1 cm and touches down at t = T.

On the closed interval 0 <= t <= T the derivatives are those of the motion (so Case1 starts
with xdd = 6 (x1 - x0)/T^2 and Case2 with its constant velocity); for t > T (and t < 0) the
positions are held and the velocities/accelerations are zero. All derivatives are analytic.
"""
from __future__ import annotations

import math

import numpy as np

from ..base import Block, BlockError, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelBlock
from .kinematics import (DEFAULT_LINKS, L1, L2, Links, chain_geometry,
                         default_branch, ik_core, link_params)

DEG = math.pi / 180.0
THETA3_START = 95.0 * DEG
THETA3_END = 75.0 * DEG
KNEE = 10.0 * DEG
LIFT = 0.01


def hip_endpoints(theta3_start=THETA3_START, theta3_end=THETA3_END, knee=KNEE, l1=L1, l2=L2):
    """(x0, z0, x1, z1): the stance hip (Eq. 3.8) at (theta3_start, knee) and (theta3_end, knee)."""
    x0 = l1 * math.cos(theta3_start + knee) + l2 * math.cos(theta3_start)
    z0 = l1 * math.sin(theta3_start + knee) + l2 * math.sin(theta3_start)
    x1 = l1 * math.cos(theta3_end + knee) + l2 * math.cos(theta3_end)
    z1 = l1 * math.sin(theta3_end + knee) + l2 * math.sin(theta3_end)
    return x0, z0, x1, z1


def hip_core(case, T, x0, z0, x1, z1, L2, t):
    """Stance hip on floats: (x, z, xd, zd, xdd, zdd). ``L2`` = L^2 (Eq. 3.6), Case1 only."""
    if t < 0.0:
        s = 0.0
        moving = False
    elif t > T:
        s = 1.0
        moving = False
    else:
        s = t / T
        moving = True
    dx = x1 - x0
    if case == 1:
        x = x0 + dx * s * s * (3.0 - 2.0 * s)
        if moving:
            xd = dx * 6.0 * s * (1.0 - s) / T
            xdd = dx * (6.0 - 12.0 * s) / (T * T)
        else:
            xd = 0.0
            xdd = 0.0
        z = math.sqrt(L2 - x * x)
        zd = -x * xd / z
        zdd = -(xd * xd + x * xdd + zd * zd) / z
        return x, z, xd, zd, xdd, zdd
    x = x0 + dx * s
    z = z0 + (z1 - z0) * s
    if moving:
        return x, z, dx / T, (z1 - z0) / T, 0.0, 0.0
    return x, z, 0.0, 0.0, 0.0, 0.0


def swing_core(case, rest, T, lift, x0, x1, t, hip):
    """Swing ankle relative to the hip on floats: (psx, psz, vsx, vsz, asx, asz). World x:
    with ``rest`` (swing: rest) the rest-to-rest cubic x0 - x1 + 2 (x1 - x0)(3 s^2 - 2 s^3),
    which in Case1 is x0 - x1 + 2 (x - x0) of the hip's own cubic (written so); without
    (swing: hip) x0 - x1 + 2 (x - x0) in both cases. World z: lift sin^2(pi s)."""
    x, z, xd, zd, xdd, zdd = hip
    if 0.0 <= t <= T:
        w = math.pi / T
        sn = math.sin(w * t)
        za = lift * sn * sn
        zad = lift * w * math.sin(2.0 * w * t)
        zadd = 2.0 * lift * w * w * math.cos(2.0 * w * t)
    else:
        za = zad = zadd = 0.0
    if case == 1 or rest == 0.0:  # x_a - x = x - x0 - x1: the hip's x doubled
        return x - x0 - x1, za - z, xd, zad - zd, xdd, zadd - zdd
    d2 = 2.0 * (x1 - x0)
    if t < 0.0:
        xa, xad, xadd = x0 - x1, 0.0, 0.0
    elif t > T:
        xa, xad, xadd = x1 - x0, 0.0, 0.0
    else:
        s = t / T
        xa = x0 - x1 + d2 * s * s * (3.0 - 2.0 * s)
        xad = d2 * 6.0 * s * (1.0 - s) / T
        xadd = d2 * (6.0 - 12.0 * s) / (T * T)
    return xa - x, za - z, xad - xd, zad - zd, xadd - xdd, zadd - zdd


def swing_reach(case, rest, T, lift, x0, z0, x1, z1, L2, n=2000):
    """The largest hip-to-ankle distance |ps| along the swing path, sampled at n + 1 instants
    of [0, T]. In Case2 the foot rests on the ground while the hip moves on, so the swing leg
    first stretches past the stance end pose: 6.1 mm further back at t = 0.092 T (where its
    speed relative to the hip turns), within 0.9 mm of l1 + l2 for the thesis' 10 deg knee."""
    far = 0.0
    for k in range(n + 1):
        t = T * k / n
        sw = swing_core(case, rest, T, lift, x0, x1, t,
                        hip_core(case, T, x0, z0, x1, z1, L2, t))
        far = max(far, math.hypot(sw[0], sw[1]))
    return far


def _swing_flag(swing):
    if swing not in ("rest", "hip"):
        raise ValueError(f"swing must be 'rest' or 'hip', got {swing!r}")
    return 1.0 if swing == "rest" else 0.0


def reference(t, case=1, T=1.0, theta3_start=THETA3_START, theta3_end=THETA3_END, knee=KNEE,
              lift=LIFT, l1=L1, l2=L2, swing="rest"):
    """All reference signals at time t as a dict of width-2 arrays:
    p, v, a (stance hip relative to the ankle), ps, vs, as (swing ankle relative to the hip).
    ``swing``: "rest" or "hip", as the block's parameter."""
    x0, z0, x1, z1 = hip_endpoints(theta3_start, theta3_end, knee, l1, l2)
    L2 = l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(knee)
    h = hip_core(case, T, x0, z0, x1, z1, L2, float(t))
    sw = swing_core(case, _swing_flag(swing), T, lift, x0, x1, float(t), h)
    return {"p": np.array(h[0:2]), "v": np.array(h[2:4]), "a": np.array(h[4:6]),
            "ps": np.array(sw[0:2]), "vs": np.array(sw[2:4]), "as": np.array(sw[4:6])}


def reference_joints(t, case, leg, branch=None, links: Links = DEFAULT_LINKS, **traj):
    """Reference (q, qd, qdd) of ``leg`` at time t (inverse kinematics of ``reference``)."""
    r = reference(t, case, l1=links.l1, l2=links.l2, **traj)
    key = ("p", "v", "a") if leg == "stance" else ("ps", "vs", "as")
    s, la, lb = chain_geometry(leg, links.l1, links.l2)
    b = default_branch(leg) if branch is None else branch
    p, v, a = (r[k] for k in key)
    o = ik_core(s, la, lb, b, p[0], p[1], v[0], v[1], a[0], a[1])
    return np.array(o[0:2]), np.array(o[2:4]), np.array(o[4:6])


def initial_state(case, leg, branch=None, links: Links = DEFAULT_LINKS, **traj):
    """The reference joint state (q, qd) of ``leg`` ("stance"/"swing") at t = 0, to start a
    ``leg_plant`` on the reference. ``traj`` takes the trajectory parameters (T, theta3_start,
    theta3_end, knee, lift); ``branch`` defaults to the human-like knee (+1 stance, -1 swing).
    Case1 starts at rest; Case2 starts with the constant hip velocity."""
    q, qd, _ = reference_joints(0.0, case, leg, branch, links, **traj)
    return q, qd


TR_CASE, TR_T, TR_X0, TR_Z0, TR_X1, TR_Z1, TR_L2, TR_LIFT, TR_REST = range(9)  # its p


def trajectory_outputs(p, s, u, y, t):
    """Trajectory: y = (p, v, a, ps, vs, as_, x, z) at time t; p = (case, T, x0, z0, x1, z1,
    L^2, lift, rest). The stance hip by :func:`hip_core` (Case1: the cubic of Eq. 3.4 with
    z = sqrt(L^2 - x^2), Eq. 3.5-3.6; Case2: constant velocity), the swing ankle relative to
    the hip by :func:`swing_core` (swing: rest, the world ankle
    x_a = x0 - x1 + 2 (x1 - x0)(3 s^2 - 2 s^3); swing: hip, x_a = x0 - x1 + 2 (x - x0);
    z_a = lift sin^2(pi t/T); less the hip), x = p[0], z = p[1] (the module docstring)."""
    T = p[TR_T]
    x0 = p[TR_X0]
    x1 = p[TR_X1]
    h = hip_core(p[TR_CASE], T, x0, p[TR_Z0], x1, p[TR_Z1], p[TR_L2], t)
    y[0], y[1], y[2], y[3], y[4], y[5] = h
    y[6], y[7], y[8], y[9], y[10], y[11] = swing_core(p[TR_CASE], p[TR_REST], T, p[TR_LIFT],
                                                      x0, x1, t, h)
    y[12] = y[0]
    y[13] = y[1]


def _case_check(v):
    return None if v in (1, 2) else "must be 1 (fixed knee, cubic) or 2 (constant height/speed)"


class Trajectory(KernelBlock, Block):
    """Reference hip and swing-ankle trajectories (Sec. 3.2.2, Eq. 3.4-3.6; Sec. 4.2).

    Case1: hip x is the rest-to-rest cubic of Eq. 3.4 between the stance hip at
    (theta3_start, knee) and at (theta3_end, knee); z = sqrt(L^2 - x^2) keeps the knee fixed
    (Eq. 3.5-3.6). Case2: the same endpoints joined at constant velocity (constant height for
    the thesis' symmetric endpoints; the knee bends to ~22 deg mid-step). "From 95 to 75
    degrees" is read as the shank angle theta3. Swing ankle: it lifts off the ground and
    touches down at rest (Sec. 4.2), its world x the rest-to-rest cubic of Eq. 3.4 over twice
    the hip's distance (Sec. 3.2.1), its height lift sin^2(pi t/T); relative to the hip it
    starts in the stance end pose and touches down in the stance start pose at t = T (in Case2
    moving at minus the hip's velocity at both ends, as the stance leg does); ``swing: hip``
    doubles the hip's x at every instant instead. Positions are held
    after T. Outputs p, v, a (stance hip relative to the ankle), ps, vs, as_ (swing ankle
    relative to the hip) and the hip's x, z as scalars; derivatives are analytic.
    """

    type_name = "trajectory"
    kind = "source"
    in_ports = ()
    out_ports = (Port("p", 2, "m", "stance hip position relative to the stance ankle"),
                 Port("v", 2, "m/s", "stance hip velocity"),
                 Port("a", 2, "m/s^2", "stance hip acceleration"),
                 Port("ps", 2, "m", "swing ankle position relative to the hip"),
                 Port("vs", 2, "m/s", "swing ankle velocity relative to the hip"),
                 Port("as_", 2, "m/s^2", "swing ankle acceleration relative to the hip"),
                 Port("x", 1, "m", "stance hip x (= p[0])"),
                 Port("z", 1, "m", "stance hip z (= p[1])"))
    params = (Param("case", 1, "", "1: fixed knee, cubic x (Eq. 3.4-3.6); 2: constant height "
                    "and horizontal speed", kind="int", check=_case_check),
              Param("T", 1.0, "s", "step duration", check=positive),
              Param("theta3_start", THETA3_START, "rad", "shank angle at t = 0 (95 deg)"),
              Param("theta3_end", THETA3_END, "rad", "shank angle at t = T (75 deg)"),
              Param("knee", KNEE, "rad", "knee angle theta2 at the endpoints; fixed in Case1 "
                    "(10 deg, Table 4.1)"),
              Param("lift", LIFT, "m", "swing ankle lift height", check=nonnegative),
              Param("swing", "rest", "", "the swing ankle's world x: 'rest', the rest-to-rest "
                    "cubic of Eq. 3.4 over twice the hip's distance (the foot lifts off and "
                    "touches down at rest, Sec. 4.2); 'hip', twice the hip's x at every "
                    "instant (the same in Case1; in Case2 the foot leaves and lands sliding "
                    "at twice the hip's speed)", kind="str", choices=("rest", "hip")),
              ) + link_params()

    def setup(self):
        self._x0, self._z0, self._x1, self._z1 = hip_endpoints(
            self.theta3_start, self.theta3_end, self.knee, self.l1, self.l2)
        self._L2 = (self.l1 * self.l1 + self.l2 * self.l2
                    + 2.0 * self.l1 * self.l2 * math.cos(self.knee))
        reach = swing_reach(self.case, _swing_flag(self.swing), self.T, self.lift, self._x0,
                            self._z0, self._x1, self._z1, self._L2)
        if reach > self.l1 + self.l2:
            raise BlockError(
                f"the swing ankle's path leaves the leg's reach: |ps| up to {reach:.5g} m > "
                f"l1 + l2 = {self.l1 + self.l2:.5g} m; more knee at the endpoints brings it "
                "back (in Case2 the foot rests on the ground while the hip moves on, so the "
                "swing leg first stretches past the stance end pose: with the thesis' links "
                "the knee needs at least 9.4 deg)", "knee")

    def pack(self):
        """p = (case, T, x0, z0, x1, z1, L^2, lift, rest) (``TR_CASE`` ... ``TR_REST``); no
        state."""
        return [float(self.case), self.T, self._x0, self._z0, self._x1, self._z1, self._L2,
                self.lift, _swing_flag(self.swing)], []

    KERNEL = Kernel(outputs=trajectory_outputs)


__all__ = ["hip_endpoints", "hip_core", "swing_core", "swing_reach", "reference", "reference_joints",
           "initial_state", "Trajectory", "DEG", "THETA3_START", "THETA3_END", "KNEE", "LIFT"]
