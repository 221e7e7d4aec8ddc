"""The block interface every legcosim block implements.

A block is a Python object with *declared* ports and parameters (class attributes) and two
short methods:

``outputs(t, *u) -> tuple``
    the values of the output ports at time ``t`` given the current input values ``u`` (one
    positional argument per input port, in declaration order). Scalar ports (width 1) carry
    Python floats, vector ports carry 1-D ``numpy`` float arrays.
``update(t, *u) -> None``
    advance the block's state from ``t`` to ``t + self.dt`` (``self.dt`` is the block's sample
    period), holding the inputs ``u`` constant over the period (zero-order hold).

Kinds (as in bdsim):

``source``    no inputs.
``function``  direct feedthrough: outputs depend on the inputs of the same instant. A function
              block may still keep discrete memory (a PID integrator) in ``update``.
``stateful``  outputs depend on the state only, so the block breaks algebraic loops.
``sink``      no outputs (loggers, scopes, monitors).

Blocks never touch files, YAML or the command line; those belong to ``runner``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

KINDS = ("source", "function", "stateful", "sink")


class StopSimulation(Exception):
    """Raised by a block (typically a monitor) to end a run as *failed* at the current time.

    The master records ``status: failed``, the time and the block, keeps the traces up to
    that instant and closes every block.
    """


class TerminateSimulation(StopSimulation):
    """Raised by a block whose model asks to end the simulation (an FMU's terminate request):
    the run ends *cleanly* with status ``terminated`` at the current time, the traces up to
    and including that instant kept; the message is the reason."""


class BlockError(Exception):
    """A problem with a block's parameters or widths, found before or during a run.

    ``param`` (optional) names the parameter at fault so that the loader can point at its line.
    """

    def __init__(self, message: str, param: str | None = None):
        super().__init__(message)
        self.param = param


@dataclass(frozen=True)
class Port:
    """A named input or output.

    ``width`` is an int, the name of an integer parameter (``"n"``), or ``"*"`` (inherited
    from the driver: the block's ``widths`` method decides).

    ``feedthrough`` marks an input of a *stateful* block that its outputs may read at the
    same instant (like the external initial-condition port of Simulink's integrator: a motor
    that starts on its reference). The scheduler orders the block after that input's driver.
    """

    name: str
    width: int | str = 1
    unit: str = ""
    doc: str = ""
    feedthrough: bool = False


@dataclass(frozen=True)
class Param:
    """A parameter with a default, a unit and a check.

    ``kind`` is one of ``float``, ``int``, ``bool``, ``str``, ``path`` (a file name, which the
    loader resolves relative to the diagram that wrote it), ``vector`` (1-D float array),
    ``matrix`` (2-D float array), ``number_or_vector`` (a float, or a read-only 1-D array for a
    list), ``array`` (a number, a flat list or a list of rows: a 0-, 1- or 2-D float array),
    ``int_list`` (a non-empty list of ints) or ``any``. ``default=REQUIRED`` makes it mandatory.
    ``check`` receives the converted value and returns an error string or ``None``.
    ``choices`` restricts a ``str`` parameter.
    """

    name: str
    default: Any
    unit: str = ""
    doc: str = ""
    kind: str = "float"
    check: Callable[[Any], str | None] | None = None
    choices: tuple | None = None


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED = _Required()


def positive(v) -> str | None:
    return None if v > 0 else "must be > 0"


def nonnegative(v) -> str | None:
    return None if v >= 0 else "must be >= 0"


def at_least(k: int) -> Callable[[Any], str | None]:
    """A ``Param.check``: the value (or, for a list, every entry) must be ``>= k``."""
    def check(v) -> str | None:
        if isinstance(v, list):
            return None if all(x >= k for x in v) else f"entries must be >= {k}, got {v!r}"
        return None if v >= k else f"must be >= {k}"
    return check


def did_you_mean(word: Any, options, n: int = 1) -> str:
    """``"; did you mean 'x'?"`` (up to ``n`` close matches joined by "or") or ``""``.

    The one "did you mean" of legcosim: every error message about an unknown name uses it.
    """
    import difflib

    close = difflib.get_close_matches(str(word), list(dict.fromkeys(map(str, options))), n=n)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def summary(doc: str, limit: int = 110) -> str:
    """The first paragraph of a docstring as one line; past ``limit`` characters, its
    sentences that fit (at least the first; a sentence ends at a full stop before a capital
    letter or a backquote)."""
    import re

    text = " ".join(doc.strip().split("\n\n")[0].split())
    if len(text) <= limit:
        return text
    ends = [m.start() + 1 for m in re.finditer(r"(?<!\.)\.\s+(?=[A-Z`])", text)]
    fit = [e for e in ends if e <= limit]
    return text[:fit[-1]] if fit else text[:ends[0]] if ends else text


def _convert(p: Param, v: Any) -> Any:
    k = p.kind
    if k == "any":
        return v
    if k == "bool":
        if isinstance(v, bool):
            return v
        raise BlockError(f"parameter '{p.name}' must be true or false, got {v!r}", p.name)
    if k in ("str", "path"):
        if not isinstance(v, str):
            raise BlockError(f"parameter '{p.name}' must be a string, got {v!r}", p.name)
        if p.choices and v not in p.choices:
            raise BlockError(
                f"parameter '{p.name}' must be one of {', '.join(map(str, p.choices))}; got {v!r}",
                p.name)
        return v
    if k == "int":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or float(v) != int(v):
            raise BlockError(f"parameter '{p.name}' must be an integer, got {v!r}", p.name)
        return int(v)
    if k == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise BlockError(f"parameter '{p.name}' must be a number, got {v!r}", p.name)
        v = float(v)
        if not math.isfinite(v):
            raise BlockError(f"parameter '{p.name}' must be finite, got {v!r}", p.name)
        return v
    if k == "int_list":
        if (isinstance(v, (str, bytes)) or not isinstance(v, (list, tuple, np.ndarray))
                or not all(not isinstance(w, bool) and isinstance(w, (int, float, np.integer))
                           and float(w) == int(w) for w in v)):
            raise BlockError(f"parameter '{p.name}' must be a list of integers, got {v!r}", p.name)
        if len(v) == 0:
            raise BlockError(f"parameter '{p.name}' must not be empty", p.name)
        return [int(w) for w in v]
    if k in ("number_or_vector", "array"):
        what = "a number or a list of numbers" if k == "number_or_vector" else \
            "a number or a list of rows of numbers (rows of equal length)"
        if isinstance(v, bool):
            raise BlockError(f"parameter '{p.name}' must be {what}, got {v!r}", p.name)
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise BlockError(f"parameter '{p.name}' must be {what}, got {v!r}", p.name) from None
        if a.ndim > (1 if k == "number_or_vector" else 2):
            flat = "a flat list" if k == "number_or_vector" else "at most 2-D"
            raise BlockError(f"parameter '{p.name}' must be a number or {flat}, got an array of "
                             f"shape {'x'.join(map(str, a.shape))}", p.name)
        if a.size == 0:
            raise BlockError(f"parameter '{p.name}' must not be empty", p.name)
        if not np.all(np.isfinite(a)):
            raise BlockError(f"parameter '{p.name}' must be finite, got {v!r}", p.name)
        if k == "number_or_vector" and a.ndim == 0:
            return float(a)
        a.setflags(write=False)
        return a
    if k in ("vector", "matrix"):
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise BlockError(f"parameter '{p.name}' must be a list of numbers, got {v!r}",
                             p.name) from None
        if k == "vector":
            a = np.atleast_1d(a)
            if a.ndim != 1:
                raise BlockError(f"parameter '{p.name}' must be a flat list of numbers", p.name)
        else:
            a = np.atleast_2d(a)
            if a.ndim != 2:
                raise BlockError(f"parameter '{p.name}' must be a list of rows", p.name)
        if not np.all(np.isfinite(a)):
            raise BlockError(f"parameter '{p.name}' must be finite", p.name)
        return a
    raise AssertionError(f"unknown parameter kind {k!r}")


class Block:
    """Base class. Subclasses declare ``type_name``, ``kind``, ``in_ports``, ``out_ports``,
    ``params`` and implement ``outputs``/``update`` (and ``setup`` when they have state).

    Ports: ``in_ports``/``out_ports``. After construction the resolved parameters are attributes (``self.K``), ``self.name`` is
    the instance name, ``self.dt`` the sample period in seconds, and ``self.in_widths`` /
    ``self.out_widths`` the resolved port widths.
    """

    type_name: ClassVar[str] = ""  # the name used in YAML ``type:``
    kind: ClassVar[str] = "function"
    # A block whose kind depends on its parameters sets ``self.kind`` in ``__init__`` and states
    # the rule here (``describe`` reports it), e.g. "stateful when D == 0".
    kind_rule: ClassVar[str] = ""
    in_ports: tuple[Port, ...] = ()   # declared on the class; an instance may replace them
    out_ports: tuple[Port, ...] = ()  # (e.g. a ``sum`` with as many inputs as its signs)
    params: ClassVar[tuple[Param, ...]] = ()

    def __init__(self, name: str = "", dt: float = 1e-3, **values: Any):
        self.name = name or self.type_name
        self.dt = float(dt)
        known = {p.name: p for p in self.param_specs()}
        for key in values:
            if key not in known:
                raise BlockError(f"unknown parameter '{key}'{did_you_mean(key, known)}; known: "
                                 f"{', '.join(known) or 'none'}", key)
        for p in known.values():
            if p.name in values:
                v = _convert(p, values[p.name])
            elif p.default is REQUIRED:
                raise BlockError(f"missing required parameter '{p.name}'", p.name)
            else:
                v = _convert(p, p.default) if p.default is not None else None
            if v is not None and p.check is not None:
                err = p.check(v)
                if err:
                    raise BlockError(f"parameter '{p.name}' {err}", p.name)
            setattr(self, p.name, v)
        self.in_widths: list[int] = []
        self.out_widths: list[int] = []

    # -- declarations ---------------------------------------------------------------------
    @classmethod
    def param_specs(cls) -> tuple[Param, ...]:
        return cls.params

    def _static_width(self, port: Port) -> int | None:
        w = port.width
        if isinstance(w, int):
            return w
        if w == "*":
            return None
        v = getattr(self, w)
        if isinstance(v, np.ndarray):
            return int(v.size)
        return int(v)

    def widths(self, in_widths: list[int | None]) -> tuple[list[int], list[int]]:
        """Resolve port widths from the widths of the connected drivers.

        The default: declared widths are fixed; ``"*"`` inputs take their driver's width and
        ``"*"`` outputs take the width of the first ``"*"`` input. Raise ``BlockError`` on a
        mismatch. Called with ``None`` for drivers whose width is not known yet; a stateful
        block must then still return its output widths (it breaks loops).
        """
        ins: list[int | None] = []
        star = None
        for port, w in zip(self.in_ports, in_widths):
            sw = self._static_width(port)
            if sw is None:
                ins.append(w)
                if star is None:
                    star = w
                elif w is not None and w != star:
                    raise BlockError(f"inputs of width {star} and {w} cannot be combined")
            else:
                if w is not None and w != sw:
                    raise BlockError(
                        f"input '{port.name}' has width {sw} but its driver gives {w}")
                ins.append(sw)
        outs = []
        for port in self.out_ports:
            sw = self._static_width(port)
            outs.append(star if sw is None else sw)
        return ins, outs  # type: ignore[return-value]

    # -- behaviour ------------------------------------------------------------------------
    def setup(self) -> None:
        """Allocate state once widths and ``dt`` are known. Called before the first step."""

    def reset(self) -> None:
        """Return to the initial state (default: call ``setup`` again)."""
        self.setup()

    def outputs(self, t: float, *u):  # noqa: D401 - the port values
        return ()

    def update(self, t: float, *u) -> None:
        return None

    def close(self) -> None:
        """Release resources (called on success and on failure)."""

    def failure(self) -> tuple[float, str] | None:
        """``(time, reason)`` if this block judged the run failed without stopping it."""
        return None

    def failure_sample(self) -> dict | None:
        """The sample that failed the run, as numbers (a monitor's ``{"t", "value",
        "limit", ...}``), for ``run.json`` and sweep rows; None: the block states none."""
        return None

    def stop_request(self) -> tuple[float, str] | None:
        """``(time, reason)`` if this block's model asked to end the run in a way no later
        call could raise (a request in the last step): the run is then ``terminated``."""
        return None

    @classmethod
    def has_update(cls) -> bool:
        return cls.update is not Block.update

    @classmethod
    def describe(cls) -> dict:
        import inspect

        doc = inspect.cleandoc(cls.__doc__ or "")
        return {
            "type": cls.type_name,
            "kind": f"{cls.kind}; {cls.kind_rule}" if cls.kind_rule else cls.kind,
            "summary": summary(doc),
            "doc": doc,
            "inputs": [(p.name, p.width, p.unit, p.doc) for p in cls.in_ports],
            "outputs": [(p.name, p.width, p.unit, p.doc) for p in cls.out_ports],
            "params": [(p.name, p.default, p.unit, p.doc) for p in cls.param_specs()],
        }

