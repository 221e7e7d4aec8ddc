"""Block kernels: a block's behaviour as plain Python functions over float64 arrays.

A block describes its arithmetic by a :class:`Kernel` of two module-level functions::

    outputs(p, s, u, y, t)   write the outputs into y
    update(p, s, u, t)       advance the state s in place over one sample period

over 1-D float64 arrays and the time ``t``:

``p``  the block's parameters and the constants its ``setup`` computed, made by its
       :meth:`KernelBlock.pack` (numbers only: flags are 1.0/0.0, sizes small floats);
``s``  its state (``pack`` gives the initial values; the functions change it in place);
``u``  the elements of its inputs, port after port (a vector port: its elements in order);
``y``  the elements of its outputs, likewise (``outputs`` writes every one of them).

The interpreted engine calls these functions as they are (``p``, ``s`` are numpy arrays, so
arithmetic follows numpy: ``x / 0.0`` is ``inf``, which fails the run at that tick naming the
output). The compiled engine compiles the same functions with numba, once per function and
cached on disk (:mod:`legcosim.runner.engine.jit`), and calls them from one generic loop, so a new
diagram compiles nothing. Both run the same IEEE operations in the same order: the traces are
bit-identical. What a kernel function may use: numbers, the four arrays, loops and
branches, :mod:`math`, module-level functions that follow the same rules (compiled with it),
and ``raise StopSimulation`` (a monitor ending the run; the block's ``failure()`` states the
reason from its state). A function numba cannot compile runs interpreted, and the run says
which block and why.

Blocks know nothing of the engine: a kernel is a description, not a compiled object.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np


class Escape(Exception):
    """Raised by a kernel function that hands this one call back to Python: the engine then
    calls the block's ``escaped(phase, t, *u)`` (phase 0: outputs, whose return values are
    the outputs; 1: update), which finishes the call as the block's Python methods would
    (an FMU's status that needs its log, its initialization at the first outputs), and goes
    on compiled with the next block."""


@dataclass(frozen=True)
class Kernel:
    """The arithmetic of a block: ``outputs(p, s, u, y, t)`` and (a stateful block)
    ``update(p, s, u, t)``, module-level functions (see the module docstring)."""

    outputs: Callable | None = None
    update: Callable | None = None
    native: bool = False  # its functions call native code: compiled only (the Python walker
    #                       calls the block's own methods instead)

    def __deepcopy__(self, memo):  # immutable: a copy of a block shares its kernel
        return self


def offsets(widths) -> list[int]:
    """The start of each port's elements in ``u`` (or ``y``), and the total at the end:
    ``offsets([1, 2, 1]) == [0, 1, 3, 4]``."""
    out = [0]
    for w in widths:
        out.append(out[-1] + int(w))
    return out


def as_elements(values, widths) -> np.ndarray:
    """Port values (floats, arrays; a missing trailing one reads 0) as one float64 array."""
    a = np.zeros(sum(widths))
    i = 0
    for k, w in enumerate(widths):
        if k < len(values) and values[k] is not None:
            a[i:i + w] = np.asarray(values[k], dtype=float).reshape(-1)
        i += w
    return a


def as_ports(y: np.ndarray, widths) -> tuple:
    """One float64 array of elements as port values: a float for width 1, else a copy."""
    out, i = [], 0
    for w in widths:
        out.append(float(y[i]) if w == 1 else y[i:i + w].copy())
        i += w
    return tuple(out)


class KernelBlock:
    """Mixin for a block that describes itself by a kernel: the class sets ``KERNEL`` (or an
    instance's ``kernel()`` returns one, ``None`` where it has none) and implements ``pack()``.

    The block's ``outputs(t, *u)`` (and, :class:`KernelStateBlock`, ``update(t, *u)``) run
    the kernel's functions on the block's own arrays, so a block called directly behaves as
    in a diagram. The arrays are made by ``pack`` after each ``setup`` and kept; the engine
    may rebind them to views of its own arrays (:meth:`bind`), so that ``failure()`` and
    the like read the state the run left."""

    KERNEL: ClassVar[Kernel | None] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("setup")
        if own is not None and not getattr(own, "_drops_arrays", False):
            cls.setup = _dropping_arrays(own)

    def setup(self) -> None:  # (for a subclass without a setup of its own)
        super().setup()
        self.__dict__.pop("_arrays", None)

    setup._drops_arrays = True

    def kernel(self) -> Kernel | None:
        return self.KERNEL

    def pack(self) -> tuple:
        """``(p, s)``: the parameters and the initial state as sequences of numbers (after
        ``setup``)."""
        return (), ()

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(p, s)`` as float64 arrays, made by ``pack`` once per ``setup``."""
        a = self.__dict__.get("_arrays")
        if a is None:
            p, s = self.pack()
            a = self.__dict__["_arrays"] = (np.array(p, dtype=np.float64).reshape(-1),
                                            np.array(s, dtype=np.float64).reshape(-1))
        return a

    def bind(self, p: np.ndarray, s: np.ndarray) -> None:
        """Use ``p``, ``s`` (views the engine owns, holding this block's values) as the
        block's arrays from now on."""
        self.__dict__["_arrays"] = (p, s)

    @property
    def state(self) -> np.ndarray:
        """The state array ``s`` (live: what the last run left)."""
        return self.arrays()[1]

    def port_widths(self) -> tuple[list[int], list[int]]:
        """The resolved port widths (declared ones for a block used outside a diagram)."""
        iw = list(self.in_widths) or [self._static_width(p) or 1 for p in self.in_ports]
        ow = list(self.out_widths) or [self._static_width(p) or 1 for p in self.out_ports]
        return iw, ow

    def escaped(self, phase: int, t, *u):
        """Finish a call that the kernel handed back (:class:`Escape`); the default runs the
        block's Python method again."""
        return self.outputs(t, *u) if phase == 0 else self.update(t, *u)

    def outputs(self, t, *u):
        k = self.kernel()
        if k is None or k.outputs is None or k.native:
            return super().outputs(t, *u)  # type: ignore[misc] - the block class's
        p, s = self.arrays()
        iw, ow = self.port_widths()
        y = np.zeros(sum(ow))
        k.outputs(p, s, as_elements(u, iw), y, t)
        return as_ports(y, ow)


class KernelStateBlock(KernelBlock):
    """A :class:`KernelBlock` whose kernel has an ``update``: its ``update`` runs it.
    (A class of its own: a block that has an ``update`` is stateful, ``Block.has_update``.)"""

    def update(self, t, *u) -> None:
        k = self.kernel()
        if k is None or k.update is None or k.native:
            return super().update(t, *u)  # type: ignore[misc]
        p, s = self.arrays()
        k.update(p, s, as_elements(u, self.port_widths()[0]), t)


def _dropping_arrays(setup):
    """``setup`` followed by dropping the arrays made before it returned."""
    @functools.wraps(setup)
    def wrapped(self, *args, **kwargs):
        try:
            return setup(self, *args, **kwargs)
        finally:
            self.__dict__.pop("_arrays", None)

    wrapped._drops_arrays = True
    return wrapped
