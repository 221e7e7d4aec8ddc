"""Linear systems: state_space, discrete_state_space, transfer_function."""
from __future__ import annotations

import numpy as np

from ..base import REQUIRED, BlockError, Param, Port
from ..discrete import zoh
from ..kernel import Kernel, KernelStateBlock
from ._common import _OneInOneOut, _shape


# a 6001-coefficient transfer function took 73 s and 2.2 GB to set up: orders are bounded
MAX_STATES = 1000      # states of a state_space (n x n matrices, expm is O(n^3))
MAX_TF_ORDER = 100     # denominator degree of a transfer_function (tf2ss is ill-conditioned far
                       # below that already)


def _check_abcd(A, B, C, D, names=("A", "B", "C", "D")):
    """Bring A, B, C, D to 2-D float arrays of consistent shapes (n x n, n x m, p x n, p x m).

    Flat lists are read as: B a column (n x 1), C a row (1 x n), D a row (1 x m) or, when the
    system has one input, a column (p x 1). A number is a 1 x 1 matrix.
    """
    nA, nB, nC, nD = names
    A = np.asarray(A, dtype=float)
    if A.ndim == 0:
        A = A.reshape(1, 1)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.size == 0:
        raise BlockError(f"{nA} must be a square n x n matrix, got shape {_shape(A)}", nA)
    n = A.shape[0]
    if n > MAX_STATES:
        raise BlockError(f"{nA} is {n}x{n}: at most {MAX_STATES} states (the exact "
                         "discretisation costs n^3)", nA)
    B = np.asarray(B, dtype=float)
    if B.ndim == 0:
        B = B.reshape(1, 1)
    elif B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.shape[0] != n:
        raise BlockError(f"{nB} must have n = {n} rows ({nA} is {n}x{n}), got shape "
                          f"{_shape(B)}", nB)
    m = B.shape[1]
    C = np.asarray(C, dtype=float)
    if C.ndim == 0:
        C = C.reshape(1, 1)
    elif C.ndim == 1:
        C = C.reshape(1, -1)
    if C.shape[1] != n:
        raise BlockError(f"{nC} must have n = {n} columns ({nA} is {n}x{n}), got shape "
                          f"{_shape(C)}", nC)
    p = C.shape[0]
    if D is None:
        D = np.zeros((p, m))
    else:
        D = np.asarray(D, dtype=float)
        if D.ndim == 0:
            D = D.reshape(1, 1)
        elif D.ndim == 1:
            D = D.reshape(1, -1) if (p == 1 or m != 1) else D.reshape(-1, 1)
        if D.shape != (p, m):
            raise BlockError(f"{nD} must be p x m = {p}x{m} ({nC} has {p} row(s), {nB} has {m} "
                              f"column(s)), got shape {_shape(D)}", nD)
    return A, B, C, D


# the layout of p of a linear system: n, m, p (states, inputs, outputs), feed (1.0: D u is
# added, the block is a function block), then Phi (n x n), Gamma (n x m), C (p x n), D (p x m),
# each row-major; s: x (n), then n elements of scratch space for the update
LIN_N, LIN_M, LIN_P, LIN_FEED, LIN_MATS = range(5)


def linear_outputs(p, s, u, y, t):
    """``y_i = (C x)_i + (D u)_i`` (``(C x)_i`` alone when D = 0, ``(D u)_i`` alone when
    n = 0), each product summed left to right: ``(C x)_i = C_i0 x_0 + C_i1 x_1 + ...``."""
    n = int(p[LIN_N])
    m = int(p[LIN_M])
    q = len(y)
    c = LIN_MATS + n * n + n * m
    d = c + q * n
    feed = p[LIN_FEED] != 0.0
    for i in range(q):
        if n > 0:
            r = c + i * n
            cx = p[r] * s[0]
            for j in range(1, n):
                cx = cx + p[r + j] * s[j]
            if feed:
                r = d + i * m
                du = p[r] * u[0]
                for j in range(1, m):
                    du = du + p[r + j] * u[j]
                y[i] = cx + du
            else:
                y[i] = cx
        else:
            r = d + i * m
            du = p[r] * u[0]
            for j in range(1, m):
                du = du + p[r + j] * u[j]
            y[i] = du


def linear_update(p, s, u, t):
    """``x_{k+1} = Phi x_k + Gamma u_k``: row i is ``(Phi_i0 x_0 + Phi_i1 x_1 + ...) +
    (Gamma_i0 u_0 + Gamma_i1 u_1 + ...)``, every row from the old x (the new one in the
    scratch space first)."""
    n = int(p[LIN_N])
    m = int(p[LIN_M])
    g = LIN_MATS + n * n
    for i in range(n):
        r = LIN_MATS + i * n
        a = p[r] * s[0]
        for j in range(1, n):
            a = a + p[r + j] * s[j]
        r = g + i * m
        b = p[r] * u[0]
        for j in range(1, m):
            b = b + p[r + j] * u[j]
        s[n + i] = a + b
    for i in range(n):
        s[i] = s[n + i]


