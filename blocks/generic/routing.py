"""Routing: mux, demux, index."""
from __future__ import annotations

import numpy as np

from ..base import REQUIRED, Block, BlockError, Param, Port, at_least
from ..kernel import Kernel, KernelBlock
from ._common import _OneInOneOut


def copy_outputs(p, s, u, y, t):
    """``y_i = u_i``: the outputs' elements are the inputs' elements, in order (a mux
    concatenates its inputs, a demux splits its input: the same copy)."""
    for i in range(len(y)):
        y[i] = u[i]


class Mux(KernelBlock, Block):
    """Multiplexer.  ``y = [u_1; u_2; ...; u_n]`` (concatenation).

    With ``widths`` (list of ints) the inputs ``u1 .. un`` have those widths; without it, ``n``
    inputs take their drivers' widths. Output width = sum of the input widths (a float when 1).
    """

    type_name = "mux"
    kind = "function"
    in_ports = (Port("u1", "*"), Port("u2", "*"))
    out_ports = (Port("y", "*"),)
    params = (
        Param("widths", None, doc="input widths, e.g. [1, 1, 2]; or omit and give n",
              kind="int_list", check=at_least(1)),
        Param("n", 2, doc="number of inputs of inherited width (when widths is omitted)",
              kind="int", check=at_least(1)),
    )

    KERNEL = Kernel(outputs=copy_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.widths_ is not None:
            self.n = len(self.widths_)
            self.in_ports = tuple(Port(f"u{i + 1}", w) for i, w in enumerate(self.widths_))
        else:
            self.in_ports = tuple(Port(f"u{i + 1}", "*") for i in range(self.n))
        self._resolved = list(self.widths_) if self.widths_ is not None else None

    # ``widths`` is also a method name of Block: keep the parameter as ``widths_``.
    def __setattr__(self, key, value):
        object.__setattr__(self, "widths_" if key == "widths" else key, value)

    def widths(self, in_widths):  # type: ignore[override]
        if self.widths_ is not None:
            for i, (w, d) in enumerate(zip(in_widths, self.widths_)):
                if w is not None and w != d:
                    raise BlockError(f"input 'u{i + 1}' has width {d} but its driver gives {w}")
            return list(self.widths_), [sum(self.widths_)]
        if any(w is None for w in in_widths):
            return list(in_widths), [None]
        self._resolved = list(in_widths)
        return list(in_widths), [sum(in_widths)]

    def setup(self):
        ws = self._resolved
        if ws is None:
            ws = list(self.in_widths) if self.in_widths else None
        if ws is None:
            raise BlockError("input widths are not resolved (give 'widths' or connect all inputs)")


class Demux(KernelBlock, Block):
    """Demultiplexer.  ``y_i = u[a_i : a_i + w_i]`` with ``a_i = w_1 + ... + w_{i-1}``.

    Outputs ``y1 .. yn`` with the given ``widths`` (width-1 outputs are floats); the input
    width must equal the sum of the widths.
    """

    type_name = "demux"
    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y1", "*"), Port("y2", "*"))
    params = (Param("widths", REQUIRED, doc="output widths, e.g. [1, 1] or [2, 1]",
                    kind="int_list", check=at_least(1)),)

    KERNEL = Kernel(outputs=copy_outputs)

    def __setattr__(self, key, value):  # ``widths`` is a method of Block: see Mux
        object.__setattr__(self, "widths_" if key == "widths" else key, value)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        ws = self.widths_
        self.out_ports = tuple(Port(f"y{i + 1}", w) for i, w in enumerate(ws))
        self._total = sum(ws)

    def widths(self, in_widths):  # type: ignore[override]
        w = in_widths[0]
        if w is not None and w != self._total:
            raise BlockError(f"input has width {w} but the output widths {self.widths_} add up "
                             f"to {self._total}")
        return [self._total], list(self.widths_)


def index_outputs(p, s, u, y, t):
    """``y_i = u_(a + i)``, p: the first selected element ``a`` (non-negative)."""
    a = int(p[0])
    for i in range(len(y)):
        y[i] = u[a + i]


class Index(_OneInOneOut):
    """Element or slice of a vector.  ``select = i``: ``y = u[i]`` (a float);
    ``select = [start, stop]``: ``y = u[start:stop]`` (width stop - start; a float when 1).
    Negative indices count from the end as in Python; the selection must lie inside the input.
    """

    type_name = "index"
    params = (Param("select", REQUIRED, doc="an index i, or [start, stop] (stop exclusive)",
                    kind="any"),)

    KERNEL = Kernel(outputs=index_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        s = self.select
        bad = BlockError(f"parameter 'select' must be an integer or a list [start, stop] of two "
                         f"integers, got {s!r}", "select")

        def _isint(x):
            return (not isinstance(x, bool) and isinstance(x, (int, float, np.integer))
                    and int(x) == x)

        if _isint(s):
            self._slice = None
            self._i = int(s)
        elif isinstance(s, (list, tuple)) and len(s) == 2 and all(_isint(x) for x in s):
            self._slice = (int(s[0]), int(s[1]))
            self._i = None
        else:
            raise bad
        self._a = self._b = None

    def _resolve(self, n: int) -> tuple[int, int]:
        if self._slice is None:
            i = self._i
            if not -n <= i < n:
                raise BlockError(f"index {i} is outside an input of width {n}", "select")
            i %= n
            return i, i + 1
        a, b = self._slice
        a2 = a + n if a < 0 else a
        b2 = b + n if b < 0 else b
        if not (0 <= a2 < b2 <= n):
            raise BlockError(f"slice [{a}, {b}] is empty or outside an input of width {n}",
                       "select")
        return a2, b2

    def widths(self, in_widths):  # type: ignore[override]
        n = in_widths[0]
        if n is None:
            if self._slice is None:
                return [None], [1]
            a, b = self._slice
            return [None], [b - a] if 0 <= a < b else [None]
        a, b = self._resolve(n)
        self._a, self._b, self._n = a, b, n
        return [n], [b - a]

    def setup(self):
        if self._a is None:
            if not self.in_widths:
                raise BlockError("input width is not resolved")
            self._a, self._b = self._resolve(self.in_widths[0])

    def pack(self):
        """p: the first selected element (counted from 0, non-negative); no state."""
        return [float(self._a)], ()

