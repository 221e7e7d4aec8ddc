"""Discrete memory: unit delay, integrator, zero-order hold."""
from __future__ import annotations

from ..base import Block, BlockError, Param, Port, positive
from ..kernel import Kernel, KernelStateBlock
from ._common import _width_of


def memory_outputs(p, s, u, y, t):
    """``y = x``: the first len(y) elements of the state."""
    for i in range(len(y)):
        y[i] = s[i]


class _Memory(KernelStateBlock, Block):
    """Shared part of stateful blocks whose state has the width of ``x0`` (the first elements
    of s: x, initially x0)."""

    kind = "stateful"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        n = _width_of(self.x0)
        self._nx = n
        self.in_ports = (Port("u", n),)
        self.out_ports = (Port("y", n),)

    def widths(self, in_widths):
        w = in_widths[0]
        n = self._nx
        if w is not None and w != n:
            raise BlockError(f"input has width {w} but x0 has {n} element(s); give x0 as a list "
                             f"of {w} values to match", "x0")
        return [n], [n]

    def _x0(self) -> list[float]:
        return [self.x0] if isinstance(self.x0, float) else self.x0.tolist()

    def pack(self):
        """No p; s: x (x0)."""
        return (), self._x0()


def unit_delay_update(p, s, u, t):
    """``x_{k+1} = u_k``."""
    for i in range(len(u)):
        s[i] = u[i]


class UnitDelay(_Memory):
    """One-sample delay.  ``y_k = x_k``, ``x_{k+1} = u_k``, ``x_0 = x0``: so ``y_k = u_{k-1}``
    (``y_0 = x0``), k counting the block's own sample instants (period dt). Stateful.
    """

    type_name = "unit_delay"
    params = (Param("x0", 0.0, doc="initial output (number or list)", kind="number_or_vector"),)

    KERNEL = Kernel(outputs=memory_outputs, update=unit_delay_update)


def integrator_update(p, s, u, t):
    """``x_{k+1} = x_k + dt u_k`` (p: dt)."""
    dt = p[0]
    for i in range(len(u)):
        s[i] = s[i] + dt * u[i]


class Integrator(_Memory):
    """Continuous integrator ``dx/dt = u``, ``y = x``, integrated exactly for the zero-order-held
    input: ``x_{k+1} = x_k + dt u_k`` (exact because u is constant over [t_k, t_k + dt)),
    ``x_0 = x0``. Stateful (``y_k = x_k``).
    """

    type_name = "integrator"
    params = (Param("x0", 0.0, doc="initial state (number or list)", kind="number_or_vector"),)

    KERNEL = Kernel(outputs=memory_outputs, update=integrator_update)

    def pack(self):
        """p: dt; s: x (x0)."""
        return [self.dt], self._x0()


def zoh_update(p, s, u, t):
    """Sample ``h = u_k`` when the update counter ``c`` is 0, then ``c = c + 1``, back to 0
    at ``m`` (p: m; s: h, then c)."""
    n = len(u)
    if s[n] == 0.0:
        for i in range(n):
            s[i] = u[i]
    c = s[n] + 1.0
    if c == p[0]:
        c = 0.0
    s[n] = c


class ZOH(_Memory):
    """Zero-order hold (sample and hold), stateful so it breaks algebraic loops.

    State: the held sample ``h``; ``y = h``. Let ``m = period / dt`` (an integer; ``m = 1`` when
    ``period`` is omitted) and count the block's update calls ``k = 0, 1, 2, ...`` at
    ``t_k = t_0 + k dt``. At every update with ``k % m == 0`` the block samples ``h = u_k``;
    the other updates keep ``h``. Hence, for the outputs read at the instants t_i:

        y(t_0) = x0,   y(t_i) = u(t_{m * floor((i - 1) / m)})  for i >= 1,

    i.e. the sample taken at ``t_{jm}`` is seen from ``t_{jm+1}`` to ``t_{(j+1)m}`` inclusive:
    one sample period ``dt`` of delay (the price of being stateful) and a hold of ``m``
    samples. With ``m = 1`` this equals ``unit_delay``. Run the block at the base step and set
    ``period`` to hold a fast signal for a slower rate; or give the block itself a slower
    ``dt`` (``y_k = u_{k-1}`` at its own instants, held by the master in between).
    """

    type_name = "zoh"
    params = (
        Param("x0", 0.0, doc="output before the first sample (number or list)",
              kind="number_or_vector"),
        Param("period", None, "s", "hold period, an integer multiple of the block's dt "
                                   "(default: dt)", check=positive),
    )

    KERNEL = Kernel(outputs=memory_outputs, update=zoh_update)

    def setup(self):
        super().setup()
        if self.period is None:
            self._m = 1
        else:
            r = self.period / self.dt
            m = round(r)
            if m < 1 or abs(r - m) > 1e-9 * max(1.0, r):
                raise BlockError(f"period = {self.period} s is not an integer multiple of the "
                                 f"block's sample period dt = {self.dt} s", "period")
            self._m = int(m)

    def pack(self):
        """p: m; s: the held sample h (x0), then the update counter ``k % m`` (0)."""
        return [float(self._m)], self._x0() + [0.0]
