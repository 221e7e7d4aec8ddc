"""Block kernels: one text of a block's arithmetic, run by Python and compiled by the engine.

A block may describe its behaviour as a :class:`Kernel`: a few Python statements in plain
float arithmetic over

``t``               the time,
``u0, u1, ...``     its scalar inputs (floats, in port order),
``u2_0, u2_1, ...`` the elements of a vector input (here port 2, of width 2 or more),
``y0, y1, ...``     its scalar outputs and ``y1_0, y1_1, ...`` the elements of a vector
                    output (the ``outputs`` statements assign every one of them),
``self.NAME``       its parameters and the attributes that ``setup`` computed (numbers, read
                    only), and the state attributes listed in ``state`` (numbers the
                    statements assign; ``outputs`` may assign them too, e.g. a start-up flag),

calls of the ``functions`` it lists (module-level functions in plain float arithmetic that
call only :mod:`math` and each other; they may return tuples), and ``raise StopSimulation``
(a monitor ending the run; the block's ``failure()`` gives the message). Port widths are
known after the diagram's widths are resolved, so a block with vector ports writes its text
then (``_kernel`` is called after ``setup``), one statement per element where it needs to.

:func:`python_methods` turns the statements into the block's ``outputs``/``update`` (the
interpreted path runs exactly this text: vector inputs are unpacked into the element names,
vector outputs packed into arrays); the engine's compiled path
(:mod:`legcosim.runner.compiled`) renames every element and every ``self.NAME`` to a local
of one generated loop and compiles it with numba. Both execute the same IEEE operations in
the same order, so the traces are bit-identical.

Blocks know nothing of the engine: a kernel is a description, not a compiled object.
"""
from __future__ import annotations

import ast
import functools
import math
import re
import textwrap
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .base import StopSimulation

_SELF = re.compile(r"\bself\.([A-Za-z_]\w*)")


@dataclass(frozen=True)
class Kernel:
    """The arithmetic of a block (see the module docstring)."""

    outputs: str = ""
    update: str = ""
    state: tuple[str, ...] = ()
    functions: tuple[Callable, ...] = ()

    def __deepcopy__(self, memo):  # immutable: a copy of a block shares its kernel
        return self

    def names(self) -> list[str]:
        """Every ``self.NAME`` the statements use, in order of first use."""
        seen: dict[str, None] = {}
        for m in _SELF.finditer(self.outputs + "\n" + self.update):
            seen.setdefault(m.group(1), None)
        return list(seen)


def assigned(stmts: str) -> set[str]:
    """The ``NAME`` of every ``self.NAME`` that the statements assign (``=``, ``+=``, a
    tuple's element): all that running them can change of the block."""
    text = textwrap.dedent(stmts).strip("\n")
    if not text.strip():
        return set()
    return {n.attr for n in ast.walk(ast.parse(text)) if isinstance(n, ast.Attribute)
            and isinstance(n.ctx, ast.Store) and isinstance(n.value, ast.Name)
            and n.value.id == "self"}


def port_names(kind: str, i: int, width: int) -> list[str]:
    """The kernel's names of port ``i`` (``kind`` "u" or "y"): ``["u0"]`` for a scalar,
    ``["u0_0", "u0_1", ...]`` for a vector."""
    if width == 1:
        return [f"{kind}{i}"]
    return [f"{kind}{i}_{e}" for e in range(width)]


def _indent(stmts: str, pad: str) -> str:
    lines = [ln for ln in stmts.strip("\n").splitlines()]
    return "\n".join(pad + ln for ln in lines) if lines else pad + "pass"


def python_methods(kernel: Kernel, in_widths, out_widths):
    """``(outputs(self, t, *u), update(self, t, *u))`` running the kernel's statements.
    ``in_widths``/``out_widths``: the port widths (or just the number of ports, all scalar)."""
    if isinstance(in_widths, int):
        in_widths = [1] * in_widths
    if isinstance(out_widths, int):
        out_widths = [1] * out_widths
    key = (kernel.outputs, kernel.update, tuple(in_widths), tuple(out_widths),
           kernel.functions)
    hit = _METHODS.get(key)
    if hit is None:  # blocks with the same text share the functions (15 motors: one compile)
        if len(_METHODS) > 4096:
            _METHODS.clear()
        hit = _METHODS[key] = _python_methods(kernel, in_widths, out_widths)
    return hit


_METHODS: dict = {}


