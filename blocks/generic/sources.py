"""Sources: constant, step, ramp, sine, clock."""
from __future__ import annotations

import math

from ..base import REQUIRED, Block, Param, Port, nonnegative
from ..kernel import Kernel, KernelBlock
from ._common import _T_EPS, _width_of


def constant_outputs(p, s, u, y, t):
    """``y = value``: ``y_i = p_i`` (p holds the value's elements)."""
    for i in range(len(y)):
        y[i] = p[i]


class Constant(KernelBlock, Block):
    """Constant source.  ``y(t) = value``  (scalar or vector; the output width is its length)."""

    type_name = "constant"
    kind = "source"
    out_ports = (Port("y", "*", doc="the constant"),)
    params = (Param("value", REQUIRED, doc="number or list of numbers", kind="number_or_vector"),)

    KERNEL = Kernel(outputs=constant_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.out_ports = (Port("y", _width_of(self.value), doc="the constant"),)

    def pack(self):
        """p: the elements of ``value``; no state."""
        v = self.value
        return ([v] if isinstance(v, float) else v.tolist()), ()


class _KernelSource(KernelBlock, Block):
    """A source with the one output ``y(t)`` that its kernel computes (no inputs, no state)."""

    kind = "source"
    out_ports = (Port("y", 1),)


# p of a step: t0, before, after
STEP_T0, STEP_BEFORE, STEP_AFTER = range(3)


def step_outputs(p, s, u, y, t):
    """``y = after if t >= t0 - 1e-9 else before``."""
    y[0] = p[STEP_AFTER] if t >= p[STEP_T0] - _T_EPS else p[STEP_BEFORE]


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

    KERNEL = Kernel(outputs=step_outputs)

    def pack(self):
        """p: t0, before, after (STEP_*); no state."""
        return [self.t0, self.before, self.after], ()


# p of a ramp: t0, slope, offset
RAMP_T0, RAMP_SLOPE, RAMP_OFFSET = range(3)


def ramp_outputs(p, s, u, y, t):
    """``d = t - t0``; ``y = offset + slope * d`` if ``d > 0`` else ``offset``."""
    d = t - p[RAMP_T0]
    y[0] = p[RAMP_OFFSET] + p[RAMP_SLOPE] * d if d > 0.0 else p[RAMP_OFFSET]


class Ramp(_KernelSource):
    """Ramp source.  ``y(t) = offset + slope * max(0, t - t0)``."""

    type_name = "ramp"
    params = (
        Param("t0", 0.0, "s", "start time of the ramp"),
        Param("slope", 1.0, "1/s", "rate of change after t0"),
        Param("offset", 0.0, doc="value up to t0"),
    )

    KERNEL = Kernel(outputs=ramp_outputs)

    def pack(self):
        """p: t0, slope, offset (RAMP_*); no state."""
        return [self.t0, self.slope, self.offset], ()


# p of a sine: offset, amplitude, w = 2 pi freq, phase
SINE_OFFSET, SINE_AMPLITUDE, SINE_W, SINE_PHASE = range(4)


def sine_outputs(p, s, u, y, t):
    """``y = offset + amplitude * sin(w t + phase)``, ``w = 2 pi freq``."""
    y[0] = p[SINE_OFFSET] + p[SINE_AMPLITUDE] * math.sin(p[SINE_W] * t + p[SINE_PHASE])


class Sine(_KernelSource):
    """Sine source.  ``y(t) = offset + amplitude * sin(2 pi freq t + phase)`` (freq in Hz)."""

    type_name = "sine"
    params = (
        Param("amplitude", 1.0),
        Param("freq", 1.0, "Hz", "frequency in hertz (not rad/s)", check=nonnegative),
        Param("phase", 0.0, "rad", "phase at t = 0"),
        Param("offset", 0.0),
    )

    KERNEL = Kernel(outputs=sine_outputs)

    def pack(self):
        """p: offset, amplitude, w = 2 pi freq, phase (SINE_*); no state."""
        return [self.offset, self.amplitude, 2.0 * math.pi * self.freq, self.phase], ()


def clock_outputs(p, s, u, y, t):
    """``y = t``."""
    y[0] = t


class Clock(KernelBlock, Block):
    """Clock source.  ``y(t) = t``."""

    type_name = "clock"
    kind = "source"
    out_ports = (Port("t", 1, "s", "simulation time"),)

    KERNEL = Kernel(outputs=clock_outputs)
