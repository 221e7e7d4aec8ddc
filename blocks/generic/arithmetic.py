"""Arithmetic: gain, sum, product, saturation."""
from __future__ import annotations

import math

import numpy as np

from ..base import REQUIRED, Block, BlockError, Param, Port
from ..kernel import Kernel, KernelBlock
from ._common import _OneInOneOut


def _same_width_rule(block: Block, in_widths, what: str):
    """All inputs the same width (no scalar broadcasting); the output takes that width."""
    ref = None
    ref_name = None
    for port, w in zip(block.in_ports, in_widths):
        if w is None:
            continue
        if ref is None:
            ref, ref_name = w, port.name
        elif w != ref:
            raise BlockError(f"input '{port.name}' has width {w} but '{ref_name}' has width "
                              f"{ref}; {what} needs equal widths (scalars are not broadcast: "
                              f"use a gain, mux or constant of the right width)")
    return [ref if w is None else w for w in in_widths], [ref]


class Gain(_OneInOneOut):
    """Gain.  ``y = K u``.

    ``K`` a number: ``y = K u`` element-wise, output width = input width.
    ``K`` a flat list of length n: element-wise ``y_i = K_i u_i`` (input and output width n).
    ``K`` a list of rows (m x n matrix): ``y = K u``, input width n (a scalar input when n = 1),
    output width m (a scalar output when m = 1).
    """

    type_name = "gain"
    params = (Param("K", REQUIRED, doc="number, flat list (element-wise) or list of rows (matrix)",
                    kind="array"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        K = self.K  # a read-only 0-, 1- or 2-D array (Param kind "array")
        self._mode = ("scalar", "vector", "matrix")[K.ndim]
        if K.ndim == 0:
            self.K = float(K)
        if K.ndim == 2:
            m, n = K.shape
            self._m, self._n = m, n
            self._Kcol = np.ascontiguousarray(K[:, 0]) if n == 1 else None
            self._Krow = np.ascontiguousarray(K[0, :]) if m == 1 else None
            self._k11 = float(K[0, 0]) if m == n == 1 else None

    def widths(self, in_widths):
        w = in_widths[0]
        if self._mode == "scalar":
            return [w], [w]
        if self._mode == "vector":
            n = self.K.size
            if w is not None and w != n:
                raise BlockError(f"input has width {w} but the element-wise gain K has {n} "
                                 f"entries", "K")
            return [n], [n]
        m, n = self._m, self._n
        if w is not None and w != n:
            raise BlockError(f"input has width {w} but K is {m}x{n} (needs an input of width "
                             f"{n})", "K")
        return [n], [m]

    def _kernel(self):
        if self.out_widths != [1] or self.in_widths != [1]:
            return None
        if self._mode == "matrix":
            return Kernel(outputs="y0 = self._k11 * u0")
        return Kernel(outputs="y0 = self.K * u0") if self._mode == "scalar" else None

    def outputs(self, t, u):
        mode = self._mode
        if mode != "matrix":
            return (self.K * u,)
        if self._k11 is not None:
            return (self._k11 * u,)
        if self._n == 1:
            return (self._Kcol * u,)
        if self._m == 1:
            return (float(self._Krow @ u),)
        return (self.K @ u,)


def _parse_signs(block: Block, v) -> tuple[float, ...]:
    if isinstance(v, str):
        items = list(v)
    elif isinstance(v, (list, tuple)):
        items = list(v)
    else:
        raise BlockError(f"parameter 'signs' must be a string like '+-' or a list of '+'/'-' "
                          f"(or +1/-1), got {v!r}", "signs")
    out_s = []
    for s in items:
        if s == "+" or (not isinstance(s, (bool, str)) and s == 1):
            out_s.append(1.0)
        elif s == "-" or (not isinstance(s, (bool, str)) and s == -1):
            out_s.append(-1.0)
        else:
            raise BlockError(f"parameter 'signs' entries must be '+' or '-' (or +1/-1), got "
                              f"{s!r} in {v!r}", "signs")
    if not out_s:
        raise BlockError("parameter 'signs' must name at least one input", "signs")
    return tuple(out_s)


class Sum(KernelBlock, Block):
    """Signed sum.  ``y = s_1 u_1 + s_2 u_2 + ... + s_n u_n`` with ``s_i`` = +1/-1 from ``signs``.

    The instance has inputs ``u1 .. un`` (n = number of signs). All inputs must have the same
    width; a scalar is NOT broadcast to a vector (a mismatch raises BlockError).
    """

    type_name = "sum"
    kind = "function"
    in_ports = (Port("u1", "*"), Port("u2", "*"))
    out_ports = (Port("y", "*"),)
    params = (Param("signs", "++", doc="string like '+-' or list of '+'/'-' (or +1/-1)",
                    kind="any"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        s = _parse_signs(self, self.signs)
        self.signs = "".join("+" if x > 0 else "-" for x in s)
        self.in_ports = tuple(Port(f"u{i + 1}", "*") for i in range(len(s)))
        key = self.signs
        if key == "+":
            f = lambda a: a  # noqa: E731
        elif key == "-":
            f = lambda a: -a  # noqa: E731
        elif key == "++":
            f = lambda a, b: a + b  # noqa: E731
        elif key == "+-":
            f = lambda a, b: a - b  # noqa: E731
        elif key == "-+":
            f = lambda a, b: b - a  # noqa: E731
        elif key == "--":
            f = lambda a, b: -a - b  # noqa: E731
        elif key == "+++":
            f = lambda a, b, c: a + b + c  # noqa: E731
        else:
            def f(*u, _s=s):
                y = u[0] if _s[0] > 0 else -u[0]
                for si, ui in zip(_s[1:], u[1:]):
                    y = y + ui if si > 0 else y - ui
                return y
        self._f = f

    def widths(self, in_widths):
        return _same_width_rule(self, in_widths, "sum")

    def _kernel(self):
        w = self.out_widths[0] if self.out_widths else 1
        if w != 1:  # element by element: the operations of numpy's element-wise self._f
            lines = []
            for e in range(w):
                y = f"u0_{e}" if self.signs[0] == "+" else f"-u0_{e}"
                for i, c in enumerate(self.signs[1:]):
                    y = f"{y} {c} u{i + 1}_{e}"
                lines.append(f"y0_{e} = {y}")
            return Kernel(outputs="\n".join(lines))
        # the same operations, in the same order, as self._f
        special = {"+": "u0", "-": "-u0", "++": "u0 + u1", "+-": "u0 - u1", "-+": "u1 - u0",
                   "--": "-u0 - u1", "+++": "u0 + u1 + u2"}
        if self.signs in special:
            return Kernel(outputs=f"y0 = {special[self.signs]}")
        lines = ["y0 = u0" if self.signs[0] == "+" else "y0 = -u0"]
        lines += [f"y0 = y0 {c} u{i + 1}" for i, c in enumerate(self.signs[1:])]
        return Kernel(outputs="\n".join(lines))

    def outputs(self, t, *u):
        return (self._f(*u),)


class Product(Block):
    """Element-wise product/quotient.  ``y = u_1^{e_1} * u_2^{e_2} * ... `` with ``e_i = +1`` for
    ``'*'`` and ``-1`` for ``'/'`` in ``ops`` (so ``'*/'`` gives ``u1 / u2`` and ``'/*'`` gives
    ``u2 / u1``). Inputs ``u1 .. un``, equal widths (no broadcasting). A scalar division by
    zero raises BlockError; vector division follows IEEE (inf/nan).
    """

    type_name = "product"
    kind = "function"
    in_ports = (Port("u1", "*"), Port("u2", "*"))
    out_ports = (Port("y", "*"),)
    params = (Param("ops", "**", doc="one '*' or '/' per input, e.g. '**' or '*/'", kind="str",
                    check=lambda v: None if v and set(v) <= {"*", "/"} else
                    f"must be a string of '*' and '/', one per input, got {v!r}"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.in_ports = tuple(Port(f"u{i + 1}", "*") for i in range(len(self.ops)))
        self._div = tuple(c == "/" for c in self.ops)

    def widths(self, in_widths):
        return _same_width_rule(self, in_widths, "product")

    def outputs(self, t, *u):
        ops = self.ops
        try:
            if ops == "**":
                return (u[0] * u[1],)
            if ops == "*/":
                return (u[0] / u[1],)
            y = 1.0 / u[0] if self._div[0] else u[0]
            for d, ui in zip(self._div[1:], u[1:]):
                y = y / ui if d else y * ui
            return (y,)
        except ZeroDivisionError:
            raise BlockError(f"division by zero at t = {t!r}") from None


class Saturation(_OneInOneOut):
    """Saturation.  ``y = min(max(u, lower), upper)`` element-wise; a missing bound is absent."""

    type_name = "saturation"
    params = (
        Param("lower", None, doc="lower bound (omit for none)"),
        Param("upper", None, doc="upper bound (omit for none)"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise BlockError(f"lower = {self.lower} is greater than upper = {self.upper}",
                       "lower")
        self._lo = -math.inf if self.lower is None else self.lower
        self._hi = math.inf if self.upper is None else self.upper

    _KERNEL = Kernel(outputs="y0 = self._lo if u0 < self._lo else self._hi if u0 > self._hi "
                             "else u0")

    def _kernel(self):
        return self._KERNEL if self.out_widths == [1] else None

    def outputs(self, t, u):
        if isinstance(u, np.ndarray):
            return (np.clip(u, self._lo, self._hi),)
        lo, hi = self._lo, self._hi
        return (lo if u < lo else hi if u > hi else u,)
