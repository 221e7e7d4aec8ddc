"""Conventional joint drive (Sec. 3.4.4, "conventional model"): one geared DC motor per joint.

The thesis couples each conventional motor rigidly to its joint ("joint angle is taken
directly as position reference and joint torques is taken as external torques"). With a real
plant in a co-simulation the motor and the link are separate dynamic systems, so the gear is
modelled as what it physically is: a stiff torsional spring-damper between the gear output
and the joint (the torsional stiffness of a harmonic drive),

    tau_j = k_g (x - q) + b_g (xd - qd)                 (joint torque from the drive)

where ``x`` is the gear-output angle of the motor. The motor feels the reaction ``-tau_j``
at its output. To produce a commanded joint torque ``T`` at the reference posture, the motor's
position reference is pre-deflected by the spring:

    x_ref = q_ref + T / k_g

This is the conventional counterpart of the muscle's displacement reference (Eq. 3.45) with
the wire spring replaced by the gear's much stiffer one.
"""
from __future__ import annotations

from ..base import Block, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelBlock

_STIFF = Param("k_g", 1.0e4, "N m/rad",
               "torsional stiffness of the gear (harmonic-drive class, 1e4 N m/rad)",
               check=positive)
_DAMP = Param("b_g", 2.0, "N m s/rad", "torsional damping of the gear", check=nonnegative)


def drive_reference_outputs(p, s, u, y, t):
    """x_ref_e = q_ref_e + T_e / k_g, computed as q_ref_e + T_e * (1/k_g) (e = 0, 1;
    u = [T, q_ref], p = [1/k_g])."""
    y[0] = u[2] + u[0] * p[0]
    y[1] = u[3] + u[1] * p[0]


def drive_force_outputs(p, s, u, y, t):
    """tau_e = k_g (x_e - q_e) + b_g (xd_e - qd_e), load_e = -tau_e (e = 0, 1;
    u = [x, xd, q, qd], y = [tau, load], p = [k_g, b_g])."""
    for e in range(2):
        y[e] = p[0] * (u[e] - u[4 + e]) + p[1] * (u[2 + e] - u[6 + e])
        y[2 + e] = -y[e]


class DriveReference(KernelBlock, Block):
    """Motor position references of a conventional leg: x_ref = q_ref + T / k_g.

    Kernel ``drive_reference_outputs``; p = [1/k_g], no state."""

    type_name = "drive_reference"
    kind = "function"
    in_ports = (Port("T", 2, "N m", "commanded joint torques (after saturation)"),
                Port("q_ref", 2, "rad", "reference joint angles"))
    out_ports = (Port("x_ref", 2, "rad", "gear-output angle references of the two motors"),)
    params = (_STIFF,)

    def setup(self) -> None:
        self._inv_k = 1.0 / self.k_g

    def pack(self):
        return [self._inv_k], []

    KERNEL = Kernel(drive_reference_outputs)


class DriveForce(KernelBlock, Block):
    """Joint torques of a conventional leg's gear springs and their reaction on the motors:
    tau = k_g (x - q) + b_g (xd - qd), load = -tau.

    Kernel ``drive_force_outputs``; p = [k_g, b_g], no state."""

    type_name = "drive_force"
    kind = "function"
    in_ports = (Port("x", 2, "rad", "gear-output angles of the motors"),
                Port("xd", 2, "rad/s", "gear-output rates of the motors"),
                Port("q", 2, "rad", "joint angles (plant)"),
                Port("qd", 2, "rad/s", "joint rates (plant)"))
    out_ports = (Port("tau", 2, "N m", "joint torques applied to the plant"),
                 Port("load", 2, "N m", "torque the joint exerts on each motor's output"))
    params = (_STIFF, _DAMP)

    def pack(self):
        return [float(self.k_g), float(self.b_g)], []

    KERNEL = Kernel(drive_force_outputs)


__all__ = ["DriveReference", "DriveForce"]
