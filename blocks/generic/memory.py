"""Discrete memory: unit delay, integrator, zero-order hold."""
from __future__ import annotations

import numpy as np

from ..base import Block, BlockError, Param, Port, positive
from ._common import _width_of


class _Memory(Block):
    """Shared part of stateful blocks whose state has the width of ``x0``."""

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

    def setup(self):
        self._x = self.x0 if isinstance(self.x0, float) else np.array(self.x0, dtype=float)

    def outputs(self, t, *u):
        return (self._x,)


class UnitDelay(_Memory):
    """One-sample delay.  ``y_k = x_k``, ``x_{k+1} = u_k``, ``x_0 = x0``: so ``y_k = u_{k-1}``
    (``y_0 = x0``), k counting the block's own sample instants (period dt). Stateful.
    """

    type_name = "unit_delay"
    params = (Param("x0", 0.0, doc="initial output (number or list)", kind="number_or_vector"),)

    def update(self, t, u):
        self._x = u if isinstance(u, float) else np.array(u, dtype=float)


class Integrator(_Memory):
    """Continuous integrator ``dx/dt = u``, ``y = x``, integrated exactly for the zero-order-held
    input: ``x_{k+1} = x_k + dt u_k`` (exact because u is constant over [t_k, t_k + dt)),
    ``x_0 = x0``. Stateful (``y_k = x_k``).
    """

    type_name = "integrator"
    params = (Param("x0", 0.0, doc="initial state (number or list)", kind="number_or_vector"),)

    def update(self, t, u):
        self._x = self._x + self.dt * u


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
        self._k = 0

    def update(self, t, u):
        if self._k == 0:
            self._x = u if isinstance(u, float) else np.array(u, dtype=float)
        self._k += 1
        if self._k == self._m:
            self._k = 0
