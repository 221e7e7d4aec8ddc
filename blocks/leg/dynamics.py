"""Rigid-body dynamics of the stance and the swing leg (thesis Eq. 3.10-3.17).

tau = D(q) qdd + C(q, qd) qd + g(q)   (Eq. 3.10)

Both legs are a two-link chain: a base link "a" turning about the fixed joint at angle q0 and
a distal link "b" at q0 + q1, with ``e(phi) = (cos phi, sin phi)``, COM of a at s*lca*e(q0) and
COM of b at s*(la e(q0) + lcb e(q0+q1)) (the sign s as in ``kinematics``):

    stance: s = +1, a = shank (m2, l2, lc2, I2), b = thigh (m1, lc1, I1), q = [theta3, theta2]
    swing:  s = -1, a = thigh (m1, l1, lc1, I1), b = shank (m2, lc2, I2), q = [theta1, theta2]

With alpha = Ia + ma lca^2 + Ib + mb (la^2 + lcb^2), beta = mb la lcb, delta = Ib + mb lcb^2,
h = beta sin q1, G0 = s g (ma lca + mb la), G1 = s g mb lcb:

    D = [[alpha + 2 beta cos q1, delta + beta cos q1],
         [delta + beta cos q1,   delta             ]]
    C qd = [-h (2 qd0 + qd1) qd1,  h qd0^2]
    g(q) = [G0 cos q0 + G1 cos(q0+q1),  G1 cos(q0+q1)]
    V(q) = s g ((ma lca + mb la) sin q0 + mb lcb sin(q0+q1))      (potential energy)

Stance, written out (Eq. 3.12-3.13, which are right):
    d11 = m2 lc2^2 + m1 (l2^2 + lc1^2 + 2 l2 lc1 cos th2) + I1 + I2
    d12 = d21 = m1 (lc1^2 + l2 lc1 cos th2) + I1,   d22 = m1 lc1^2 + I1
    C qd = [-h (2 th3' + th2') th2',  h th3'^2],   h = m1 l2 lc1 sin th2
    g = [(m2 lc2 + m1 l2) g cos th3 + m1 lc1 g cos(th2+th3),  m1 lc1 g cos(th2+th3)]
Corrections: Eq. 3.14 writes th2'' inside the Coriolis term where th2' belongs and l1 lc1 in
d12 where 3.13 (correctly) has l2 lc1; Eq. 3.15 has a spurious h th3' term and h(th3'^2 +
th2' th3') where h th3'^2 belongs.

Swing, written out (Eq. 3.16-3.17):
    d11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos th2) + I1 + I2
    d12 = m2 (lc2^2 + l1 lc2 cos th2) + I2,   d22 = m2 lc2^2 + I2
    C qd = [-h (2 th1' + th2') th2',  h th1'^2],   h = m2 l1 lc2 sin th2
    g = [-(m1 lc1 + m2 l1) g cos th1 - m2 lc2 g cos(th1+th2),  -m2 lc2 g cos(th1+th2)]
Corrections: Eq. 3.16 prints cos th3 in the gravity term where cos th1 belongs; Eq. 3.17's
velocity term h (th1' + th2') th1' is h th1'^2 (same slip as Eq. 3.15).

The swing leg is modelled about a fixed hip, as in the thesis (the hip's own acceleration
is not fed back).

Forward dynamics: qdd = D^-1 (tau - C qd - g) with the closed-form 2x2 solve
    det = d11 d22 - d12^2,  qdd0 = (d22 r0 - d12 r1)/det,  qdd1 = (d11 r1 - d12 r0)/det.
"""
from __future__ import annotations

import math

import numpy as np

from ..base import Block, Param, Port
from ..kernel import Kernel, KernelBlock
from .kinematics import DEFAULT_LINKS, LEGS, Links, check_leg, link_params


def chain_dynamics(leg: str, links: Links = DEFAULT_LINKS):
    """(s, la, lb, alpha, beta, delta, G0, G1) of the module docstring."""
    L = links
    if check_leg(leg) == "stance":
        s = 1.0
        ma, la, lca, Ia = L.m2, L.l2, L.c2, L.I2
        mb, lb, lcb, Ib = L.m1, L.l1, L.c1, L.I1
    else:
        s = -1.0
        ma, la, lca, Ia = L.m1, L.l1, L.c1, L.I1
        mb, lb, lcb, Ib = L.m2, L.l2, L.c2, L.I2
    alpha = Ia + ma * lca * lca + Ib + mb * (la * la + lcb * lcb)
    beta = mb * la * lcb
    delta = Ib + mb * lcb * lcb
    G0 = s * L.g * (ma * lca + mb * la)
    G1 = s * L.g * mb * lcb
    return s, float(la), float(lb), alpha, beta, delta, G0, G1


def id_core(alpha, beta, delta, G0, G1, q0, q1, w0, w1, a0, a1):
    """Inverse dynamics on floats: returns (tau0, tau1)."""
    c1 = math.cos(q1)
    h = beta * math.sin(q1)
    d11 = alpha + 2.0 * beta * c1
    d12 = delta + beta * c1
    g1 = G1 * math.cos(q0 + q1)
    tau0 = d11 * a0 + d12 * a1 - h * (2.0 * w0 + w1) * w1 + G0 * math.cos(q0) + g1
    tau1 = d12 * a0 + delta * a1 + h * w0 * w0 + g1
    return tau0, tau1


def mass_matrix(leg, q, links: Links = DEFAULT_LINKS):
    """D(q) (Eq. 3.13 for the stance leg)."""
    _, _, _, alpha, beta, delta, _, _ = chain_dynamics(leg, links)
    c1 = math.cos(float(q[1]))
    d12 = delta + beta * c1
    return np.array([[alpha + 2.0 * beta * c1, d12], [d12, delta]])


