"""Block kernels: one text of a block's arithmetic, run by Python and compiled by the engine.

A block with scalar ports may describe its behaviour as a :class:`Kernel`: a few Python
statements in plain float arithmetic over

``t``             the time,
``u0, u1, ...``   its inputs (floats, in port order),
``y0, y1, ...``   its outputs (the ``outputs`` statements assign every one of them),
``self.NAME``     its parameters and the attributes that ``setup`` computed (read only), and
                  the state attributes listed in ``state`` (floats the ``update`` statements
                  assign),

and calls of the ``functions`` it lists (module-level functions in plain float arithmetic that
call only :mod:`math` and each other). :func:`python_methods` turns the statements into the
block's ``outputs``/``update`` (the interpreted path runs exactly this text); the engine's
compiled path (:mod:`legcosim.runner.compiled`) renames ``self.NAME`` to locals of one
generated loop and compiles it with numba. Both execute the same IEEE operations in the same
order, so the traces are bit-identical.

Blocks know nothing of the engine: a kernel is a description, not a compiled object.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable

_SELF = re.compile(r"\bself\.([A-Za-z_]\w*)")


@dataclass(frozen=True)
class Kernel:
    """The arithmetic of a block with scalar ports (see the module docstring)."""

    outputs: str = ""
    update: str = ""
    state: tuple[str, ...] = ()
    functions: tuple[Callable, ...] = ()

    def names(self) -> list[str]:
        """Every ``self.NAME`` the statements use, in order of first use."""
        seen: dict[str, None] = {}
        for m in _SELF.finditer(self.outputs + "\n" + self.update):
            seen.setdefault(m.group(1), None)
        return list(seen)


def _indent(stmts: str, pad: str) -> str:
    lines = [ln for ln in stmts.strip("\n").splitlines()]
    return "\n".join(pad + ln for ln in lines) if lines else pad + "pass"


def python_methods(kernel: Kernel, n_in: int, n_out: int):
    """``(outputs(self, t, *u), update(self, t, *u))`` running the kernel's statements."""
    us = ", ".join(f"u{i}" for i in range(n_in))
    ys = "".join(f"y{i}, " for i in range(n_out))
    args = "self, t" + (", " + us if us else "")
    src = (f"def outputs({args}):\n{_indent(kernel.outputs, '    ')}\n    return ({ys})\n"
           f"def update({args}):\n{_indent(kernel.update, '    ')}\n")
    env: dict = {"math": math}
    for f in kernel.functions:
        env[f.__name__] = f
    exec(compile(src, f"<kernel {id(kernel):x}>", "exec"), env)  # noqa: S102 - our own text
    return env["outputs"], env["update"]


class KernelBlock:
    """Mixin for a block that may describe itself by a kernel: the subclass sets the class
    attribute ``_KERNEL`` (every instance has that kernel) or implements ``_kernel()``
    (``None`` for an instance it cannot describe, e.g. one with vector ports).
    ``kernel()`` caches it; ``kernel_methods()`` gives the bound ``outputs``/``update`` that
    run its statements, which the block's own methods and the engine's interpreted loop both
    call."""

    _KERNEL: Kernel | None = None

    def _kernel(self) -> Kernel | None:
        return self._KERNEL

    def kernel(self) -> Kernel | None:
        return self._kernel()

    def kernel_methods(self):
        k = self.kernel()
        if k is None:
            return None
        d = self.__dict__
        key = (k.outputs, k.update)
        if d.get("_kernel_key") != key:
            o, u = python_methods(k, len(self.in_ports), len(self.out_ports))
            d["_kernel_fns"], d["_kernel_key"] = (o.__get__(self), u.__get__(self)), key
        return d["_kernel_fns"]