class _LinearDiscrete(KernelStateBlock, _OneInOneOut):
    """x_{k+1} = Phi x_k + Gamma u_k,  y_k = C x_k + D u_k  (Phi, Gamma, C, D set by subclasses).

    Scalar input when m = 1, scalar output when p = 1.
    """

    KERNEL = Kernel(outputs=linear_outputs, update=linear_update)

    def _init_system(self, C, D, x0, m, p, n):
        self._C, self._D = C, D
        self._n, self._m, self._p = n, m, p
        self.kind = "function" if np.any(D != 0.0) else "stateful"
        self.in_ports = (Port("u", m),)
        self.out_ports = (Port("y", p),)
        if x0 is None:
            x0 = np.zeros(n)
        else:
            x0 = np.array(x0, dtype=float).reshape(-1)
            if x0.size != n:
                raise BlockError(f"x0 must have n = {n} entries (A is {n}x{n}), got "
                                 f"{x0.size}", "x0")
        x0.setflags(write=False)
        self._x0 = x0

    def widths(self, in_widths):
        w = in_widths[0]
        if w is not None and w != self._m:
            raise BlockError(f"input has width {w} but the system has m = {self._m} input(s) "
                             f"(columns of B)")
        return [self._m], [self._p]

    def _discrete(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def setup(self):
        self._Phi, self._Gam = self._discrete()
        self._dt_setup = self.dt

    def pack(self):
        """p: n, m, p, feed (1.0 when D != 0: a function block), Phi, Gamma, C, D (row-major,
        LIN_*); s: x (x0), then n elements of scratch space (0)."""
        n = self._n
        p = [float(n), float(self._m), float(self._p), 1.0 if self.kind == "function" else 0.0]
        for a in (self._Phi, self._Gam, self._C, self._D):
            p += np.asarray(a, dtype=float).reshape(-1).tolist()
        return p, self._x0.tolist() + [0.0] * n

    def reset(self):
        if getattr(self, "_dt_setup", None) != self.dt:
            self.setup()  # first call, or dt changed: (re)discretise
        else:
            self.state[:] = self.pack()[1]  # the initial state, in the arrays in use

    @property
    def x(self) -> np.ndarray:
        """The current state x_k (a copy)."""
        return self.state[:self._n].copy()


def _abcd_params(s: str) -> tuple[Param, ...]:
    """The parameters A, B, C, D, x0 (with the suffix ``s``: ``Ad``, ``Bd``, ...)."""
    return (
        Param(f"A{s}", REQUIRED, doc="n x n", kind="array"),
        Param(f"B{s}", REQUIRED, doc="n x m (a flat list is a column)", kind="array"),
        Param(f"C{s}", REQUIRED, doc="p x n (a flat list is a row)", kind="array"),
        Param(f"D{s}", None, doc="p x m (default zeros)", kind="array"),
        Param("x0", None, doc="initial state, n values (default zeros)", kind="vector"),
    )


class _ABCD(_LinearDiscrete):
    """A linear system given by four matrices named ``_names``."""

    _names: tuple[str, str, str, str] = ("A", "B", "C", "D")

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        A, B, C, D = _check_abcd(*(getattr(self, n) for n in self._names), names=self._names)
        for n, v in zip(self._names, (A, B, C, D)):
            setattr(self, n, v)
        self._init_system(C, D, self.x0, B.shape[1], C.shape[0], A.shape[0])


class StateSpace(_ABCD):
    """Continuous LTI system ``dx/dt = A x + B u``, ``y = C x + D u``, ``x(0) = x0``, discretised
    exactly for the zero-order-held input (setup, with the block's dt):

        expm([[A, B], [0, 0]] dt) = [[Phi, Gamma], [0, I]],   x_{k+1} = Phi x_k + Gamma u_k,

    so the samples ``x_k = x(t_k)`` equal the continuous solution for the piecewise-constant
    input (to rounding). Shapes: A n x n, B n x m, C p x n, D p x m (default zeros); a flat B
    is a column, a flat C a row. Input width m (a float when m = 1), output width p.
    Kind: "stateful" when D == 0 (the output depends on the state only), else "function".
    """

    type_name = "state_space"
    kind = "function"
    kind_rule = "stateful when D == 0"
    params = _abcd_params("")

    def _discrete(self):
        return zoh(self.A, self.B, self.dt)


class DiscreteStateSpace(_ABCD):
    """Discrete LTI system at the block's sample period dt:
    ``x_{k+1} = Ad x_k + Bd u_k``, ``y_k = Cd x_k + Dd u_k``, ``x_0 = x0``.
    Shapes and kind as for ``state_space``.
    """

    type_name = "discrete_state_space"
    kind = "function"
    kind_rule = "stateful when Dd == 0"
    _names = ("Ad", "Bd", "Cd", "Dd")
    params = _abcd_params("d")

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
    kind = "function"
    kind_rule = "stateful when strictly proper"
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
            raise BlockError("denominator is zero", "den")
        if den.size - 1 > MAX_TF_ORDER:
            raise BlockError(f"denominator degree {den.size - 1}: at most {MAX_TF_ORDER}", "den")
        if num.size == 0:
            num = np.zeros(1)
        if num.size > den.size:
            raise BlockError(f"improper transfer function: numerator degree {num.size - 1} > "
                             f"denominator degree {den.size - 1}", "num")
        self.num, self.den = num, den
        if den.size == 1:  # G = num/den, a constant
            self._gain = float(num[0] / den[0])
            A, B, C = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
            D = np.array([[self._gain]])
        else:
            self._gain = None
            import scipy.signal  # on use: scipy.signal alone takes ~1.5 s to import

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
            raise BlockError(f"transfer_function is SISO: input has width {w}, needs 1")
        return [1], [1]

    def _discrete(self):
        if self._gain is not None:  # no state
            return np.zeros((0, 0)), np.zeros((0, 1))
        return zoh(self._A, self._B, self.dt)
