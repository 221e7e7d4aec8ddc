"""Leg kinematics (thesis Sec. 3.2.3, Eq. 3.7-3.9), for the stance and the swing leg.

Both legs are the same planar two-link chain written with a sign ``s`` and two lengths: with
``e(phi) = (cos phi, sin phi)`` and ``q = [q0, q1]``,

    p(q) = s * (la e(q0) + lb e(q0 + q1))

stance ("legon"):  s = +1, la = l2 (shank), lb = l1 (thigh); q = [theta3, theta2]; p is the hip
                   relative to the ankle (Eq. 3.8).
swing  ("legoff"): s = -1, la = l1 (thigh), lb = l2 (shank); q = [theta1, theta2]; p is the
                   ankle relative to the hip (see ``blocks.leg`` for the angle definitions).

Jacobian, columns in q order (Eq. 3.9 has the columns in the order (theta2, theta3)):

    J = s * [[-la sin q0 - lb sin(q0+q1),  -lb sin(q0+q1)],
             [ la cos q0 + lb cos(q0+q1),   lb cos(q0+q1)]],      det J = la lb sin q1

(the sign s cancels in the determinant; the chain is singular with a straight knee).
Rates and accelerations: qd = J^-1 v and qdd = J^-1 (a - Jdot qd) with

    Jdot qd = -s * (la e(q0) qd0^2 + lb e(q0+q1) (qd0 + qd1)^2).

Inverse kinematics (Eq. 3.7, corrected): with r^2 = |p|^2 and p' = s p,

    q1 = branch * 2 atan2( sqrt((la+lb)^2 - r^2), sqrt(r^2 - (la-lb)^2) )   (half-angle form)
    q0 = atan2(p'_z, p'_x) - atan2(lb sin q1, la + lb cos q1)

Eq. 3.7 prints ``theta3 = phi -/+ phi`` with the same symbol for two different angles (the
direction of the hip and the offset the bent knee adds) and its offset
``atan2(l2 sin theta2, l1 + l2 cos theta2)`` swaps l1 and l2 (the shank l2 is the link at the
ankle); the two coincide for the thesis' l1 = l2. The offset is computed from the signed q1,
so q0 = phi_hip - |offset| on the positive-knee branch and phi_hip + |offset| on the other.
Points out of reach are clamped to the straight (r > la + lb) or folded (r < |la - lb|) leg;
there the rates are singular (ValueError unless v = a = 0).

Branches. ``branch`` is the sign of the knee angle q1. Default: +1 for the stance leg (the
thesis' theta2 = +10 deg: knee in front of the ankle-hip line) and -1 for the swing leg: with
the swing angles of ``blocks.leg`` (theta1 = direction knee->hip, theta1 + theta2 = direction
ankle->knee) the same human-like knee has theta2_swing = -theta2_stance, so the swing leg
starts exactly in the stance leg's end pose (thigh theta3 + theta2, knee -theta2).

This module also defines the link parameters shared by every leg block (Table 4.1):
m1 = m2 = 3 kg, l1 = l2 = 0.2 m, lc1 = lc2 = l/2 (``None`` means l/2), r1 = r2 = 0.03 m,
g = 9.81 m/s^2; I_i = m_i (r_i^2/4 + l_i^2/12) about the COM (Eq. 3.11, uniform cylinders).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base import Block, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelBlock

LEGS = ("stance", "swing")

#: Table 4.1's link values: the one place they are written in the Python code (every
#: default below and in the other leg modules refers to it). The diagrams' parameter file
#: states them for the diagrams (``links:``); tests/test_leg_kinematics.py keeps the two
#: equal. (Table 4.1's knee angle, 0.1745 rad, is a trajectory parameter: ``traj.knee``.)
TABLE_4_1 = {"m1": 3.0, "m2": 3.0,            # link masses [kg]
             "l1": 0.2, "l2": 0.2,            # link lengths [m]
             "r": 0.03}                       # link radius [m]
L1 = TABLE_4_1["l1"]
L2 = TABLE_4_1["l2"]
G = 9.81                                      # gravity [m/s^2] (not in Table 4.1)

# ---------------------------------------------------------------------------------------------
# link parameters (shared by every leg block)
# ---------------------------------------------------------------------------------------------


def _lc_check(v):
    return None if v >= 0 else "must be >= 0 (or omitted for l/2)"


def link_params() -> tuple[Param, ...]:
    """The link parameters every leg block declares (Table 4.1 defaults)."""
    return (
        Param("m1", TABLE_4_1["m1"], "kg", "thigh mass", check=positive),
        Param("m2", TABLE_4_1["m2"], "kg", "shank mass", check=positive),
        Param("l1", L1, "m", "thigh length (knee to hip)", check=positive),
        Param("l2", L2, "m", "shank length (ankle to knee)", check=positive),
        Param("lc1", None, "m", "thigh COM distance from the knee (stance) / hip (swing); "
              "default l1/2", check=_lc_check),
        Param("lc2", None, "m", "shank COM distance from the ankle (stance) / knee (swing); "
              "default l2/2", check=_lc_check),
        Param("r1", TABLE_4_1["r"], "m", "thigh cylinder radius (inertia, Eq. 3.11)",
              check=nonnegative),
        Param("r2", TABLE_4_1["r"], "m", "shank cylinder radius (inertia, Eq. 3.11)",
              check=nonnegative),
        Param("g", G, "m/s^2", "gravity", check=nonnegative),
    )


LINK_PARAM_NAMES = ("m1", "m2", "l1", "l2", "lc1", "lc2", "r1", "r2", "g")


@dataclass(frozen=True)
class Links:
    """Link parameters; ``lc1``/``lc2`` of ``None`` mean half the link length."""

    m1: float = TABLE_4_1["m1"]
    m2: float = TABLE_4_1["m2"]
    l1: float = L1
    l2: float = L2
    lc1: float | None = None
    lc2: float | None = None
    r1: float = TABLE_4_1["r"]
    r2: float = TABLE_4_1["r"]
    g: float = G

    @property
    def c1(self) -> float:
        """Thigh COM distance (lc1, default l1/2)."""
        return 0.5 * self.l1 if self.lc1 is None else float(self.lc1)

    @property
    def c2(self) -> float:
        """Shank COM distance (lc2, default l2/2)."""
        return 0.5 * self.l2 if self.lc2 is None else float(self.lc2)

    @property
    def I1(self) -> float:
        """Thigh inertia about its COM, Eq. 3.11: m1 (r1^2/4 + l1^2/12)."""
        return self.m1 * (self.r1 * self.r1 / 4.0 + self.l1 * self.l1 / 12.0)

    @property
    def I2(self) -> float:
        """Shank inertia about its COM, Eq. 3.11: m2 (r2^2/4 + l2^2/12)."""
        return self.m2 * (self.r2 * self.r2 / 4.0 + self.l2 * self.l2 / 12.0)

    @classmethod
    def of(cls, obj) -> "Links":
        """The link parameters of a block (or any object with those attributes)."""
        return cls(**{k: getattr(obj, k) for k in LINK_PARAM_NAMES})


DEFAULT_LINKS = Links()


def check_leg(leg: str) -> str:
    if leg not in LEGS:
        raise ValueError(f"leg must be 'stance' or 'swing', got {leg!r}")
    return leg


def chain_geometry(leg: str, l1: float, l2: float) -> tuple[float, float, float]:
    """(s, la, lb) of the module docstring for ``leg``."""
    if check_leg(leg) == "stance":
        return 1.0, float(l2), float(l1)
    return -1.0, float(l1), float(l2)


def default_branch(leg: str) -> int:
    """+1 (stance) or -1 (swing): the human-like knee in front of the ankle-hip line."""
    return 1 if check_leg(leg) == "stance" else -1


# ---------------------------------------------------------------------------------------------
# scalar cores (plain float arithmetic; what the blocks call every step)
# ---------------------------------------------------------------------------------------------


def fk_core(s, la, lb, q0, q1, w0, w1):
    """Position and velocity: returns (px, pz, vx, vz)."""
    c0 = math.cos(q0)
    s0 = math.sin(q0)
    c01 = math.cos(q0 + q1)
    s01 = math.sin(q0 + q1)
    w01 = w0 + w1
    px = s * (la * c0 + lb * c01)
    pz = s * (la * s0 + lb * s01)
    vx = -s * (la * s0 * w0 + lb * s01 * w01)
    vz = s * (la * c0 * w0 + lb * c01 * w01)
    return px, pz, vx, vz


def ik_core(s, la, lb, branch, px, pz, vx, vz, ax, az):
    """Angles, rates and accelerations: returns (q0, q1, qd0, qd1, qdd0, qdd1)."""
    x = s * px
    z = s * pz
    r2 = x * x + z * z
    num = (la + lb) * (la + lb) - r2
    den = r2 - (la - lb) * (la - lb)
    if num < 0.0:
        num = 0.0
    if den < 0.0:
        den = 0.0
    q1 = 2.0 * math.atan2(math.sqrt(num), math.sqrt(den))
    if branch < 0:
        q1 = -q1
    c1 = math.cos(q1)
    s1 = math.sin(q1)
    q0 = math.atan2(z, x) - math.atan2(lb * s1, la + lb * c1)
    c0 = math.cos(q0)
    s0 = math.sin(q0)
    c01 = math.cos(q0 + q1)
    s01 = math.sin(q0 + q1)
    j00 = -s * (la * s0 + lb * s01)
    j01 = -s * lb * s01
    j10 = s * (la * c0 + lb * c01)
    j11 = s * lb * c01
    det = la * lb * s1
    if det == 0.0:
        if vx == 0.0 and vz == 0.0 and ax == 0.0 and az == 0.0:
            return q0, q1, 0.0, 0.0, 0.0, 0.0
        raise ValueError("leg IK: joint rates are singular with a straight knee")
    w0 = (j11 * vx - j01 * vz) / det
    w1 = (j00 * vz - j10 * vx) / det
    w01 = w0 + w1
    # a - Jdot qd = a + s (la e(q0) w0^2 + lb e(q0+q1) w01^2)
    bx = ax + s * (la * c0 * w0 * w0 + lb * c01 * w01 * w01)
    bz = az + s * (la * s0 * w0 * w0 + lb * s01 * w01 * w01)
    a0 = (j11 * bx - j01 * bz) / det
    a1 = (j00 * bz - j10 * bx) / det
    return q0, q1, w0, w1, a0, a1


# ---------------------------------------------------------------------------------------------
# array API
# ---------------------------------------------------------------------------------------------


def fk(leg, q, l1=L1, l2=L2):
    """End point p(q): the hip relative to the ankle (stance, Eq. 3.8) or the ankle relative
    to the hip (swing)."""
    s, la, lb = chain_geometry(leg, l1, l2)
    px, pz, _, _ = fk_core(s, la, lb, float(q[0]), float(q[1]), 0.0, 0.0)
    return np.array([px, pz])


def fk_velocity(leg, q, qd, l1=L1, l2=L2):
    """End point velocity J(q) qd."""
    s, la, lb = chain_geometry(leg, l1, l2)
    _, _, vx, vz = fk_core(s, la, lb, float(q[0]), float(q[1]), float(qd[0]), float(qd[1]))
    return np.array([vx, vz])


def jacobian(leg, q, l1=L1, l2=L2):
    """dp/dq, columns in q order (Eq. 3.9 with its columns swapped to [q0, q1])."""
    s, la, lb = chain_geometry(leg, l1, l2)
    q0, q1 = float(q[0]), float(q[1])
    s0, c0 = math.sin(q0), math.cos(q0)
    s01, c01 = math.sin(q0 + q1), math.cos(q0 + q1)
    return s * np.array([[-la * s0 - lb * s01, -lb * s01],
                         [la * c0 + lb * c01, lb * c01]])


def jdot_qd(leg, q, qd, l1=L1, l2=L2):
    """Jdot(q, qd) qd, the velocity-product part of the end point acceleration."""
    s, la, lb = chain_geometry(leg, l1, l2)
    q0, q1, w0, w1 = float(q[0]), float(q[1]), float(qd[0]), float(qd[1])
    w01 = w0 + w1
    return -s * np.array([la * math.cos(q0) * w0 * w0 + lb * math.cos(q0 + q1) * w01 * w01,
                          la * math.sin(q0) * w0 * w0 + lb * math.sin(q0 + q1) * w01 * w01])


def ik(leg, p, l1=L1, l2=L2, branch=None):
    """Joint angles for end point p (Eq. 3.7 corrected; see the module docstring)."""
    s, la, lb = chain_geometry(leg, l1, l2)
    b = default_branch(leg) if branch is None else branch
    r = ik_core(s, la, lb, b, float(p[0]), float(p[1]), 0.0, 0.0, 0.0, 0.0)
    return np.array(r[:2])


def ik_full(leg, p, v, a, l1=L1, l2=L2, branch=None):
    """(q, qd, qdd) for end point position, velocity and acceleration:
    q = ik(p), qd = J^-1 v, qdd = J^-1 (a - Jdot qd)."""
    s, la, lb = chain_geometry(leg, l1, l2)
    b = default_branch(leg) if branch is None else branch
    r = ik_core(s, la, lb, b, float(p[0]), float(p[1]), float(v[0]), float(v[1]),
                float(a[0]), float(a[1]))
    return np.array(r[0:2]), np.array(r[2:4]), np.array(r[4:6])


def joint_rates(J, v):
    """qd = J^-1 v (closed-form 2x2 solve)."""
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    return np.array([J[1, 1] * v[0] - J[0, 1] * v[1], J[0, 0] * v[1] - J[1, 0] * v[0]]) / det


def joint_accels(J, jdqd, a):
    """qdd = J^-1 (a - Jdot qd)."""
    return joint_rates(J, np.asarray(a, float) - np.asarray(jdqd, float))


# the names of the thesis' two legs
def fk_stance(q, l1=L1, l2=L2):
    """Hip relative to the ankle for q = [theta3, theta2] (Eq. 3.8)."""
    return fk("stance", q, l1, l2)


def fk_swing(q, l1=L1, l2=L2):
    """Ankle relative to the hip for q = [theta1, theta2]."""
    return fk("swing", q, l1, l2)


def ik_stance(p, l1=L1, l2=L2, branch=1):
    """[theta3, theta2] for hip position p (Eq. 3.7 corrected); branch = sign of theta2."""
    return ik("stance", p, l1, l2, branch)


def ik_swing(p, l1=L1, l2=L2, branch=-1):
    """[theta1, theta2] for ankle-relative-to-hip p; branch = sign of theta2."""
    return ik("swing", p, l1, l2, branch)


def jacobian_stance(q, l1=L1, l2=L2):
    """Eq. 3.9 with columns in q order [theta3, theta2]."""
    return jacobian("stance", q, l1, l2)


def jacobian_swing(q, l1=L1, l2=L2):
    """Jacobian of ``fk_swing``, columns [theta1, theta2]."""
    return jacobian("swing", q, l1, l2)


# ---------------------------------------------------------------------------------------------
# kernel functions of the blocks (p: the numbers ``pack`` gives; no state)
# ---------------------------------------------------------------------------------------------

IK_S, IK_LA, IK_LB, IK_BRANCH = range(4)   # LegIK's p
FK_S, FK_LA, FK_LB = range(3)              # LegFK's p


def ik_outputs(p, s, u, y, t):
    """LegIK: u = (p, v, a), y = (q, qd, qdd) by :func:`ik_core`: q = ik(p) (Eq. 3.7
    corrected), qd = J^-1 v, qdd = J^-1 (a - Jdot qd) (J of Eq. 3.9, columns in q order);
    p = (s, la, lb, branch) of the module docstring."""
    q0, q1, w0, w1, a0, a1 = ik_core(p[IK_S], p[IK_LA], p[IK_LB], p[IK_BRANCH],
                                     u[0], u[1], u[2], u[3], u[4], u[5])
    y[0] = q0
    y[1] = q1
    y[2] = w0
    y[3] = w1
    y[4] = a0
    y[5] = a1


def fk_outputs(p, s, u, y, t):
    """LegFK: u = (q, qd), y = (p, v, x, z) by :func:`fk_core`: p = s (la e(q0) + lb e(q0 +
    q1)) (Eq. 3.8 for the stance hip), v = J qd (Eq. 3.9), x = p[0], z = p[1];
    p = (s, la, lb)."""
    px, pz, vx, vz = fk_core(p[FK_S], p[FK_LA], p[FK_LB], u[0], u[1], u[2], u[3])
    y[0] = px
    y[1] = pz
    y[2] = vx
    y[3] = vz
    y[4] = px
    y[5] = pz


# ---------------------------------------------------------------------------------------------
# blocks
# ---------------------------------------------------------------------------------------------


def _branch_check(v):
    return None if v in (1, -1) else "must be +1 or -1"


class LegIK(KernelBlock, Block):
    """Inverse kinematics of one leg with rates and accelerations.

    q = ik(p) (Eq. 3.7 corrected: the offset angle is atan2(lb sin q1, la + lb cos q1) with the
    link at the fixed joint as ``la``; Eq. 3.7 reuses one symbol for two angles and swaps l1,
    l2), qd = J^-1 v, qdd = J^-1 (a - Jdot qd) with J of Eq. 3.9 (columns in q order). Stance:
    p = hip relative to the ankle, q = [theta3, theta2]; swing: p = ankle relative to the hip,
    q = [theta1, theta2]. ``branch`` is the sign of the knee angle (default +1 stance, -1 swing:
    the human-like knee in front of the ankle-hip line for both legs). Unreachable points are
    clamped to the straight leg; the rates are singular for a straight knee.
    """

    type_name = "leg_ik"
    kind = "function"
    in_ports = (Port("p", 2, "m", "end point position"),
                Port("v", 2, "m/s", "end point velocity"),
                Port("a", 2, "m/s^2", "end point acceleration"))
    out_ports = (Port("q", 2, "rad", "joint angles"),
                 Port("qd", 2, "rad/s", "joint rates"),
                 Port("qdd", 2, "rad/s^2", "joint accelerations"))
    params = (Param("leg", "stance", "", "stance (hip about the ankle) or swing (ankle about "
                    "the hip)", kind="str", choices=LEGS),
              Param("branch", None, "", "sign of the knee angle; default +1 stance, -1 swing",
                    kind="int", check=_branch_check),
              ) + link_params()

    def setup(self):
        self._s, self._la, self._lb = chain_geometry(self.leg, self.l1, self.l2)
        self._b = default_branch(self.leg) if self.branch is None else self.branch

    def pack(self):
        """p = (s, la, lb, branch) (``IK_S`` ... ``IK_BRANCH``); no state."""
        return [self._s, self._la, self._lb, float(self._b)], []

    KERNEL = Kernel(outputs=ik_outputs)


class LegFK(KernelBlock, Block):
    """Forward kinematics of one leg: p = p(q) (Eq. 3.8 for the stance hip) and v = J(q) qd
    (Eq. 3.9, columns in q order). Also the two components of p as scalars ``x`` and ``z``
    for logging. Stance: hip relative to the ankle (the world frame); swing: ankle relative to
    the hip."""

    type_name = "leg_fk"
    kind = "function"
    in_ports = (Port("q", 2, "rad", "joint angles"),
                Port("qd", 2, "rad/s", "joint rates"))
    out_ports = (Port("p", 2, "m", "end point position"),
                 Port("v", 2, "m/s", "end point velocity"),
                 Port("x", 1, "m", "p[0]"),
                 Port("z", 1, "m", "p[1]"))
    params = (Param("leg", "stance", "", "stance or swing", kind="str", choices=LEGS),
              ) + link_params()

    def setup(self):
        self._s, self._la, self._lb = chain_geometry(self.leg, self.l1, self.l2)

    def pack(self):
        """p = (s, la, lb) (``FK_S``, ``FK_LA``, ``FK_LB``); no state."""
        return [self._s, self._la, self._lb], []

    KERNEL = Kernel(outputs=fk_outputs)


__all__ = ["Links", "DEFAULT_LINKS", "link_params", "LINK_PARAM_NAMES", "chain_geometry",
           "default_branch", "fk", "fk_velocity", "jacobian", "jdot_qd", "ik", "ik_full",
           "joint_rates", "joint_accels", "fk_stance", "fk_swing", "ik_stance", "ik_swing",
           "jacobian_stance", "jacobian_swing", "LegIK", "LegFK"]
