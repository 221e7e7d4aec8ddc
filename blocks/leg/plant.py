"""The leg itself: rigid two-link forward dynamics integrated with classic RK4.

This is the real multibody model, D(q) qdd + C(q, qd) qd + g(q) = tau + J^T F - b qd (see
``dynamics`` for D, C, g and the corrections to Eq. 3.13-3.17), not the thesis' deflection
approximation of Eq. 3.50-3.55. Stance: the chain turns about the ankle, q = [theta3, theta2],
and a world force F at the hip enters as the generalised force J^T F (J of Eq. 3.9, columns in
q order). Swing: about a fixed hip, q = [theta1, theta2]; the F input is accepted and ignored.
b is a viscous damping at each joint (on the joint's own rate).

Exact algorithm (a C implementation repeats these IEEE-754 double operations in this order, with
no fused multiply-add, and matches to rounding):

Constants (``dynamics.chain_dynamics``): s, la, lb, alpha, beta, delta, G0, G1;
sla = s*la, slb = s*lb (stance: s = 1, la = l2, lb = l1; swing: s = -1, la = l1, lb = l2, and
F is replaced by (0, 0)).

f(x) for x = [q0, q1, w0, w1] with inputs tau0, tau1, fx, fz held:
    c0 = cos(q0); s0 = sin(q0); c01 = cos(q0 + q1); s01 = sin(q0 + q1)
    c1 = cos(q1); s1 = sin(q1)
    d11 = alpha + 2.0*beta*c1          [(2.0*beta)*c1]
    d12 = delta + beta*c1
    h = beta*s1
    g1 = G1*c01
    Q0 = (sla*c0 + slb*c01)*fz - (sla*s0 + slb*s01)*fx
    Q1 = slb*c01*fz - slb*s01*fx       [(slb*c01)*fz - (slb*s01)*fx]
    r0 = tau0 + Q0 - b*w0 + h*(2.0*w0 + w1)*w1 - G0*c0 - g1      (left to right)
    r1 = tau1 + Q1 - b*w1 - h*w0*w0 - g1                          [h*w0*w0 = (h*w0)*w0]
    det = d11*delta - d12*d12
    a0 = (delta*r0 - d12*r1)/det
    a1 = (d11*r1 - d12*r0)/det
    f(x) = [w0, w1, a0, a1]

One sample period dt: h = dt/n_sub, hh = 0.5*h, h6 = h/6.0; repeat n_sub times:
    k1 = f(x)
    k2 = f(x + hh*k1)            (elementwise x_j + hh*k1_j)
    k3 = f(x + hh*k2)
    k4 = f(x + h*k3)
    x_j = x_j + h6*(k1_j + 2.0*k2_j + 2.0*k3_j + k4_j)   [sum left to right]

n_sub default 1: the leg's own time scales are ~0.1 s (pendulum, sqrt(l/g)) against dt = 1e-4 s,
so RK4's local error ~ (dt/0.1 s)^5 ~ 1e-15 relative; one sub-step keeps the passive energy
drift far below 1e-6 over 1 s (tested). Sub-steps only matter with large damping or much
larger sample periods. Inputs are held (zero-order hold) over the whole period.
"""
from __future__ import annotations

import math


from ..base import Block, BlockError, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelStateBlock
from .dynamics import chain_dynamics
from .kinematics import LEGS, Links, link_params


def plant_constants(leg, links: Links, damping=0.0):
    """(sla, slb, alpha, beta, delta, G0, G1, b, use_force) for ``rk4_step``."""
    s, la, lb, alpha, beta, delta, G0, G1 = chain_dynamics(leg, links)
    return (s * la, s * lb, alpha, beta, delta, G0, G1, float(damping), leg == "stance")


def deriv(c, q0, q1, w0, w1, tau0, tau1, fx, fz):
    """The state derivative f(x) of the module docstring: (w0, w1, a0, a1); ``c`` from
    ``plant_constants``."""
    sla, slb, alpha, beta, delta, G0, G1, b, _ = c
    return deriv_core(sla, slb, alpha, beta, delta, G0, G1, b, q0, q1, w0, w1, tau0, tau1,
                      fx, fz)


