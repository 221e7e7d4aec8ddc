"""External force at the stance hip and its joint torques (thesis Sec. 3.3, Eq. 3.26-3.33).

A downward force of magnitude F acts at the hip from ``t_on`` on: F_world = (0, -F).

Joint torques (Eq. 3.26-3.27, corrected). The force does virtual work F . dp = (J^T F) . dq
on the stance leg (J of Eq. 3.9 with columns in q order [theta3, theta2]), so the torque the
actuators must add to cancel it is

    tau_ff = -J^T F = [ (l1 sin(th2+th3) + l2 sin th3) Fx - (l1 cos(th2+th3) + l2 cos th3) Fz,
                        l1 sin(th2+th3) Fx - l1 cos(th2+th3) Fz ]          ([tau3, tau2])

Eq. 3.27 prints these two rows in the opposite order (labelled [tau3, tau2] but it is
[tau2, tau3], because 3.9 has its columns as (theta2, theta3)). For F_world = (0, -F):
tau_ff = F (x_hip, l1 cos(th2+th3)).

Split along the leg (Eq. 3.28-3.29). phi = atan2(z, x) is the direction of the hip seen from
the ankle (phi = th3 + th2/2 for l1 = l2); u = -(cos phi, sin phi) points from the hip to the
ankle and n = (-sin phi, cos phi) is perpendicular to it (the direction of increasing phi).
With alpha = phi - pi/2 (Eq. 3.28: th3 + th2/2 - pi/2 for l1 = l2):

    F_parallel = F_world . u,   F_perpendicular = F_world . n,
    F_world = F_parallel u + F_perpendicular n,

and for F_world = (0, -F) these are F cos alpha and F sin alpha (Eq. 3.29).

Torques of the two parts (Eq. 3.30-3.33), tau_par = -J^T (F_parallel u), tau_perp =
-J^T (F_perpendicular n), tau_par + tau_perp = tau_ff. The parallel part's line of action
passes through the ankle, so it needs no ankle torque; its knee torque is
-l1 F_parallel sin(th2 + th3 - phi), i.e. -F l cos(alpha) sin(th2/2) for l1 = l2 = l. Eq. 3.30
gives +F l cos(alpha) sin(th2/2): the torque the force exerts, not the one that cancels it.
The perpendicular part in world coordinates is F_perpendicular n =
(-F cos(alpha) sin(alpha), -F sin^2(alpha)) for the downward force; Eq. 3.31-3.32 give it with
the opposite sign (an upward F), and Eq. 3.33 has the row order slip of 3.27.
"""
from __future__ import annotations

import math

import numpy as np

from ..base import Block, Param, Port, nonnegative
from ..kernel import Kernel, KernelBlock
from .kinematics import L1, L2, link_params

# the master's time may fall a rounding error short of t_on (t = k dt)
T_ON_TOLERANCE = 1e-9


def world_force(t, F, t_on):
    """(Fx, Fz) = (0, -F) for t >= t_on (within 1e-9 s), else (0, 0)."""
    if t + T_ON_TOLERANCE >= t_on:
        return 0.0, -float(F)
    return 0.0, 0.0


def tau_ff_core(l1, l2, q0, q1, fx, fz):
    """-J^T F for the stance leg on floats: (tau3, tau2)."""
    c0, s0 = math.cos(q0), math.sin(q0)
    c01, s01 = math.cos(q0 + q1), math.sin(q0 + q1)
    t1 = l1 * s01 * fx - l1 * c01 * fz
    t0 = l2 * s0 * fx - l2 * c0 * fz + t1
    return t0, t1


def feedforward_torque(q, F_world, l1=L1, l2=L2):
    """tau_ff = -J^T F_world (Eq. 3.26-3.27 with the rows in q order [tau3, tau2])."""
    return np.array(tau_ff_core(l1, l2, float(q[0]), float(q[1]),
                                float(F_world[0]), float(F_world[1])))


def hip_angle(q, l1=L1, l2=L2):
    """phi = atan2(z, x): direction of the hip from the ankle (th3 + th2/2 for l1 = l2)."""
    q0, q1 = float(q[0]), float(q[1])
    x = l1 * math.cos(q0 + q1) + l2 * math.cos(q0)
    z = l1 * math.sin(q0 + q1) + l2 * math.sin(q0)
    return math.atan2(z, x)


def force_angle(q, l1=L1, l2=L2):
    """alpha = phi - pi/2, Eq. 3.28 (th3 + th2/2 - pi/2 for l1 = l2): the angle between the
    hip-to-ankle direction and a downward force."""
    return hip_angle(q, l1, l2) - 0.5 * math.pi


def parallel_perpendicular(q, F_world, l1=L1, l2=L2):
    """(F_parallel, F_perpendicular): components of F_world along u (hip to ankle) and n
    (perpendicular, towards increasing phi); (F cos alpha, F sin alpha) for (0, -F), Eq. 3.29."""
    phi = hip_angle(q, l1, l2)
    c, s = math.cos(phi), math.sin(phi)
    fx, fz = float(F_world[0]), float(F_world[1])
    return np.array([-(c * fx + s * fz), -s * fx + c * fz])


