"""The discrete PID controller."""
from __future__ import annotations

import math

from ..base import Block, BlockError, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelStateBlock


class PID(KernelStateBlock, Block):
    """Discrete PID controller on the error input ``e``, sample period dt (the block's dt).

    ``v_k = Kp e_k + I_k + D_k``,   ``u_k = sat(v_k, lower, upper)`` (output port ``u``).

    Integral (exact integral of the zero-order-held error): ``I_{k+1} = I_k + Ki dt e_k`` (+ the
    anti-windup term below), ``I_0 = 0``.

    Derivative: ``Kd s / (Tf s + 1)`` discretised by the backward difference (stable for every
    Tf >= 0, and Tf = 0 gives the plain difference quotient ``Kd (e_k - e_{k-1}) / dt``):
    ``D_k = Tf/(Tf+dt) D_{k-1} + Kd/(Tf+dt) (e_k - e_{k-1})``, with ``D_{-1} = 0`` and
    ``e_{-1} = e_0`` (no derivative kick on the first sample). The area of the response to an
    error step of size de is exactly ``sum_k D_k dt = Kd de``, as in continuous time.
    (The "N form" ``Kd s / (1 + s Kd/(Kp N))`` is ``Tf = Kd / (Kp N)``.)

    Anti-windup (only active with a limit):
    ``clamp`` (default): conditional integration — the integral is frozen (``I_{k+1} = I_k``)
    while the unsaturated output ``v_k`` is beyond a limit and ``Ki e_k`` pushes it further out.
    ``backcalc``: back-calculation ``I_{k+1} = I_k + Ki dt e_k + (dt/Tt)(u_k - v_k)``, tracking
    time ``Tt`` (default ``Kp/Ki`` = Ti, or dt when Kp = 0); requires ``Tt >= dt``.
    ``none``: plain integration (winds up; for comparison).

    Kind "function": the P (and D) paths are direct feedthrough.
    """

    type_name = "pid"
    kind = "function"
    in_ports = (Port("e", 1, doc="control error (reference - measurement)"),)
    out_ports = (Port("u", 1, doc="controller output, within [lower, upper]"),)
    params = (
        Param("Kp", 1.0, doc="proportional gain"),
        Param("Ki", 0.0, "1/s", "integral gain"),
        Param("Kd", 0.0, "s", "derivative gain"),
        Param("Tf", 0.0, "s", "derivative filter time constant (0: unfiltered difference)",
              check=nonnegative),
        Param("lower", None, doc="lower output limit (omit for none)"),
        Param("upper", None, doc="upper output limit (omit for none)"),
        Param("antiwindup", "clamp", doc="clamp | backcalc | none", kind="str",
              choices=("clamp", "backcalc", "none")),
        Param("Tt", None, "s", "back-calculation tracking time (default Ti = Kp/Ki)",
              check=positive),
    )

    KERNEL = None  # set below the class: Kernel(pid_outputs, pid_update)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.lower is not None and self.upper is not None and self.lower >= self.upper:
            raise BlockError(f"lower = {self.lower} must be smaller than upper = {self.upper}",
                       "lower")

    def setup(self):
        dt = self.dt
        self._lo = -math.inf if self.lower is None else self.lower
        self._hi = math.inf if self.upper is None else self.upper
        self._beta = self.Tf / (self.Tf + dt)
        self._gamma = self.Kd / (self.Tf + dt)
        self._kidt = self.Ki * dt
        aw = self.antiwindup
        if self.lower is None and self.upper is None:
            aw = "none"
        self._aw = aw
        if aw == "backcalc":
            Tt = self.Tt
            if Tt is None:
                Tt = self.Kp / self.Ki if (self.Kp > 0 and self.Ki > 0) else dt
                Tt = max(Tt, dt)
            if Tt < dt * (1 - 1e-12):
                raise BlockError(f"Tt = {Tt} s is shorter than dt = {dt} s: the discrete "
                                 f"back-calculation would overshoot", "Tt")
            self._bc = dt / Tt

    def pack(self):
        """p: Kp, beta = Tf/(Tf+dt), gamma = Kd/(Tf+dt), Ki dt, lower, upper (-inf/inf when
        absent), the anti-windup mode (AW_NONE, AW_CLAMP, AW_BACKCALC; none without limits),
        dt/Tt (backcalc, else 0); s: I_k, D_{k-1}, e_{k-1}, started, all 0 (started = 0 before
        the first update: e_{-1} = e_0)."""
        aw = {"none": AW_NONE, "clamp": AW_CLAMP, "backcalc": AW_BACKCALC}[self._aw]
        bc = self._bc if self._aw == "backcalc" else 0.0
        p = [self.Kp, self._beta, self._gamma, self._kidt, self._lo, self._hi, aw, bc]
        return p, [0.0, 0.0, 0.0, 0.0]

    @property
    def integral(self) -> float:
        """The integral state I_k (for monitoring and tests)."""
        return float(self.state[PID_I])


# the layout of p and s (PID.pack)
KP, BETA, GAMMA, KIDT, LO, HI, AW, BC = range(8)
PID_I, PID_D, PID_EP, PID_STARTED = range(4)
AW_NONE, AW_CLAMP, AW_BACKCALC = 0.0, 1.0, 2.0


def _pid_v(p, s, e):
    """``(v_k, D_k)`` for the error ``e``: ``e_{k-1}`` (``e`` before the first update),
    ``D_k = beta D_{k-1} + gamma (e_k - e_{k-1})``, ``v_k = Kp e_k + I_k + D_k``."""
    ep = e if s[PID_STARTED] == 0.0 else s[PID_EP]
    D = p[BETA] * s[PID_D] + p[GAMMA] * (e - ep)
    v = p[KP] * e + s[PID_I] + D
    return v, D


def pid_outputs(p, s, u, y, t):
    """``u_k = sat(v_k, lower, upper)`` (the class docstring)."""
    v, _D = _pid_v(p, s, u[0])
    lo = p[LO]
    hi = p[HI]
    y[0] = lo if v < lo else hi if v > hi else v


def pid_update(p, s, u, t):
    """``I_{k+1} = I_k + Ki dt e_k`` with the anti-windup of the class docstring (clamp: the
    increment is 0 while ``v_k`` is beyond a limit and it pushes further out; backcalc: plus
    ``(dt/Tt)(u_k - v_k)``), then ``D``, ``e_{k-1}`` and the start flag advance."""
    e = u[0]
    v, D = _pid_v(p, s, e)
    lo = p[LO]
    hi = p[HI]
    dI = p[KIDT] * e
    aw = p[AW]
    if aw == AW_CLAMP:
        if (v > hi and dI > 0.0) or (v < lo and dI < 0.0):
            dI = 0.0
    elif aw == AW_BACKCALC:
        sat = lo if v < lo else hi if v > hi else v
        dI += p[BC] * (sat - v)
    s[PID_I] += dI
    s[PID_D] = D
    s[PID_EP] = e
    s[PID_STARTED] = 1.0


PID.KERNEL = Kernel(pid_outputs, pid_update)
