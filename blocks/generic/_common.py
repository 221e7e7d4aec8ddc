"""Small helpers shared by the generic blocks."""
from __future__ import annotations

import numpy as np

# A time tolerance for comparisons with a switching time: t_k = k*dt computed in floating point
# may land a few ulps before the intended instant; 1e-9 s is far below any sample period.
_T_EPS = 1e-9


def _width_of(v) -> int:
    """The port width of a parameter value: 1 for a float, else the array's size."""
    return v.size if isinstance(v, np.ndarray) else 1


def _shape(a: np.ndarray) -> str:
    return "x".join(map(str, a.shape)) if a.ndim else "scalar"
