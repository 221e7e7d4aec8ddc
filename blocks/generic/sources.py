"""Sources: constant, step, ramp, sine, clock."""
from __future__ import annotations

import math

from ..base import REQUIRED, Block, Param, Port, nonnegative
from ..kernel import Kernel, KernelBlock
from ._common import _T_EPS, _width_of


class Constant(KernelBlock, Block):
    """Constant source.  ``y(t) = value``  (scalar or vector; the output width is its length)."""

    type_name = "constant"
    kind = "source"
    out_ports = (Port("y", "*", doc="the constant"),)
    params = (Param("value", REQUIRED, doc="number or list of numbers", kind="number_or_vector"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.out_ports = (Port("y", _width_of(self.value), doc="the constant"),)
        self._y = (self.value,)

    def outputs(self, t, *u):
        return self._y

    def _kernel(self):
        if isinstance(self.value, float):
            return Kernel(outputs="y0 = self.value")
        for e, x in enumerate(self.value.tolist()):  # the elements as numbers
            setattr(self, f"_value_{e}", x)
        return Kernel(outputs="\n".join(f"y0_{e} = self._value_{e}"
                                         for e in range(self.value.size)))


class _KernelSource(KernelBlock, Block):
    """A source with the one output ``y(t)`` that its kernel computes (no inputs, no state)."""

    kind = "source"
    out_ports = (Port("y", 1),)


class Step(_KernelSource):
    """Step source.  ``y(t) = before`` for ``t < t0``, ``after`` for ``t >= t0``.

    The comparison uses a 1e-9 s tolerance (``t >= t0 - 1e-9``) so that a sample instant computed
    as ``k*dt`` in floating point that should coincide with ``t0`` switches.
    """

    type_name = "step"
    params = (
        Param("t0", 0.0, "s", "switching time"),
        Param("before", 0.0, doc="value before t0"),
        Param("after", 1.0, doc="value from t0 on"),
    )

    def _kernel(self):
        return Kernel(outputs=f"y0 = self.after if t >= self.t0 - {_T_EPS!r} else self.before")


class Ramp(_KernelSource):
    """Ramp source.  ``y(t) = offset + slope * max(0, t - t0)``."""

    type_name = "ramp"
    params = (
        Param("t0", 0.0, "s", "start time of the ramp"),
        Param("slope", 1.0, "1/s", "rate of change after t0"),
        Param("offset", 0.0, doc="value up to t0"),
    )

    _KERNEL = Kernel(outputs="d = t - self.t0\n"
                            "y0 = self.offset + self.slope * d if d > 0.0 else self.offset")


class Sine(_KernelSource):
    """Sine source.  ``y(t) = offset + amplitude * sin(2 pi freq t + phase)`` (freq in Hz)."""

    type_name = "sine"
    params = (
        Param("amplitude", 1.0),
        Param("freq", 1.0, "Hz", "frequency in hertz (not rad/s)", check=nonnegative),
        Param("phase", 0.0, "rad", "phase at t = 0"),
        Param("offset", 0.0),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self._w = 2.0 * math.pi * self.freq

    _KERNEL = Kernel(outputs="y0 = self.offset + self.amplitude * math.sin(self._w * t + "
                             "self.phase)")


class Clock(KernelBlock, Block):
    """Clock source.  ``y(t) = t``."""

    type_name = "clock"
    kind = "source"
    out_ports = (Port("t", 1, "s", "simulation time"),)

    _KERNEL = Kernel(outputs="y0 = t")

    def outputs(self, t, *u):
        return (float(t),)
