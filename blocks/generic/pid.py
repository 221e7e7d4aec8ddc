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
        self._I = 0.0
        self._D = 0.0
        self._ep = 0.0       # e_{k-1}
        self._started = 0.0  # 0.0 before the first update: e_{-1} = e_0

    # v_k and D_k, the start of both kernels
    _V = ("ep = u0 if self._started == 0.0 else self._ep\n"
          "D = self._beta * self._D + self._gamma * (u0 - ep)\n"
          "v = self.Kp * u0 + self._I + D\n")

    def _kernel(self):  # the text depends on the limits and the anti-windup mode only
        aw = "none" if self.lower is None and self.upper is None else self.antiwindup
        upd = ["dI = self._kidt * u0"]
        if aw == "clamp":
            upd += ["if (v > self._hi and dI > 0.0) or (v < self._lo and dI < 0.0):",
                    "    dI = 0.0"]
        elif aw == "backcalc":
            upd += ["u = self._lo if v < self._lo else self._hi if v > self._hi else v",
                    "dI += self._bc * (u - v)"]
        upd += ["self._I += dI", "self._D = D", "self._ep = u0", "self._started = 1.0"]
        return Kernel(outputs=self._V + "y0 = self._lo if v < self._lo else self._hi if v > "
                                        "self._hi else v",
                      update=self._V + "\n".join(upd), state=("_I", "_D", "_ep", "_started"))

    @property
    def integral(self) -> float:
        """The integral state I_k (for monitoring and tests)."""
        return self._I
