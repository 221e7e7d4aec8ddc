"""Arithmetic: gain, sum, product, saturation."""
from __future__ import annotations

import math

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


# p of a gain: the form (0 number, 1 element-wise, 2 matrix), m, n, then K's elements
# (row-major for a matrix)
GAIN_FORM, GAIN_M, GAIN_N, GAIN_K = range(4)


def gain_outputs(p, s, u, y, t):
    """``y = K u``: a number ``y_i = K u_i``; element-wise ``y_i = K_i u_i``; an m x n matrix
    ``y_i = K_i0 u_0 + K_i1 u_1 + ... + K_i(n-1) u_(n-1)`` (summed in that order)."""
    form = p[GAIN_FORM]
    if form == 0.0:
        k = p[GAIN_K]
        for i in range(len(y)):
            y[i] = k * u[i]
    elif form == 1.0:
        for i in range(len(y)):
            y[i] = p[GAIN_K + i] * u[i]
    else:
        m = int(p[GAIN_M])
        n = int(p[GAIN_N])
        for i in range(m):
            r = GAIN_K + i * n
            acc = p[r] * u[0]
            for j in range(1, n):
                acc = acc + p[r + j] * u[j]
            y[i] = acc


class Gain(_OneInOneOut):
    """Gain.  ``y = K u``.

    ``K`` a number: ``y = K u`` element-wise, output width = input width.
    ``K`` a flat list of length n: element-wise ``y_i = K_i u_i`` (input and output width n).
    ``K`` a list of rows (m x n matrix): ``y = K u``, input width n (a scalar input when n = 1),
    output width m (a scalar output when m = 1); each ``y_i`` is summed left to right.
    """

    type_name = "gain"
    params = (Param("K", REQUIRED, doc="number, flat list (element-wise) or list of rows (matrix)",
                    kind="array"),)

    KERNEL = Kernel(outputs=gain_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        K = self.K  # a read-only 0-, 1- or 2-D array (Param kind "array")
        self._mode = ("scalar", "vector", "matrix")[K.ndim]
        if K.ndim == 0:
            self.K = float(K)
        if K.ndim == 2:
            self._m, self._n = K.shape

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

    def pack(self):
        """p: the form (0 a number, 1 element-wise, 2 a matrix), m, n, K's elements (row-major;
        m = n = 1 for a number, m = n = its length element-wise); no state."""
        if self._mode == "scalar":
            return [0.0, 1.0, 1.0, self.K], ()
        K = self.K
        if self._mode == "vector":
            return [1.0, float(K.size), float(K.size)] + K.tolist(), ()
        return [2.0, float(self._m), float(self._n)] + K.reshape(-1).tolist(), ()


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


def sum_outputs(p, s, u, y, t):
    """``y = s_1 u_1 + s_2 u_2 + ... + s_n u_n`` element by element, left to right: ``y = u_1``
    (``-u_1``), then ``y = y + u_i`` (``y - u_i``). p: the n signs as +1.0/-1.0; the inputs of
    width w = len(y) lie side by side in u."""
    w = len(y)
    n = len(p)
    for e in range(w):
        acc = u[e] if p[0] > 0.0 else -u[e]
        for i in range(1, n):
            if p[i] > 0.0:
                acc = acc + u[i * w + e]
            else:
                acc = acc - u[i * w + e]
        y[e] = acc


class Sum(KernelBlock, Block):
    """Signed sum.  ``y = s_1 u_1 + s_2 u_2 + ... + s_n u_n`` with ``s_i`` = +1/-1 from ``signs``.

    The instance has inputs ``u1 .. un`` (n = number of signs). All inputs must have the same
    width; a scalar is NOT broadcast to a vector (a mismatch raises BlockError). Element by
    element, left to right: ``y = s_1 u_1``, then ``y = y + u_i`` or ``y = y - u_i``.
    """

    type_name = "sum"
    kind = "function"
    in_ports = (Port("u1", "*"), Port("u2", "*"))
    out_ports = (Port("y", "*"),)
    params = (Param("signs", "++", doc="string like '+-' or list of '+'/'-' (or +1/-1)",
                    kind="any"),)

    KERNEL = Kernel(outputs=sum_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        s = _parse_signs(self, self.signs)
        self.signs = "".join("+" if x > 0 else "-" for x in s)
        self.in_ports = tuple(Port(f"u{i + 1}", "*") for i in range(len(s)))

    def widths(self, in_widths):
        return _same_width_rule(self, in_widths, "sum")

    def pack(self):
        """p: the signs as +1.0/-1.0, one per input; no state."""
        return [1.0 if c == "+" else -1.0 for c in self.signs], ()


def product_outputs(p, s, u, y, t):
    """``y = u_1^{e_1} * u_2^{e_2} * ...`` element by element, left to right: ``y = u_1``
    (``1.0 / u_1`` when e_1 = -1), then ``y = y * u_i`` (``y / u_i``). p: 1.0 for each '/',
    0.0 for each '*'; the inputs of width w = len(y) lie side by side in u. Division by zero
    is IEEE (inf, or nan for 0/0)."""
    w = len(y)
    n = len(p)
    for e in range(w):
        acc = 1.0 / u[e] if p[0] != 0.0 else u[e]
        for i in range(1, n):
            if p[i] != 0.0:
                acc = acc / u[i * w + e]
            else:
                acc = acc * u[i * w + e]
        y[e] = acc


class Product(KernelBlock, Block):
    """Element-wise product/quotient.  ``y = u_1^{e_1} * u_2^{e_2} * ... `` with ``e_i = +1`` for
    ``'*'`` and ``-1`` for ``'/'`` in ``ops`` (so ``'*/'`` gives ``u1 / u2`` and ``'/*'`` gives
    ``u2 / u1``). Inputs ``u1 .. un``, equal widths (no broadcasting). Division by zero gives
    IEEE inf (nan for 0/0), which fails the run at that sample naming the output.

    Element by element, left to right: ``y = u_1`` (``1 / u_1`` for a leading '/'), then
    ``y = y * u_i`` or ``y = y / u_i``.
    """

    type_name = "product"
    kind = "function"
    in_ports = (Port("u1", "*"), Port("u2", "*"))
    out_ports = (Port("y", "*"),)
    params = (Param("ops", "**", doc="one '*' or '/' per input, e.g. '**' or '*/'", kind="str",
                    check=lambda v: None if v and set(v) <= {"*", "/"} else
                    f"must be a string of '*' and '/', one per input, got {v!r}"),)

    KERNEL = Kernel(outputs=product_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.in_ports = tuple(Port(f"u{i + 1}", "*") for i in range(len(self.ops)))

    def widths(self, in_widths):
        return _same_width_rule(self, in_widths, "product")

    def pack(self):
        """p: 1.0 for each '/', 0.0 for each '*', one per input; no state."""
        return [1.0 if c == "/" else 0.0 for c in self.ops], ()


# p of a saturation: lower, upper (-inf, inf where absent)
SAT_LO, SAT_HI = range(2)


def saturation_outputs(p, s, u, y, t):
    """``y_i = lower if u_i < lower else upper if u_i > upper else u_i`` (numpy's ``clip``
    element for element, NaN passing through)."""
    lo = p[SAT_LO]
    hi = p[SAT_HI]
    for i in range(len(y)):
        x = u[i]
        y[i] = lo if x < lo else hi if x > hi else x


class Saturation(_OneInOneOut):
    """Saturation.  ``y = min(max(u, lower), upper)`` element-wise; a missing bound is absent.

    Each element: ``lower if u < lower else upper if u > upper else u``."""

    type_name = "saturation"
    params = (
        Param("lower", None, doc="lower bound (omit for none)"),
        Param("upper", None, doc="upper bound (omit for none)"),
    )

    KERNEL = Kernel(outputs=saturation_outputs)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise BlockError(f"lower = {self.lower} is greater than upper = {self.upper}",
                       "lower")

    def pack(self):
        """p: lower, upper (-inf, inf for a missing bound); no state."""
        return [-math.inf if self.lower is None else self.lower,
                math.inf if self.upper is None else self.upper], ()
