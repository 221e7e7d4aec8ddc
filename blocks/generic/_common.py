"""Parameter helpers shared by the generic blocks."""
from __future__ import annotations

import numpy as np

from ..base import Block, BlockError

# A time tolerance for comparisons with a switching time: t_k = k*dt computed in floating point
# may land a few ulps before the intended instant; 1e-9 s is far below any sample period.
_T_EPS = 1e-9


def _err(block: Block, msg: str, param: str | None = None) -> BlockError:
    return BlockError(f"{block.type_name} '{block.name}': {msg}", param)


def _scalar_or_vector(block: Block, name: str, v) -> float | np.ndarray:
    """A number (-> float) or a flat list of numbers (-> read-only 1-D array of length >= 1)."""
    if isinstance(v, bool):
        raise _err(block, f"parameter '{name}' must be a number or a list of numbers, got {v!r}",
                   name)
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise _err(block, f"parameter '{name}' must be a number or a list of numbers, got {v!r}",
                   name) from None
    if a.ndim > 1:
        raise _err(block, f"parameter '{name}' must be a number or a flat list, got an array of "
                          f"shape {'x'.join(map(str, a.shape))}", name)
    if a.size == 0:
        raise _err(block, f"parameter '{name}' must not be empty", name)
    if not np.all(np.isfinite(a)):
        raise _err(block, f"parameter '{name}' must be finite, got {v!r}", name)
    if a.ndim == 0:
        return float(a)
    a.setflags(write=False)
    return a


def _width_of(v) -> int:
    return v.size if isinstance(v, np.ndarray) else 1


def _int_list(block: Block, name: str, v, minimum: int = 1) -> list[int]:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
        raise _err(block, f"parameter '{name}' must be a list of integers, got {v!r}", name)
    outl = []
    for w in v:
        if isinstance(w, bool) or not isinstance(w, (int, float, np.integer)) or int(w) != w:
            raise _err(block, f"parameter '{name}' must be a list of integers, got {v!r}", name)
        if int(w) < minimum:
            raise _err(block, f"parameter '{name}' entries must be >= {minimum}, got {v!r}", name)
        outl.append(int(w))
    if not outl:
        raise _err(block, f"parameter '{name}' must not be empty", name)
    return outl


def _shape(a: np.ndarray) -> str:
    return "x".join(map(str, a.shape)) if a.ndim else "scalar"


def _as_float_array(block: Block, name: str, v) -> np.ndarray:
    if isinstance(v, bool):
        raise _err(block, f"parameter '{name}' must be a number or a list of rows, got {v!r}", name)
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise _err(block, f"parameter '{name}' must be a number or a list of rows of numbers "
                          f"(rows of equal length), got {v!r}", name) from None
    if a.ndim > 2:
        raise _err(block, f"parameter '{name}' must be at most 2-D, got shape {_shape(a)}", name)
    if not np.all(np.isfinite(a)):
        raise _err(block, f"parameter '{name}' must be finite", name)
    return a