def split_world(q, F_world, l1=L1, l2=L2):
    """(F_parallel u, F_perpendicular n) as world vectors; they add up to F_world.
    Eq. 3.31-3.32 corrected in sign: (-F cos a sin a, -F sin^2 a) for a downward F."""
    phi = hip_angle(q, l1, l2)
    c, s = math.cos(phi), math.sin(phi)
    fpar, fperp = parallel_perpendicular(q, F_world, l1, l2)
    return np.array([-c * fpar, -s * fpar]), np.array([-s * fperp, c * fperp])


def tau_parallel(q, F_world, l1=L1, l2=L2):
    """-J^T (F_parallel u), Eq. 3.30 (sign corrected): zero ankle torque and the knee torque
    -l1 F_parallel sin(th2 + th3 - phi)."""
    return feedforward_torque(q, split_world(q, F_world, l1, l2)[0], l1, l2)


def tau_parallel_equal_links(q, F, l=L1):
    """Eq. 3.30 for l1 = l2 = l and F_world = (0, -F): [0, -F l cos(alpha) sin(th2/2)]."""
    q0, q1 = float(q[0]), float(q[1])
    alpha = q0 + 0.5 * q1 - 0.5 * math.pi
    return np.array([0.0, -F * l * math.cos(alpha) * math.sin(0.5 * q1)])


def tau_perpendicular(q, F_world, l1=L1, l2=L2):
    """-J^T (F_perpendicular n), Eq. 3.33 with its rows in q order."""
    return feedforward_torque(q, split_world(q, F_world, l1, l2)[1], l1, l2)


HF_F, HF_T_ON, HF_L1, HF_L2 = range(4)  # HipForce's p


def hip_force_outputs(p, s, u, y, t):
    """HipForce: u = q = [theta3, theta2], y = (F, tau_ff, par_perp, tau_par); p = (F, t_on,
    l1, l2).

    F_world = (0, -F) from t_on on (:func:`world_force`), else every output is 0. Then
    tau_ff = -J^T F_world (Eq. 3.26-3.27, rows in q order; :func:`tau_ff_core`); with the hip
    x = l1 cos(q0 + q1) + l2 cos q0, z = l1 sin(q0 + q1) + l2 sin q0, r = sqrt(x^2 + z^2),
    c = x/r = cos phi, sn = z/r = sin phi (Eq. 3.28):
    F_parallel = -(c Fx + sn Fz), F_perpendicular = -sn Fx + c Fz (Eq. 3.29) and
    tau_par = -J^T (F_parallel u) with u = -(c, sn) (Eq. 3.30, sign corrected)."""
    fx, fz = world_force(t, p[HF_F], p[HF_T_ON])
    if fz == 0.0 and fx == 0.0:
        for k in range(8):
            y[k] = 0.0
    else:
        q0 = u[0]
        q1 = u[1]
        l1 = p[HF_L1]
        l2 = p[HF_L2]
        t0, t1 = tau_ff_core(l1, l2, q0, q1, fx, fz)
        x = l1 * math.cos(q0 + q1) + l2 * math.cos(q0)
        zz = l1 * math.sin(q0 + q1) + l2 * math.sin(q0)
        r = math.sqrt(x * x + zz * zz)
        c = x / r
        sn = zz / r
        fpar = -(c * fx + sn * fz)
        p0, p1 = tau_ff_core(l1, l2, q0, q1, -c * fpar, -sn * fpar)
        y[0] = fx
        y[1] = fz
        y[2] = t0
        y[3] = t1
        y[4] = fpar
        y[5] = -sn * fx + c * fz
        y[6] = p0
        y[7] = p1


class HipForce(KernelBlock, Block):
    """Downward external force at the stance hip and the torques that cancel it.

    F = (0, -F) for t >= t_on (else 0), tau_ff = -J^T F (Eq. 3.26-3.27; the rows are in q
    order [tau3, tau2], which Eq. 3.27 prints swapped), par_perp = (F_parallel,
    F_perpendicular) = (F cos alpha, F sin alpha) with alpha = phi_hip - pi/2 (Eq. 3.28-3.29,
    alpha = th3 + th2/2 - pi/2 for equal links), tau_par = -J^T (F_parallel u) (Eq. 3.30 with
    its sign corrected; ``tau_parallel``), routed to muscles #1-#3 by the stance allocation.
    Input q = [theta3, theta2] of the stance leg.
    """

    type_name = "hip_force"
    kind = "function"
    in_ports = (Port("q", 2, "rad", "stance joint angles [theta3, theta2]"),)
    out_ports = (Port("F", 2, "N", "world force at the hip"),
                 Port("tau_ff", 2, "N m", "-J^T F: actuator torque that cancels F"),
                 Port("par_perp", 2, "N", "F_parallel (hip to ankle), F_perpendicular"),
                 Port("tau_par", 2, "N m", "-J^T (F_parallel u): the part of tau_ff that "
                      "cancels F_parallel (zero ankle torque, Eq. 3.30)"))
    params = (Param("F", 0.0, "N", "magnitude of the downward force", check=nonnegative),
              Param("t_on", 0.3, "s", "time the force is switched on"),
              ) + link_params()

    def pack(self):
        """p = (F, t_on, l1, l2) (``HF_F`` ... ``HF_L2``); no state."""
        return [self.F, self.t_on, self.l1, self.l2], []

    KERNEL = Kernel(outputs=hip_force_outputs)


__all__ = ["world_force", "tau_ff_core", "feedforward_torque", "hip_angle", "force_angle",
           "parallel_perpendicular", "split_world", "tau_parallel", "tau_parallel_equal_links",
           "tau_perpendicular", "HipForce"]
