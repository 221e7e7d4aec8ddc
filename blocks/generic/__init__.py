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

Every block here is in the block form of ``blocks.kernel``: its behaviour is a module-level
``outputs(p, s, u, y, t)`` (and, with state, ``update(p, s, u, t)``) over float arrays, one
function per block type for every width and shape (vector and matrix parameters are flattened
into ``p`` with their sizes; the functions loop over ``len(u)``/``len(y)``), so the compiled
engine compiles every one of them. Each block's ``pack`` states what ``p`` and ``s`` hold.

The blocks live in one module per family (``sources``, ``arithmetic``, ``routing``, ``memory``,
``pid``, ``linear``, ``sinks``); this package re-exports them all, and the import order below is
the order in which ``legcosim blocks`` lists them.
"""
from __future__ import annotations

from .sources import Clock, Constant, Ramp, Sine, Step
from .arithmetic import Gain, Product, Saturation, Sum
from .routing import Demux, Index, Mux
from .memory import ZOH, Integrator, UnitDelay
from .pid import PID
from .linear import DiscreteStateSpace, StateSpace, TransferFunction
from .sinks import Logger

__all__ = [
    "Constant", "Step", "Ramp", "Sine", "Clock", "Gain", "Sum", "Product", "Saturation", "Mux",
    "Demux", "Index", "UnitDelay", "Integrator", "ZOH", "PID", "StateSpace",
    "DiscreteStateSpace", "TransferFunction", "Logger",
]
