"""Small helpers shared by the generic blocks."""
from __future__ import annotations

import numpy as np

from ..base import Block, Port
from ..kernel import KernelBlock

# A time tolerance for comparisons with a switching time: t_k = k*dt computed in floating point
# may land a few ulps before the intended instant; 1e-9 s is far below any sample period.
_T_EPS = 1e-9


def _width_of(v) -> int:
    """The port width of a parameter value: 1 for a float, else the array's size."""
    return v.size if isinstance(v, np.ndarray) else 1


def _shape(a: np.ndarray) -> str:
    return "x".join(map(str, a.shape)) if a.ndim else "scalar"


class _OneInOneOut(KernelBlock, Block):
    """A function block of one input ``u`` and one output ``y``, both of any width (each
    subclass resolves the widths)."""

    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)