def deriv_core(sla, slb, alpha, beta, delta, G0, G1, b, q0, q1, w0, w1, tau0, tau1, fx, fz):
    """f(x) on floats: (w0, w1, a0, a1)."""
    c0 = math.cos(q0)
    s0 = math.sin(q0)
    c01 = math.cos(q0 + q1)
    s01 = math.sin(q0 + q1)
    c1 = math.cos(q1)
    s1 = math.sin(q1)
    d11 = alpha + 2.0 * beta * c1
    d12 = delta + beta * c1
    h = beta * s1
    g1 = G1 * c01
    Q0 = (sla * c0 + slb * c01) * fz - (sla * s0 + slb * s01) * fx
    Q1 = slb * c01 * fz - slb * s01 * fx
    r0 = tau0 + Q0 - b * w0 + h * (2.0 * w0 + w1) * w1 - G0 * c0 - g1
    r1 = tau1 + Q1 - b * w1 - h * w0 * w0 - g1
    det = d11 * delta - d12 * d12
    return w0, w1, (delta * r0 - d12 * r1) / det, (d11 * r1 - d12 * r0) / det


def rk4_step(c, x, tau, F, dt, n_sub=1):
    """Advance x = (q0, q1, w0, w1) by dt with inputs held: n_sub classic RK4 sub-steps."""
    q0, q1, w0, w1 = (float(v) for v in x)
    t0, t1 = float(tau[0]), float(tau[1])
    if c[8]:
        fx, fz = float(F[0]), float(F[1])
    else:
        fx = fz = 0.0
    sla, slb, alpha, beta, delta, G0, G1, b, _ = c
    return rk4_core(sla, slb, alpha, beta, delta, G0, G1, b, q0, q1, w0, w1, t0, t1, fx, fz,
                    dt, n_sub)


def rk4_core(sla, slb, alpha, beta, delta, G0, G1, b, q0, q1, w0, w1, t0, t1, fx, fz, dt,
             n_sub):
    """``rk4_step`` on floats (the F of a swing leg already replaced by 0): the new
    (q0, q1, w0, w1)."""
    h = dt / n_sub
    hh = 0.5 * h
    h6 = h / 6.0
    for _ in range(n_sub):
        a1, b1, c1, d1 = deriv_core(sla, slb, alpha, beta, delta, G0, G1, b,
                                    q0, q1, w0, w1, t0, t1, fx, fz)
        a2, b2, c2, d2 = deriv_core(sla, slb, alpha, beta, delta, G0, G1, b,
                                    q0 + hh * a1, q1 + hh * b1, w0 + hh * c1, w1 + hh * d1,
                                    t0, t1, fx, fz)
        a3, b3, c3, d3 = deriv_core(sla, slb, alpha, beta, delta, G0, G1, b,
                                    q0 + hh * a2, q1 + hh * b2, w0 + hh * c2, w1 + hh * d2,
                                    t0, t1, fx, fz)
        a4, b4, c4, d4 = deriv_core(sla, slb, alpha, beta, delta, G0, G1, b,
                                    q0 + h * a3, q1 + h * b3, w0 + h * c3, w1 + h * d3,
                                    t0, t1, fx, fz)
        q0 = q0 + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        q1 = q1 + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        w0 = w0 + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        w1 = w1 + h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
    return q0, q1, w0, w1


# the layout of LegPlant's p and s (LegPlant.pack)
(PL_SLA, PL_SLB, PL_ALPHA, PL_BETA, PL_DELTA, PL_G0, PL_G1, PL_B, PL_DT, PL_NSUB,
 PL_FORCE) = range(11)
PL_Q0, PL_Q1, PL_W0, PL_W1, PL_PENDING = range(5)


def plant_outputs(p, s, u, y, t):
    """LegPlant: y = (q, qd) = the state (q0, q1, qd0, qd1). With ``start: reference`` the
    first call first sets the state to the inputs q_init, qd_init (u[4:8], read at t = 0
    only)."""
    if s[PL_PENDING] != 0.0:
        s[PL_Q0] = u[4]
        s[PL_Q1] = u[5]
        s[PL_W0] = u[6]
        s[PL_W1] = u[7]
        s[PL_PENDING] = 0.0
    y[0] = s[PL_Q0]
    y[1] = s[PL_Q1]
    y[2] = s[PL_W0]
    y[3] = s[PL_W1]


def plant_update(p, s, u, t):
    """LegPlant: one sample period dt of D(q) qdd + C(q, qd) qd + g(q) = tau + J^T F - b qd,
    n_sub classic RK4 sub-steps with u = (tau, F) held (:func:`rk4_core`, the exact float
    sequence of the module docstring); a swing leg (use_force = 0) takes F = (0, 0)."""
    if p[PL_FORCE] != 0.0:
        fx = u[2]
        fz = u[3]
    else:
        fx = 0.0
        fz = 0.0
    q0, q1, w0, w1 = rk4_core(p[PL_SLA], p[PL_SLB], p[PL_ALPHA], p[PL_BETA], p[PL_DELTA],
                              p[PL_G0], p[PL_G1], p[PL_B], s[PL_Q0], s[PL_Q1], s[PL_W0],
                              s[PL_W1], u[0], u[1], fx, fz, p[PL_DT], int(p[PL_NSUB]))
    s[PL_Q0] = q0
    s[PL_Q1] = q1
    s[PL_W0] = w0
    s[PL_W1] = w1


