"""Handing a run between the compiled step loop and the interpreted one, at a tick.

Some blocks of a compiled loop have work that only their Python code does (the ``fmu``
block: finishing initialization at its first ``outputs``, a failure or a stop request of the
FMU; :mod:`legcosim.runner.fmu.compiled`). They say so in two ways:

* ``needs_python()`` true before a tick: that tick runs in the interpreted loop
  (:mod:`.codegen`), then the compiled loop takes over again;
* an *escape* in their compiled ``update`` (``escape = code``): the compiled loop stops in
  that update; here the block's ``resume_update(code, t, *u)`` finishes it as its Python
  ``update`` would (raising the same exception, or asking to stop), the updates of the blocks
  after it in the schedule run as the interpreted loop runs them, and the run goes on in the
  interpreted loop to its end.

A failure in the compiled loop that is not theirs (an exception in a kernel, a non-finite
output, a monitor stopping the run) is replayed from the chunk's start by the interpreted
loop, to report it exactly as that loop does, when every such block can set its state back
(:meth:`Handover.can_rewind`: an FMU's fmiGetFMUstate / fmiSetFMUstate, saved at each chunk's
start); otherwise it is reported at the tick the compiled loop reached.

Either way the state moves with the run: the kernel state (``X``) and held outputs (``V``) of
the compiled loop become block attributes and the value list ``v`` of the interpreted loop
(and back), and every block with ``sync_from_compiled()`` brings its Python-side copies up to
date. A failure raises :class:`.codegen.Fail` with the tick, the block's schedule index and
the trace row, as the interpreted loop does, so the run's result and message are the same.
"""
from __future__ import annotations

from . import codegen, compiled_run

__all__ = ["Handover"]


class Handover:
    """The hand-over state of one compiled run (``prep``: :class:`.compiled.Prepared`)."""

    def __init__(self, system, prep, interp=None):
        """``interp``: the interpreted loop of the same schedule, if the caller has it."""
        self.system, self.prep = system, prep
        order = prep.comp["order"]
        self.python_blocks = [system.blocks[n] for n in order
                              if hasattr(system.blocks[n], "needs_python")]
        self._synced = [system.blocks[n] for n in order
                        if hasattr(system.blocks[n], "sync_from_compiled")]
        self.in_python = False   # the interpreted side holds the state now
        self.for_good = False    # after an escape: interpreted to the end
        self._interp = interp

    def interp(self):
        if self._interp is None:
            p = self.prep
            self._interp = codegen.generate(self.system, p.comp, p.cols, p.label)[0]
        return self._interp

    def can_rewind(self) -> bool:
        """Whether every such block can save and restore its state (``can_rewind()``,
        ``save_state()``, ``restore_state()``, ``drop_state()``: an FMU with
        canGetAndSetFMUstate), so that a failing chunk can be replayed from its start."""
        return all(getattr(b, "can_rewind", lambda: False)() for b in self.python_blocks)

    def save(self) -> None:
        """Save their states at the start of a compiled chunk."""
        for b in self.python_blocks:
            b.save_state()

    def rewind(self) -> None:
        """Set their states back to the chunk's start (for the interpreted replay)."""
        for b in self.python_blocks:
            b.restore_state()

    def sync(self) -> None:
        """The compiled loop ran on: bring the blocks' Python-side copies up to date."""
        for b in self._synced:
            b.sync_from_compiled()

    def drop(self) -> None:
        """Free the saved states (the run is over)."""
        for b in self.python_blocks:
            drop = getattr(b, "drop_state", None)
            if drop is not None:
                drop()

    def to_python(self, v) -> None:
        p = self.prep
        if not self.in_python:
            compiled_run.give_state(self.system, p)
            compiled_run.to_values(p, v)
            self.sync()
        self.in_python = p.handed = True

    def to_compiled(self, v) -> None:
        p = self.prep
        if self.in_python:
            compiled_run.read_state(self.system, p)
            compiled_run.from_values(p, v)
        self.in_python = p.handed = False

    def before(self, k0, k1, N, v, T, j):
        """Run the ticks from ``k0`` that need Python; return ``(k, j)``: the compiled loop
        goes on from ``k`` (``k >= k1``: nothing left in this chunk)."""
        if self.for_good:
            return k1, self.interp()(k0, k1, N, v, T, j)
        while k0 < k1 and any(b.needs_python() for b in self.python_blocks):
            self.to_python(v)
            j = self.interp()(k0, k0 + 1, N, v, T, j)
            k0 += 1
        if k0 < k1:
            self.to_compiled(v)
        return k0, j

    def escaped(self, k, where, code, k1, N, v, T, j):
        """The compiled loop stopped in the update of block ``where`` (schedule index) at
        tick ``k`` with escape ``code``: finish the tick and the chunk interpreted."""
        self.to_python(v)
        self.for_good = True
        comp, blocks = self.prep.comp, self.system.blocks
        order, period = comp["order"], comp["period"]
        t = k * self.system.step
        for bi in range(where, len(order)):
            n = order[bi]
            blk = blocks[n]
            if bi > where and (not type(blk).has_update() or k % period[n] != 0):
                continue
            args = _inputs(comp, self.prep.slot, n, len(blk.in_ports), v)
            try:
                if bi == where:
                    blk.resume_update(code, t, *args)
                else:
                    km = blk.kernel_methods() if hasattr(blk, "kernel_methods") else None
                    (km[1] if km else blk.update)(t, *args)
            except BaseException as e:
                raise codegen.Fail(k, bi, j, e) from e
        if k + 1 < k1:
            j = self.interp()(k + 1, k1, N, v, T, j)
        return j


def _inputs(comp, slot, n, n_in, v) -> list:
    """The inputs of block ``n`` from the value list, as the interpreted loop passes them."""
    out = []
    for pi in range(n_in):
        _ci, s, si = comp["driver"][(n, pi)]
        x = v[slot[(s.block, si)]]
        if s.sel is not None:
            x = float(x[s.sel]) if isinstance(s.sel, int) else x[s.sel]
        out.append(x)
    return out
