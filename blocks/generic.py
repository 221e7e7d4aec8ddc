"""Generic block library: sources, arithmetic, routing, linear systems, discrete memory, sinks.

None of these blocks comes from the thesis; they are the plumbing the thesis diagrams are built
from (the thesis' equations live in ``blocks.leg``). Each docstring states the block's equations.

Timing contract (what every block here assumes of the fixed-step master)
-----------------------------------------------------------------------
A block with sample period ``dt`` is evaluated at its sample instants ``t_k = t_0 + k dt``:
first ``outputs(t_k, u_k)`` (possibly several times, e.g. while the master resolves the
evaluation order — ``outputs`` never changes state), then exactly once ``update(t_k, u_k)``,
which advances the state from ``t_k`` to ``t_{k+1}`` with the inputs held constant over the
period (zero-order hold). ``x_k`` below is the state seen by ``outputs`` at ``t_k``. A block
whose ``dt`` is a multiple of the master's base step is only called at its own instants; the
master holds its outputs in between.

Port values: width-1 ports carry Python floats, wider ports 1-D float numpy arrays. Blocks never
modify an array they received or returned; stateful blocks copy vectors they store, so a value
handed downstream is never changed afterwards.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.signal

from .base import REQUIRED, Block, BlockError, Param, Port, nonnegative

# A time tolerance for comparisons with a switching time: t_k = k*dt computed in floating point
# may land a few ulps before the intended instant; 1e-9 s is far below any sample period.
_T_EPS = 1e-9


# -- parameter helpers ---------------------------------------------------------------------------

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


# -- sources ---------------------------------------------------------------------------------------

class Constant(Block):
    """Constant source.  ``y(t) = value``  (scalar or vector; the output width is its length)."""

    type_name = "constant"
    kind = "source"
    out_ports = (Port("y", "*", doc="the constant"),)
    params = (Param("value", REQUIRED, doc="number or list of numbers", kind="any"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.value = _scalar_or_vector(self, "value", self.value)
        self.out_ports = (Port("y", _width_of(self.value), doc="the constant"),)
        self._y = (self.value,)

    def outputs(self, t, *u):
        return self._y


class Step(Block):
    """Step source.  ``y(t) = before`` for ``t < t0``, ``after`` for ``t >= t0``.

    The comparison uses a 1e-9 s tolerance (``t >= t0 - 1e-9``) so that a sample instant computed
    as ``k*dt`` in floating point that should coincide with ``t0`` switches.
    """

    type_name = "step"
    kind = "source"
    out_ports = (Port("y", 1),)
    params = (
        Param("t0", 0.0, "s", "switching time"),
        Param("before", 0.0, doc="value before t0"),
        Param("after", 1.0, doc="value from t0 on"),
    )

    def outputs(self, t, *u):
        return (self.after if t >= self.t0 - _T_EPS else self.before,)


class Ramp(Block):
    """Ramp source.  ``y(t) = offset + slope * max(0, t - t0)``."""

    type_name = "ramp"
    kind = "source"
    out_ports = (Port("y", 1),)
    params = (
        Param("t0", 0.0, "s", "start time of the ramp"),
        Param("slope", 1.0, "1/s", "rate of change after t0"),
        Param("offset", 0.0, doc="value up to t0"),
    )

    def outputs(self, t, *u):
        d = t - self.t0
        return (self.offset + self.slope * d if d > 0.0 else self.offset,)


class Sine(Block):
    """Sine source.  ``y(t) = offset + amplitude * sin(2 pi freq t + phase)`` (freq in Hz)."""

    type_name = "sine"
    kind = "source"
    out_ports = (Port("y", 1),)
    params = (
        Param("amplitude", 1.0),
        Param("freq", 1.0, "Hz", "frequency in hertz (not rad/s)", check=nonnegative),
        Param("phase", 0.0, "rad", "phase at t = 0"),
        Param("offset", 0.0),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self._w = 2.0 * math.pi * self.freq

    def outputs(self, t, *u):
        return (self.offset + self.amplitude * math.sin(self._w * t + self.phase),)


class Clock(Block):
    """Clock source.  ``y(t) = t``."""

    type_name = "clock"
    kind = "source"
    out_ports = (Port("t", 1, "s", "simulation time"),)

    def outputs(self, t, *u):
        return (float(t),)


# -- arithmetic ------------------------------------------------------------------------------------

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
            raise _err(block, f"input '{port.name}' has width {w} but '{ref_name}' has width "
                              f"{ref}; {what} needs equal widths (scalars are not broadcast: "
                              f"use a gain, mux or constant of the right width)")
    return [ref if w is None else w for w in in_widths], [ref]


class Gain(Block):
    """Gain.  ``y = K u``.

    ``K`` a number: ``y = K u`` element-wise, output width = input width.
    ``K`` a flat list of length n: element-wise ``y_i = K_i u_i`` (input and output width n).
    ``K`` a list of rows (m x n matrix): ``y = K u``, input width n (a scalar input when n = 1),
    output width m (a scalar output when m = 1).
    """

    type_name = "gain"
    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)
    params = (Param("K", REQUIRED, doc="number, flat list (element-wise) or list of rows (matrix)",
                    kind="any"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        K = _as_float_array(self, "K", self.K)
        if K.size == 0:
            raise _err(self, "parameter 'K' must not be empty", "K")
        self._mode = ("scalar", "vector", "matrix")[K.ndim]
        if K.ndim == 0:
            self.K = float(K)
        else:
            K.setflags(write=False)
            self.K = K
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
                raise _err(self, f"input has width {w} but the element-wise gain K has {n} "
                                 f"entries", "K")
            return [n], [n]
        m, n = self._m, self._n
        if w is not None and w != n:
            raise _err(self, f"input has width {w} but K is {m}x{n} (needs an input of width "
                             f"{n})", "K")
        return [n], [m]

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
        raise _err(block, f"parameter 'signs' must be a string like '+-' or a list of '+'/'-' "
                          f"(or +1/-1), got {v!r}", "signs")
    out_s = []
    for s in items:
        if s == "+" or (not isinstance(s, (bool, str)) and s == 1):
            out_s.append(1.0)
        elif s == "-" or (not isinstance(s, (bool, str)) and s == -1):
            out_s.append(-1.0)
        else:
            raise _err(block, f"parameter 'signs' entries must be '+' or '-' (or +1/-1), got "
                              f"{s!r} in {v!r}", "signs")
    if not out_s:
        raise _err(block, "parameter 'signs' must name at least one input", "signs")
    return tuple(out_s)


class Sum(Block):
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
    params = (Param("ops", "**", doc="one '*' or '/' per input, e.g. '**' or '*/'", kind="str"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if not self.ops or any(c not in "*/" for c in self.ops):
            raise _err(self, f"parameter 'ops' must be a string of '*' and '/', one per input, "
                             f"got {self.ops!r}", "ops")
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
            raise _err(self, f"division by zero at t = {t!r}") from None


class Saturation(Block):
    """Saturation.  ``y = min(max(u, lower), upper)`` element-wise; a missing bound is absent."""

    type_name = "saturation"
    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)
    params = (
        Param("lower", None, doc="lower bound (omit for none)"),
        Param("upper", None, doc="upper bound (omit for none)"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise _err(self, f"lower = {self.lower} is greater than upper = {self.upper}",
                       "lower")
        self._lo = -math.inf if self.lower is None else self.lower
        self._hi = math.inf if self.upper is None else self.upper

    def outputs(self, t, u):
        if isinstance(u, np.ndarray):
            return (np.clip(u, self._lo, self._hi),)
        lo, hi = self._lo, self._hi
        return (lo if u < lo else hi if u > hi else u,)


# -- routing ---------------------------------------------------------------------------------------

class Mux(Block):
    """Multiplexer.  ``y = [u_1; u_2; ...; u_n]`` (concatenation).

    With ``widths`` (list of ints) the inputs ``u1 .. un`` have those widths; without it, ``n``
    inputs take their drivers' widths. Output width = sum of the input widths (a float when 1).
    """

    type_name = "mux"
    kind = "function"
    in_ports = (Port("u1", "*"), Port("u2", "*"))
    out_ports = (Port("y", "*"),)
    params = (
        Param("widths", None, doc="input widths, e.g. [1, 1, 2]; or omit and give n", kind="any"),
        Param("n", 2, doc="number of inputs of inherited width (when widths is omitted)",
              kind="int", check=lambda v: None if v >= 1 else "must be >= 1"),
    )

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
        if key == "widths" and not callable(value):
            key = "widths_"
            if value is not None:
                value = _int_list(self, "widths", value)
        object.__setattr__(self, key, value)

    def widths(self, in_widths):  # type: ignore[override]
        if self.widths_ is not None:
            for i, (w, d) in enumerate(zip(in_widths, self.widths_)):
                if w is not None and w != d:
                    raise _err(self, f"input 'u{i + 1}' has width {d} but its driver gives {w}")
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
            raise _err(self, "input widths are not resolved (give 'widths' or connect all inputs)")
        self._ws = ws
        self._total = sum(ws)
        self._all_scalar = all(w == 1 for w in ws)
        sl, a = [], 0
        for w in ws:
            sl.append((a, a + w))
            a += w
        self._slices = sl

    def outputs(self, t, *u):
        if self._total == 1:
            return (u[0],)
        if self._all_scalar:
            return (np.array(u, dtype=float),)
        y = np.empty(self._total)
        for (a, b), ui in zip(self._slices, u):
            y[a:b] = ui
        return (y,)


class Demux(Block):
    """Demultiplexer.  ``y_i = u[a_i : a_i + w_i]`` with ``a_i = w_1 + ... + w_{i-1}``.

    Outputs ``y1 .. yn`` with the given ``widths`` (width-1 outputs are floats); the input
    width must equal the sum of the widths.
    """

    type_name = "demux"
    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y1", "*"), Port("y2", "*"))
    params = (Param("widths", REQUIRED, doc="output widths, e.g. [1, 1] or [2, 1]", kind="any"),)

    def __setattr__(self, key, value):
        if key == "widths" and not callable(value):
            key = "widths_"
            value = _int_list(self, "widths", value)
        object.__setattr__(self, key, value)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        ws = self.widths_
        self.out_ports = tuple(Port(f"y{i + 1}", w) for i, w in enumerate(ws))
        self._total = sum(ws)
        sl, a = [], 0
        for w in ws:
            sl.append((a, a + w, w == 1))
            a += w
        self._slices = tuple(sl)
        self._all_scalar = all(w == 1 for w in ws)

    def widths(self, in_widths):  # type: ignore[override]
        w = in_widths[0]
        if w is not None and w != self._total:
            raise _err(self, f"input has width {w} but the output widths {self.widths_} add up "
                             f"to {self._total}")
        return [self._total], list(self.widths_)

    def outputs(self, t, u):
        if self._total == 1:
            return (u,)
        if self._all_scalar:
            return tuple(u.tolist())
        return tuple(float(u[a]) if one else u[a:b].copy() for a, b, one in self._slices)


class Index(Block):
    """Element or slice of a vector.  ``select = i``: ``y = u[i]`` (a float);
    ``select = [start, stop]``: ``y = u[start:stop]`` (width stop - start; a float when 1).
    Negative indices count from the end as in Python; the selection must lie inside the input.
    """

    type_name = "index"
    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)
    params = (Param("select", REQUIRED, doc="an index i, or [start, stop] (stop exclusive)",
                    kind="any"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        s = self.select
        bad = _err(self, f"parameter 'select' must be an integer or a list [start, stop] of two "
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
                raise _err(self, f"index {i} is outside an input of width {n}", "select")
            i %= n
            return i, i + 1
        a, b = self._slice
        a2 = a + n if a < 0 else a
        b2 = b + n if b < 0 else b
        if not (0 <= a2 < b2 <= n):
            raise _err(self, f"slice [{a}, {b}] is empty or outside an input of width {n}",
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
                raise _err(self, "input width is not resolved")
            self._a, self._b = self._resolve(self.in_widths[0])
        self._one = (self._b - self._a) == 1

    def outputs(self, t, u):
        if not isinstance(u, np.ndarray):
            return (u,)  # width-1 input, select 0 / -1 / [0, 1]
        if self._one:
            return (float(u[self._a]),)
        return (u[self._a:self._b].copy(),)


# -- discrete memory -------------------------------------------------------------------------------

class _Memory(Block):
    """Shared part of stateful blocks whose state has the width of ``x0``."""

    kind = "stateful"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.x0 = _scalar_or_vector(self, "x0", self.x0)
        n = _width_of(self.x0)
        self._nx = n
        self.in_ports = (Port("u", n),)
        self.out_ports = (Port("y", n),)

    def widths(self, in_widths):
        w = in_widths[0]
        n = self._nx
        if w is not None and w != n:
            raise _err(self, f"input has width {w} but x0 has {n} element(s); give x0 as a list "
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
    params = (Param("x0", 0.0, doc="initial output (number or list)", kind="any"),)

    def update(self, t, u):
        self._x = u if isinstance(u, float) else np.array(u, dtype=float)


class Integrator(_Memory):
    """Continuous integrator ``dx/dt = u``, ``y = x``, integrated exactly for the zero-order-held
    input: ``x_{k+1} = x_k + dt u_k`` (exact because u is constant over [t_k, t_k + dt)),
    ``x_0 = x0``. Stateful (``y_k = x_k``).
    """

    type_name = "integrator"
    params = (Param("x0", 0.0, doc="initial state (number or list)", kind="any"),)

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
        Param("x0", 0.0, doc="output before the first sample (number or list)", kind="any"),
        Param("period", None, "s", "hold period, an integer multiple of the block's dt "
                                   "(default: dt)", check=lambda v: None if v > 0 else
              "must be > 0"),
    )

    def setup(self):
        super().setup()
        if self.period is None:
            self._m = 1
        else:
            r = self.period / self.dt
            m = round(r)
            if m < 1 or abs(r - m) > 1e-9 * max(1.0, r):
                raise _err(self, f"period = {self.period} s is not an integer multiple of the "
                                 f"block's sample period dt = {self.dt} s", "period")
            self._m = int(m)
        self._k = 0

    def update(self, t, u):
        if self._k == 0:
            self._x = u if isinstance(u, float) else np.array(u, dtype=float)
        self._k += 1
        if self._k == self._m:
            self._k = 0


# -- PID -------------------------------------------------------------------------------------------

class PID(Block):
    """Discrete PID controller on the error input ``e``, sample period dt (the block's dt).

    ``v_k = Kp e_k + I_k + D_k``,   ``u_k = sat(v_k, lower, upper)`` (output port ``u``).

    Integral (exact integral of the zero-order-held error): ``I_{k+1} = I_k + Ki dt e_k`` (+ the
    anti-windup term below), ``I_0 = 0``.

    Derivative: ``Kd s / (Tf s + 1)`` discretised by the backward difference (stable for every
    Tf >= 0, and Tf = 0 gives the plain difference quotient ``Kd (e_k - e_{k-1}) / dt``):
    ``D_k = Tf/(Tf+dt) D_{k-1} + Kd/(Tf+dt) (e_k - e_{k-1})``, with ``D_{-1} = 0`` and
    ``e_{-1} = e_0`` (no derivative kick on the first sample). The area of the response to an
    error step of size de is exactly ``sum_k D_k dt = Kd de``, as in continuous time.
    (The "N form" ``Kd s / (1 + s Kd/(Kp N))`` is ``Tf = Kd / (Kp N)``.)

    Anti-windup (only active with a limit):
    ``clamp`` (default): conditional integration — the integral is frozen (``I_{k+1} = I_k``)
    while the unsaturated output ``v_k`` is beyond a limit and ``Ki e_k`` pushes it further out.
    ``backcalc``: back-calculation ``I_{k+1} = I_k + Ki dt e_k + (dt/Tt)(u_k - v_k)``, tracking
    time ``Tt`` (default ``Kp/Ki`` = Ti, or dt when Kp = 0); requires ``Tt >= dt``.
    ``none``: plain integration (winds up; for comparison).

    Kind "function": the P (and D) paths are direct feedthrough.
    """

    type_name = "pid"
    kind = "function"
    in_ports = (Port("e", 1, doc="control error (reference - measurement)"),)
    out_ports = (Port("u", 1, doc="controller output, within [lower, upper]"),)
    params = (
        Param("Kp", 1.0, doc="proportional gain"),
        Param("Ki", 0.0, "1/s", "integral gain"),
        Param("Kd", 0.0, "s", "derivative gain"),
        Param("Tf", 0.0, "s", "derivative filter time constant (0: unfiltered difference)",
              check=nonnegative),
        Param("lower", None, doc="lower output limit (omit for none)"),
        Param("upper", None, doc="upper output limit (omit for none)"),
        Param("antiwindup", "clamp", doc="clamp | backcalc | none", kind="str",
              choices=("clamp", "backcalc", "none")),
        Param("Tt", None, "s", "back-calculation tracking time (default Ti = Kp/Ki)",
              check=lambda v: None if v > 0 else "must be > 0"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.lower is not None and self.upper is not None and self.lower >= self.upper:
            raise _err(self, f"lower = {self.lower} must be smaller than upper = {self.upper}",
                       "lower")

    def setup(self):
        dt = self.dt
        self._lo = -math.inf if self.lower is None else self.lower
        self._hi = math.inf if self.upper is None else self.upper
        self._beta = self.Tf / (self.Tf + dt)
        self._gamma = self.Kd / (self.Tf + dt)
        self._kidt = self.Ki * dt
        aw = self.antiwindup
        if self.lower is None and self.upper is None:
            aw = "none"
        self._aw = aw
        if aw == "backcalc":
            Tt = self.Tt
            if Tt is None:
                Tt = self.Kp / self.Ki if (self.Kp > 0 and self.Ki > 0) else dt
                Tt = max(Tt, dt)
            if Tt < dt * (1 - 1e-12):
                raise _err(self, f"Tt = {Tt} s is shorter than dt = {dt} s: the discrete "
                                 f"back-calculation would overshoot", "Tt")
            self._bc = dt / Tt
        self._I = 0.0
        self._D = 0.0
        self._e = None

    def _v(self, e):
        ep = e if self._e is None else self._e
        D = self._beta * self._D + self._gamma * (e - ep)
        return self.Kp * e + self._I + D, D

    def outputs(self, t, e):
        v, _ = self._v(e)
        lo, hi = self._lo, self._hi
        return (lo if v < lo else hi if v > hi else v,)

    def update(self, t, e):
        v, D = self._v(e)
        dI = self._kidt * e
        aw = self._aw
        if aw == "clamp":
            if (v > self._hi and dI > 0.0) or (v < self._lo and dI < 0.0):
                dI = 0.0
        elif aw == "backcalc":
            lo, hi = self._lo, self._hi
            u = lo if v < lo else hi if v > hi else v
            dI += self._bc * (u - v)
        self._I += dI
        self._D = D
        self._e = e

    @property
    def integral(self) -> float:
        """The integral state I_k (for monitoring and tests)."""
        return self._I


# -- linear systems --------------------------------------------------------------------------------

def _check_abcd(block: Block, A, B, C, D, names=("A", "B", "C", "D")):
    """Bring A, B, C, D to 2-D float arrays of consistent shapes (n x n, n x m, p x n, p x m).

    Flat lists are read as: B a column (n x 1), C a row (1 x n), D a row (1 x m) or, when the
    system has one input, a column (p x 1). A number is a 1 x 1 matrix.
    """
    nA, nB, nC, nD = names
    A = _as_float_array(block, nA, A)
    if A.ndim == 0:
        A = A.reshape(1, 1)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.size == 0:
        raise _err(block, f"{nA} must be a square n x n matrix, got shape {_shape(A)}", nA)
    n = A.shape[0]
    B = _as_float_array(block, nB, B)
    if B.ndim == 0:
        B = B.reshape(1, 1)
    elif B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.shape[0] != n:
        raise _err(block, f"{nB} must have n = {n} rows ({nA} is {n}x{n}), got shape "
                          f"{_shape(B)}", nB)
    m = B.shape[1]
    C = _as_float_array(block, nC, C)
    if C.ndim == 0:
        C = C.reshape(1, 1)
    elif C.ndim == 1:
        C = C.reshape(1, -1)
    if C.shape[1] != n:
        raise _err(block, f"{nC} must have n = {n} columns ({nA} is {n}x{n}), got shape "
                          f"{_shape(C)}", nC)
    p = C.shape[0]
    if D is None:
        D = np.zeros((p, m))
    else:
        D = _as_float_array(block, nD, D)
        if D.ndim == 0:
            D = D.reshape(1, 1)
        elif D.ndim == 1:
            D = D.reshape(1, -1) if (p == 1 or m != 1) else D.reshape(-1, 1)
        if D.shape != (p, m):
            raise _err(block, f"{nD} must be p x m = {p}x{m} ({nC} has {p} row(s), {nB} has {m} "
                              f"column(s)), got shape {_shape(D)}", nD)
    return A, B, C, D


class _LinearDiscrete(Block):
    """x_{k+1} = Phi x_k + Gamma u_k,  y_k = C x_k + D u_k  (Phi, Gamma, C, D set by subclasses).

    Scalar input when m = 1, scalar output when p = 1. The state is a float when n = 1.
    """

    kind = "function"
    in_ports = (Port("u", "*"),)
    out_ports = (Port("y", "*"),)

    def _init_system(self, C, D, x0, m, p, n):
        self._C, self._D = C, D
        self._n, self._m, self._p = n, m, p
        self.kind = "function" if np.any(D != 0.0) else "stateful"
        self._feed = self.kind == "function"
        self.in_ports = (Port("u", m),)
        self.out_ports = (Port("y", p),)
        if x0 is None:
            x0 = np.zeros(n)
        else:
            x0 = np.array(x0, dtype=float).reshape(-1)
            if x0.size != n:
                raise _err(self, f"x0 must have n = {n} entries (A is {n}x{n}), got "
                                 f"{x0.size}", "x0")
        x0.setflags(write=False)
        self._x0 = x0

    def widths(self, in_widths):
        w = in_widths[0]
        if w is not None and w != self._m:
            raise _err(self, f"input has width {w} but the system has m = {self._m} input(s) "
                             f"(columns of B)")
        return [self._m], [self._p]

    def _discrete(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def setup(self):
        Phi, Gam = self._discrete()
        self._dt_setup = self.dt
        n, m, p = self._n, self._m, self._p
        self._Phi, self._Gam = Phi, Gam
        self._scalar = n == 1 and m == 1 and p == 1
        self._siso2 = n == 2 and m == 1 and p == 1  # Python-float fast path (no numpy calls)
        if self._scalar:
            self._a = float(Phi[0, 0])
            self._b = float(Gam[0, 0])
            self._c = float(self._C[0, 0])
            self._d = float(self._D[0, 0])
        if self._siso2:
            self._p2 = tuple(float(v) for v in Phi.reshape(-1)) + tuple(
                float(v) for v in Gam.reshape(-1))
            self._c2 = (float(self._C[0, 0]), float(self._C[0, 1]))
            self._d = float(self._D[0, 0])
        self._gcol = np.ascontiguousarray(Gam[:, 0]) if m == 1 else None
        self._dcol = np.ascontiguousarray(self._D[:, 0]) if m == 1 else None
        self._crow = np.ascontiguousarray(self._C[0, :]) if p == 1 else None
        self._drow = np.ascontiguousarray(self._D[0, :]) if p == 1 else None
        self._set_state(self._x0)

    def _set_state(self, x):
        if self._scalar:
            self._xs = float(x[0])
            self._y0 = self._c * self._xs
        elif self._siso2:
            self._x2 = (float(x[0]), float(x[1]))
            self._y0 = self._c2[0] * self._x2[0] + self._c2[1] * self._x2[1]
        else:
            self._x = np.array(x, dtype=float)
            self._y0 = self._Cx(self._x)

    def _Cx(self, x):
        if self._p == 1:
            return float(self._crow @ x)
        return self._C @ x

    def reset(self):
        if getattr(self, "_dt_setup", None) != self.dt:
            self.setup()  # first call, or dt changed: (re)discretise
        else:
            self._set_state(self._x0)

    @property
    def state(self) -> np.ndarray:
        """The current state x_k (a copy)."""
        if self._scalar:
            return np.array([self._xs])
        if self._siso2:
            return np.array(self._x2)
        return self._x.copy()

    def outputs(self, t, u):
        if not self._feed:
            return (self._y0,)
        if self._scalar or self._siso2:
            return (self._y0 + self._d * u,)
        if self._m == 1:
            return (self._y0 + (self._d * u if self._p == 1 else self._dcol * u),)
        if self._p == 1:
            return (self._y0 + float(self._drow @ u),)
        return (self._y0 + self._D @ u,)

    def update(self, t, u):
        if self._scalar:
            xs = self._a * self._xs + self._b * u
            self._xs = xs
            self._y0 = self._c * xs
            return
        if self._siso2:
            a, b, c, d, g0, g1 = self._p2
            x0, x1 = self._x2
            n0 = a * x0 + b * x1 + g0 * u
            n1 = c * x0 + d * x1 + g1 * u
            self._x2 = (n0, n1)
            self._y0 = self._c2[0] * n0 + self._c2[1] * n1
            return
        if self._m == 1:
            x = self._Phi @ self._x + self._gcol * u
        else:
            x = self._Phi @ self._x + self._Gam @ u
        self._x = x
        self._y0 = self._Cx(x)


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: expm([[A, B], [0, 0]] dt) = [[Phi, Gamma], [0, I]]."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = scipy.linalg.expm(M)
    return np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])


class StateSpace(_LinearDiscrete):
    """Continuous LTI system ``dx/dt = A x + B u``, ``y = C x + D u``, ``x(0) = x0``, discretised
    exactly for the zero-order-held input (setup, with the block's dt):

        expm([[A, B], [0, 0]] dt) = [[Phi, Gamma], [0, I]],   x_{k+1} = Phi x_k + Gamma u_k,

    so the samples ``x_k = x(t_k)`` equal the continuous solution for the piecewise-constant
    input (to rounding). Shapes: A n x n, B n x m, C p x n, D p x m (default zeros); a flat B
    is a column, a flat C a row. Input width m (a float when m = 1), output width p.
    Kind: "stateful" when D == 0 (the output depends on the state only), else "function".
    """

    type_name = "state_space"
    kind = "function"  # per instance: "stateful" when D == 0
    params = (
        Param("A", REQUIRED, doc="n x n", kind="any"),
        Param("B", REQUIRED, doc="n x m (a flat list is a column)", kind="any"),
        Param("C", REQUIRED, doc="p x n (a flat list is a row)", kind="any"),
        Param("D", None, doc="p x m (default zeros)", kind="any"),
        Param("x0", None, doc="initial state, n values (default zeros)", kind="vector"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        A, B, C, D = _check_abcd(self, self.A, self.B, self.C, self.D)
        self.A, self.B, self.C, self.D = A, B, C, D
        self._init_system(C, D, self.x0, B.shape[1], C.shape[0], A.shape[0])

    def _discrete(self):
        return _zoh(self.A, self.B, self.dt)


class DiscreteStateSpace(_LinearDiscrete):
    """Discrete LTI system at the block's sample period dt:
    ``x_{k+1} = Ad x_k + Bd u_k``, ``y_k = Cd x_k + Dd u_k``, ``x_0 = x0``.
    Shapes and kind as for ``state_space``.
    """

    type_name = "discrete_state_space"
    kind = "function"  # per instance: "stateful" when Dd == 0
    params = (
        Param("Ad", REQUIRED, doc="n x n", kind="any"),
        Param("Bd", REQUIRED, doc="n x m (a flat list is a column)", kind="any"),
        Param("Cd", REQUIRED, doc="p x n (a flat list is a row)", kind="any"),
        Param("Dd", None, doc="p x m (default zeros)", kind="any"),
        Param("x0", None, doc="initial state, n values (default zeros)", kind="vector"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        A, B, C, D = _check_abcd(self, self.Ad, self.Bd, self.Cd, self.Dd,
                                 names=("Ad", "Bd", "Cd", "Dd"))
        self.Ad, self.Bd, self.Cd, self.Dd = A, B, C, D
        self._init_system(C, D, self.x0, B.shape[1], C.shape[0], A.shape[0])

    def _discrete(self):
        return self.Ad.copy(), self.Bd.copy()


class TransferFunction(_LinearDiscrete):
    """Continuous SISO transfer function ``G(s) = num(s) / den(s)`` (coefficients in descending
    powers of s), realised by ``scipy.signal.tf2ss`` (controller canonical form, zero initial
    state) and discretised exactly by zero-order hold as in ``state_space``. Proper only
    (deg num <= deg den); strictly proper -> "stateful", else "function". A constant G is a
    pure gain.
    """

    type_name = "transfer_function"
    kind = "function"  # per instance: "stateful" when strictly proper
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    params = (
        Param("num", REQUIRED, doc="numerator coefficients, highest power first", kind="vector"),
        Param("den", REQUIRED, doc="denominator coefficients, highest power first",
              kind="vector"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        num = np.trim_zeros(self.num, "f")
        den = np.trim_zeros(self.den, "f")
        if den.size == 0:
            raise _err(self, "denominator is zero", "den")
        if num.size == 0:
            num = np.zeros(1)
        if num.size > den.size:
            raise _err(self, f"improper transfer function: numerator degree {num.size - 1} > "
                             f"denominator degree {den.size - 1}", "num")
        self.num, self.den = num, den
        if den.size == 1:  # G = num/den, a constant
            self._gain = float(num[0] / den[0])
            A, B, C = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
            D = np.array([[self._gain]])
        else:
            self._gain = None
            A, B, C, D = scipy.signal.tf2ss(num, den)
            D = np.where(np.abs(D) == 0.0, 0.0, D)
        self._A, self._B = np.asarray(A, float), np.asarray(B, float)
        self._init_system(np.asarray(C, float), np.asarray(D, float), None, 1, 1,
                          self._A.shape[0])
        if self._gain is not None:
            self.kind = "function"

    def widths(self, in_widths):
        w = in_widths[0]
        if w is not None and w != 1:
            raise _err(self, f"transfer_function is SISO: input has width {w}, needs 1")
        return [1], [1]

    def _discrete(self):
        return _zoh(self._A, self._B, self.dt)

    def setup(self):
        if self._gain is not None:
            self._Phi = None
            return
        super().setup()

    def reset(self):
        if self._gain is None:
            super().reset()

    def outputs(self, t, u):
        if self._gain is not None:
            return (self._gain * u,)
        return super().outputs(t, u)

    def update(self, t, u):
        if self._gain is None:
            super().update(t, u)


# -- sinks -----------------------------------------------------------------------------------------

class Logger(Block):
    """Sink that names signals to log. It records nothing itself (the master records traces);
    inputs ``u1 .. un`` of inherited width, n from ``signals`` (labels) or ``n``.
    """

    type_name = "logger"
    kind = "sink"
    in_ports = (Port("u1", "*"),)
    params = (
        Param("n", 1, doc="number of inputs (when signals is omitted)", kind="int",
              check=lambda v: None if v >= 1 else "must be >= 1"),
        Param("signals", None, doc="labels of the inputs u1..un, e.g. [hip.x, hip.z]",
              kind="any"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.signals is not None:
            s = self.signals
            if isinstance(s, str):
                s = [s]
            if not isinstance(s, (list, tuple)) or not s or not all(isinstance(x, str)
                                                                      for x in s):
                raise _err(self, f"parameter 'signals' must be a non-empty list of names, got "
                                 f"{self.signals!r}", "signals")
            if "n" in values and values["n"] != len(s):
                raise _err(self, f"n = {values['n']} disagrees with {len(s)} signals", "n")
            self.signals = list(s)
            self.n = len(s)
        self.in_ports = tuple(
            Port(f"u{i + 1}", "*", doc=self.signals[i] if self.signals else "")
            for i in range(self.n))

    def widths(self, in_widths):
        return list(in_widths), []

    def outputs(self, t, *u):
        return ()


class Scope(Logger):
    """Same as ``logger`` (a sink that names signals for the master to record)."""

    type_name = "scope"


__all__ = [
    "Constant", "Step", "Ramp", "Sine", "Clock", "Gain", "Sum", "Product", "Saturation", "Mux",
    "Demux", "Index", "UnitDelay", "Integrator", "ZOH", "PID", "StateSpace",
    "DiscreteStateSpace", "TransferFunction", "Logger", "Scope",
]
