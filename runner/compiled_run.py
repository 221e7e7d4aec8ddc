"""Running a prepared compiled loop (:func:`.compiled.prepare`) chunk by chunk.

:func:`step_function` gives the engine a function with the interpreted loop's interface
that runs the compiled loop over a chunk of ticks, hands a run over to the interpreted loop
where blocks need Python (:mod:`.handover`) and replays a failing chunk with the interpreted
loop so that the failure is reported exactly as that loop reports it; :func:`write_back`
gives the blocks their state at the end. The state moves between the two loops through
:func:`to_values` / :func:`from_values` / :func:`read_state`.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from . import codegen
from .compiled import Prepared

__all__ = ["step_function", "write_back", "to_values", "from_values", "read_state",
           "give_state"]


def to_values(prep: Prepared, v: list) -> None:
    """The held outputs ``V`` into the interpreted loop's value list (arrays for vectors)."""
    a = 0
    for i, w in enumerate(prep.widths):
        v[i] = float(prep.V[a]) if w == 1 else prep.V[a:a + w].copy()
        a += w


def from_values(prep: Prepared, v: list) -> None:
    """The interpreted loop's values back into ``V``."""
    a = 0
    for i, w in enumerate(prep.widths):
        prep.V[a:a + w] = np.asarray(v[i], dtype=float).reshape(-1)
        a += w


def read_state(system, prep: Prepared) -> None:
    """The blocks' kernel state into ``X`` (after the interpreted loop ran a chunk)."""
    for i, (n, name) in enumerate(prep.state):
        prep.X[i] = float(getattr(system.blocks[n], name))


def give_state(system, prep: Prepared) -> None:
    """``X`` into the blocks' kernel state attributes (before the interpreted loop runs)."""
    for i, (n, name) in enumerate(prep.state):
        setattr(system.blocks[n], name, float(prep.X[i]))


def step_function(system, prep: Prepared, log_every: int, replay: Callable | None = None):
    """A function with the interpreted loop's interface, ``fn(k0, k1, N, v, T, j) -> j``,
    running the compiled loop. Blocks that escape or need Python for some ticks go through
    :mod:`.handover`.

    A chunk in which anything goes wrong (a non-finite output, an exception such as a
    monitor's ``StopSimulation``, a division by zero) is replayed from its start by
    ``replay``, the interpreted loop of the same schedule: the state at the chunk's start is
    given back to the blocks (an FMU's by fmiSetFMUstate, saved at the chunk's start), and
    the same operations reach the same tick, so the failure is reported exactly as the
    interpreted loop reports it (block, port, time, exception and traceback), from the
    failing tick when the loop knows it (it runs up to it again). Without ``replay``, or
    with a block that cannot set its state back (an FMU without canGetAndSetFMUstate), it
    fails at the tick instead: a non-finite output as the interpreted loop reports it, an
    exception naming the block that raised (a monitor's message from its state)."""
    h = float(system.step)
    loop, P, Q, X, V = prep.loop, prep.P, prep.Q, prep.X, prep.V
    W = np.zeros(3, dtype=np.int64)
    order = prep.comp["order"]
    hand = None
    if any(hasattr(system.blocks[n], "needs_python") or hasattr(system.blocks[n],
                                                                  "resume_update")
           for n in order):
        from .handover import Handover

        hand = prep.hand = Handover(system, prep, interp=replay)
        if not hand.can_rewind():
            replay = None

    def fn(k0, k1, N, v, T, j):
        if hand is not None:
            k0, j = hand.before(k0, k1, N, v, T, j)
            if k0 >= k1:
                return j
            if replay is not None:
                hand.save()
        X0, V0 = (X.copy(), V.copy()) if replay is not None else (None, None)
        try:
            j2, k, status, where, code = loop(k0, k1, N, h, P, Q, X, V, T, j, log_every, W)
        except Exception as e:  # noqa: BLE001 - a kernel function raised (numba unwound)
            if replay is None:  # at the tick, block and row the loop wrote into W
                raise codegen.Fail(int(W[0]), int(W[1]), int(W[2]), e) from e
            status = 5
        if status == 0:
            return j2
        if status == 3:
            return hand.escaped(k, where, code, k1, N, v, T, j2)
        if replay is None:
            to_values(prep, v)
            if status == 2:
                raise codegen.Fail(k, -1, j2, codegen.NonFinite(k))
            write_back(system, prep)  # a monitor's message comes from its state
            blk = system.blocks[order[where]]
            from legcosim.blocks.base import StopSimulation

            exc = StopSimulation() if blk.kind == "sink" else RuntimeError(
                "raised in the compiled loop (run with engine python for the exception)")
            raise codegen.Fail(k, where, j2, exc)
        X[:] = X0
        V[:] = V0
        if hand is not None:
            hand.rewind()
        if status == 5:
            k = int(W[0])  # the tick of the exception
        if k0 < k:  # the failing tick is known: compiled up to it
            j3, k3, status3, _w, _c = loop(k0, k, N, h, P, Q, X, V, T, j, log_every, W)
            if status3 == 0 and k3 == k:
                k0, j = k, j3
                if hand is not None:
                    hand.sync()
            else:  # (cannot happen: the same ticks again) the whole chunk, interpreted
                X[:], V[:] = X0, V0
                if hand is not None:
                    hand.rewind()
        write_back(system, prep)
        to_values(prep, v)
        try:
            return replay(k0, k1, N, v, T, j)
        finally:  # the loop did not fail in Python after all: continue compiled from here
            read_state(system, prep)
            from_values(prep, v)

    return fn


def write_back(system, prep: Prepared) -> None:
    """Give the blocks their state after a compiled run (``pid.integral`` and the like)."""
    if prep.hand is not None:
        prep.hand.drop()
    if not prep.handed:  # (else the interpreted loop ran last: the blocks have it)
        give_state(system, prep)