def _python_methods(kernel: Kernel, in_widths, out_widths):
    # a stateful block's outputs need none of its inputs: a direct call may leave them out
    # (a scalar then reads 0.0, as a block's own ``outputs(t, ref=0.0, ...)`` did; a vector
    # None, which its unpacking refuses)
    args = "self, t" + "".join(f", u{i}={'0.0' if w == 1 else 'None'}"
                               for i, w in enumerate(in_widths))

    def unpack(stmts):  # the vector inputs the statements read
        return "".join(f"    {', '.join(port_names('u', i, w))}, = u{i}.tolist()\n"
                       for i, w in enumerate(in_widths)
                       if w > 1 and re.search(rf"\bu{i}_\d", stmts))
    ys = []
    for i, w in enumerate(out_widths):
        names = port_names("y", i, w)
        ys.append(names[0] if w == 1 else f"_array(({', '.join(names)},))")
    ret = "".join(y + ", " for y in ys)
    src = (f"def outputs({args}):\n{unpack(kernel.outputs)}{_indent(kernel.outputs, '    ')}\n"
           f"    return ({ret})\n"
           f"def update({args}):\n{unpack(kernel.update)}{_indent(kernel.update, '    ')}\n")
    env: dict = {"math": math, "_array": np.array, "StopSimulation": StopSimulation}
    for f in kernel.functions:
        env[f.__name__] = f
    exec(compile(src, f"<kernel {id(kernel):x}>", "exec"), env)  # noqa: S102 - our own text
    return env["outputs"], env["update"]


class KernelBlock:
    """Mixin for a block that may describe itself by a kernel: the subclass sets the class
    attribute ``_KERNEL`` (every instance has that kernel) or implements ``_kernel()``
    (``None`` for an instance it cannot describe). ``kernel()`` gives it;
    ``kernel_methods()`` gives the bound ``outputs``/``update`` that run its statements,
    which the block's own methods and the engine's interpreted loop both call (a block used
    outside a diagram gets its declared port widths). The block's ``outputs`` runs the
    kernel's (an instance without a kernel: the next class's ``outputs``); a block whose
    kernel has ``update`` statements derives from :class:`KernelStateBlock` instead.

    The kernel and its methods are made once and kept until the block's next ``setup`` (a
    subclass's own ``setup`` is wrapped to drop them when it returns): the text follows the
    parameters, the port widths and what ``setup`` computed, all of which are fixed from one
    ``setup`` to the next, and a block called directly every step (an exported FMU's
    ``doStep``) does not write its text again each time."""

    _KERNEL: Kernel | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("setup")
        if own is not None and not getattr(own, "_drops_kernel", False):
            cls.setup = _dropping_kernel(own)

    def setup(self) -> None:  # (for a subclass without a setup of its own)
        super().setup()
        self.__dict__.pop("_kernel_made", None)

    setup._drops_kernel = True

    def _kernel(self) -> Kernel | None:
        return self._KERNEL

    def kernel(self) -> Kernel | None:
        made = self.__dict__.get("_kernel_made")
        if made is None:
            made = self.__dict__["_kernel_made"] = [self._kernel(), None]
        return made[0]

    def port_widths(self) -> tuple[list[int], list[int]]:
        """The resolved port widths (declared ones for a block used outside a diagram)."""
        iw = list(self.in_widths) or [self._static_width(p) or 1 for p in self.in_ports]
        ow = list(self.out_widths) or [self._static_width(p) or 1 for p in self.out_ports]
        return iw, ow

    def kernel_methods(self):
        k = self.kernel()
        if k is None:
            return None
        made = self.__dict__["_kernel_made"]
        if made[1] is None:
            o, u = python_methods(k, *self.port_widths())
            made[1] = (o.__get__(self), u.__get__(self))
        return made[1]

    def outputs(self, t, *u):
        km = self.kernel_methods()
        if km is None:
            return super().outputs(t, *u)  # type: ignore[misc] - the block class's
        return km[0](t, *u)


class KernelStateBlock(KernelBlock):
    """A :class:`KernelBlock` whose kernel has ``update`` statements: its ``update`` runs them.
    (A class of its own: a block that has an ``update`` is stateful, ``Block.has_update``.)"""

    def update(self, t, *u) -> None:
        self.kernel_methods()[1](t, *u)


def _dropping_kernel(setup):
    """``setup`` followed by dropping the kernel and methods made before it returned."""
    @functools.wraps(setup)
    def wrapped(self, *args, **kwargs):
        try:
            return setup(self, *args, **kwargs)
        finally:
            self.__dict__.pop("_kernel_made", None)

    wrapped._drops_kernel = True
    return wrapped