def _vec2(v):
    return None if v.size == 2 else "must have 2 entries"


class LegPlant(KernelStateBlock, Block):
    """Rigid two-link leg, D(q) qdd + C(q, qd) qd + g(q) = tau + J^T F - damping qd, integrated
    with classic RK4 (n_sub sub-steps per sample period, inputs held).

    Stance: about the ankle, q = [theta3, theta2], the world hip force F enters as J^T F
    (Eq. 3.26 with J of Eq. 3.9, columns in q order). Swing: about a fixed hip, q = [theta1,
    theta2], F is ignored. D, C, g are Eq. 3.13 (stance) and the corrected Eq. 3.16-3.17
    (swing), not the deflection model of Eq. 3.50-3.55. The module docstring gives the exact
    float sequence (state [q0, q1, qd0, qd1], the four RK4 stages and the 2x2 solve).
    q0 defaults to the Case1 reference pose at t = 0 (stance [95, 10] deg, swing [85, -10] deg),
    qd0 to zero.

    ``start: reference`` adds two inputs, ``q_init`` and ``qd_init``, read once at t = 0 (like
    Simulink's external initial condition): the leg then starts exactly on its reference,
    whatever the trajectory (Case2 starts moving). They are feedthrough inputs, so the
    reference chain is scheduled before the plant; they are ignored after t = 0.
    """

    type_name = "leg_plant"
    kind = "stateful"
    in_ports = (Port("tau", 2, "N m", "actuator joint torques [fixed joint, knee]"),
                Port("F", 2, "N", "world force at the hip (stance; ignored for swing)"))
    out_ports = (Port("q", 2, "rad", "joint angles"),
                 Port("qd", 2, "rad/s", "joint rates"))
    params = (Param("leg", "stance", "", "stance (about the ankle) or swing (about a fixed hip)",
                    kind="str", choices=LEGS),
              Param("q0", None, "rad", "initial joint angles (default: Case1 reference at t=0)",
                    kind="vector", check=_vec2),
              Param("qd0", None, "rad/s", "initial joint rates (default 0)", kind="vector",
                    check=_vec2),
              Param("n_sub", 1, "", "RK4 sub-steps per sample period", kind="int",
                    check=positive),
              Param("damping", 0.0, "N m s/rad", "viscous damping at each joint",
                    check=nonnegative),
              Param("start", "params", "", "'params': start at q0/qd0; 'reference': start at "
                    "the q_init/qd_init inputs at t = 0", kind="str",
                    choices=("params", "reference")),
              ) + link_params()

    def __init__(self, name="", dt=1e-3, **values):
        super().__init__(name, dt, **values)
        if self.start == "reference":
            self.in_ports = type(self).in_ports + (
                Port("q_init", 2, "rad", "initial joint angles (read at t = 0)",
                     feedthrough=True),
                Port("qd_init", 2, "rad/s", "initial joint rates (read at t = 0)",
                     feedthrough=True))

    def setup(self):
        links = Links.of(self)
        self._c = plant_constants(self.leg, links, self.damping)
        if self.q0 is None:
            from .trajectory import initial_state
            q, _ = initial_state(1, self.leg, links=links)
        else:
            q = self.q0
        w = (0.0, 0.0) if self.qd0 is None else self.qd0
        self._q0, self._q1, self._w0, self._w1 = (float(q[0]), float(q[1]), float(w[0]),
                                                  float(w[1]))
        self._pending = self.start == "reference"
        (self._sla, self._slb, self._alpha, self._beta, self._delta, self._G0, self._G1,
         self._b, _) = self._c
        if not self.dt > 0:
            raise BlockError("leg_plant needs a sample period dt > 0")

    def pack(self):
        """p = (sla, slb, alpha, beta, delta, G0, G1, b, dt, n_sub, use_force) (``PL_SLA``
        ... ``PL_FORCE``); s = (q0, q1, qd0, qd1, pending) (``PL_Q0`` ... ``PL_PENDING``;
        pending: 1.0 until the first ``outputs`` of ``start: reference``)."""
        return ([self._sla, self._slb, self._alpha, self._beta, self._delta, self._G0,
                 self._G1, self._b, self.dt, float(self.n_sub), 1.0 if self._c[8] else 0.0],
                [self._q0, self._q1, self._w0, self._w1, 1.0 if self._pending else 0.0])

    KERNEL = Kernel(plant_outputs, plant_update)


__all__ = ["plant_constants", "deriv", "deriv_core", "rk4_step", "rk4_core", "LegPlant"]