def coriolis(leg, q, qd, links: Links = DEFAULT_LINKS):
    """C(q, qd) qd."""
    _, _, _, _, beta, _, _, _ = chain_dynamics(leg, links)
    h = beta * math.sin(float(q[1]))
    w0, w1 = float(qd[0]), float(qd[1])
    return np.array([-h * (2.0 * w0 + w1) * w1, h * w0 * w0])


def gravity(leg, q, links: Links = DEFAULT_LINKS):
    """g(q) = dV/dq."""
    _, _, _, _, _, _, G0, G1 = chain_dynamics(leg, links)
    q0, q1 = float(q[0]), float(q[1])
    g1 = G1 * math.cos(q0 + q1)
    return np.array([G0 * math.cos(q0) + g1, g1])


def bias(leg, q, qd, links: Links = DEFAULT_LINKS):
    """C(q, qd) qd + g(q)."""
    return coriolis(leg, q, qd, links) + gravity(leg, q, links)


def inverse_dynamics(leg, q, qd, qdd, links: Links = DEFAULT_LINKS):
    """tau = D qdd + C qd + g (Eq. 3.10, corrected 3.14-3.17)."""
    _, _, _, alpha, beta, delta, G0, G1 = chain_dynamics(leg, links)
    return np.array(id_core(alpha, beta, delta, G0, G1, float(q[0]), float(q[1]),
                            float(qd[0]), float(qd[1]), float(qdd[0]), float(qdd[1])))


def forward_dynamics(leg, q, qd, tau, links: Links = DEFAULT_LINKS):
    """qdd = D^-1 (tau - C qd - g) (closed-form 2x2 solve)."""
    D = mass_matrix(leg, q, links)
    r = np.asarray(tau, float) - bias(leg, q, qd, links)
    det = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
    return np.array([D[1, 1] * r[0] - D[0, 1] * r[1], D[0, 0] * r[1] - D[1, 0] * r[0]]) / det


def potential_energy(leg, q, links: Links = DEFAULT_LINKS):
    """V(q), zero with both links horizontal at the fixed joint's height."""
    G0, G1 = chain_dynamics(leg, links)[6:]
    q0, q1 = float(q[0]), float(q[1])
    return G0 * math.sin(q0) + G1 * math.sin(q0 + q1)


def kinetic_energy(leg, q, qd, links: Links = DEFAULT_LINKS):
    """qd^T D(q) qd / 2."""
    w = np.asarray(qd, float)
    return 0.5 * float(w @ mass_matrix(leg, q, links) @ w)


def energy(leg, q, qd, links: Links = DEFAULT_LINKS):
    """Total mechanical energy T + V."""
    return kinetic_energy(leg, q, qd, links) + potential_energy(leg, q, links)


ID_ALPHA, ID_BETA, ID_DELTA, ID_G0, ID_G1 = range(5)  # InverseDynamics' p


def id_outputs(p, s, u, y, t):
    """InverseDynamics: u = (q, qd, qdd), y = tau = D(q) qdd + C(q, qd) qd + g(q) (Eq. 3.10,
    D, C, g of the module docstring; Eq. 3.12-3.13 stance, corrected 3.16-3.17 swing) by
    :func:`id_core`; p = (alpha, beta, delta, G0, G1)."""
    tau0, tau1 = id_core(p[ID_ALPHA], p[ID_BETA], p[ID_DELTA], p[ID_G0], p[ID_G1],
                         u[0], u[1], u[2], u[3], u[4], u[5])
    y[0] = tau0
    y[1] = tau1


class InverseDynamics(KernelBlock, Block):
    """Inverse dynamics tau = D(q) qdd + C(q, qd) qd + g(q) of one leg (Eq. 3.10-3.17).

    Stance (q = [theta3, theta2], tau = [tau3, tau2]): Eq. 3.12-3.13, which are right (3.14-3.15
    as printed are not: th2'' for th2' in the Coriolis term, l1 lc1 for l2 lc1, a spurious
    h th3' term and h(th3'^2 + th2' th3') for h th3'^2). Swing (q = [theta1, theta2], tau =
    [tau1, tau2]): Eq. 3.16-3.17 with cos theta1 where 3.16 prints cos theta3 and h th1'^2
    where 3.17 prints h (th1' + th2') th1'. See the module docstring for D, C, g.
    """

    type_name = "inverse_dynamics"
    kind = "function"
    in_ports = (Port("q", 2, "rad", "joint angles"),
                Port("qd", 2, "rad/s", "joint rates"),
                Port("qdd", 2, "rad/s^2", "joint accelerations"))
    out_ports = (Port("tau", 2, "N m", "joint torques [fixed joint, knee]"),)
    params = (Param("leg", "stance", "", "stance or swing", kind="str", choices=LEGS),
              ) + link_params()

    def setup(self):
        c = chain_dynamics(self.leg, Links.of(self))
        self._alpha, self._beta, self._delta, self._G0, self._G1 = c[3:]

    def pack(self):
        """p = (alpha, beta, delta, G0, G1) of the module docstring (``ID_ALPHA`` ...
        ``ID_G1``); no state."""
        return [self._alpha, self._beta, self._delta, self._G0, self._G1], []

    KERNEL = Kernel(outputs=id_outputs)


__all__ = ["chain_dynamics", "id_core", "mass_matrix", "coriolis", "gravity", "bias",
           "inverse_dynamics", "forward_dynamics", "potential_energy", "kinetic_energy",
           "energy", "InverseDynamics"]
