"""The ``fmu`` block in the compiled engine (a mixin of :class:`~.block.FMUBlock`).

An FMU block that is not isolated, has Float64 ports only (scalar or vector) and no direct
feedthrough describes itself by the kernel ``Kernel(fmu_outputs, fmu_update, native=True)``
of :mod:`.nbcalls`: ``fmu_outputs`` reads the output buffer, ``fmu_update`` writes the inputs
into the input buffer and calls set / doStep / get through the FMU's C function pointers --
the calls of :meth:`FMUBlock.update`, with the same arguments (the time ``k * h`` of the loop,
the block's ``dt``), so the traces are bit-identical to the interpreted path. What the FMU is
(addresses of the functions, the instance, the value references, the buffers, the FMI 3.0
out-flags; the counts, ``dt``, ``noSetFMUStatePriorToCurrentPoint``) is the block's
parameter array ``p`` (:meth:`CompiledFMU.pack`, after ``setup``), never a constant of the
cached machine code. The kernel is native: only the compiled engine calls it; the
interpreted engine calls the block's own methods.

Everything but the plain step goes back to Python: a status the interpreted path does not
simply accept (Discard, Error, Fatal; the FMU's request to stop; a non-finite output) makes
the kernel store its escape code in the state array and raise
:class:`~legcosim.blocks.kernel.Escape`, and :meth:`CompiledFMU.escaped` finishes that call
as :meth:`FMUBlock.update` would (the same exception and message, the same stop request).
While the block has work that only Python does (finishing initialization at the first
``outputs``, a pending failure or stop, no instance) the flag ``s[NEEDS_PY]`` is set and the
block's Python methods run its calls; the Python side keeps that flag current
(:meth:`CompiledFMU._sync_flag`). The FMU's log messages reach the block's log as before (its
C callbacks are called from the loop). This module does not import numba.

Layouts: :mod:`.layout` (``p`` as :data:`P_NAMES`, ``s`` as :data:`S_NAMES`; the same
numbers in :mod:`.nbcalls`, which checks them when imported).
"""
from __future__ import annotations

from legcosim.blocks.kernel import Kernel

from .errors import FMUError
from .layout import (VERSION, NVR_IN, N_IN, NVR_OUT, N_OUT, DT, NOSET, NEEDS_PY, CODE,
                     STEPPED, SET, STEP, GET, EXACT, P_NAMES, S_NAMES)

__all__ = ["CompiledFMU", "KERNEL", "P_NAMES", "S_NAMES"]

def _nbcalls():
    from . import nbcalls

    return nbcalls


class _FMUKernel(Kernel):
    """``Kernel(nbcalls.fmu_outputs, nbcalls.fmu_update, native=True)``, whose functions
    import :mod:`.nbcalls` (and numba) when the compiled engine first reads them: a run with
    ``engine="python"`` or a block that is only built imports no numba."""

    native = True

    def __init__(self):  # (the fields are the properties below)
        pass

    outputs = property(lambda self: _nbcalls().fmu_outputs)
    update = property(lambda self: _nbcalls().fmu_update)
    __eq__ = object.__eq__
    __hash__ = object.__hash__

    def __repr__(self) -> str:
        return "Kernel(fmu_outputs, fmu_update, native=True)  # legcosim.runner.fmu.nbcalls"


KERNEL = _FMUKernel()


class CompiledFMU:
    """Methods of :class:`FMUBlock` for the compiled engine."""

    def why_not_compiled(self) -> str | None:
        """``None`` when the block can run in the compiled loop, else why not."""
        if getattr(self, "isolated", None) is not None:
            return "it runs isolated in a worker process"
        if self._typed:
            return "it has ports of other types than Float64"
        if self._direct:
            return "its outputs depend directly on its inputs"
        return self._inexact()

    def kernel(self) -> Kernel | None:
        return KERNEL if self.why_not_compiled() is None else None

    def _addresses(self) -> dict[int, int]:
        """Index in ``p`` -> address, for the set-up instance (empty without one)."""
        if self._slave is None or self._native is None:
            return {}
        return {P_NAMES.index(k): a for k, a in self._native.addresses().items()}

    def _inexact(self) -> str | None:
        """Why an address of the instance cannot be in ``p`` (a double), or None."""
        for k, a in self._addresses().items():
            if not 0 <= a < EXACT:
                return f"the address of its {P_NAMES[k]} ({a:#x}) is not exact as a double"
        return None

    def pack(self):
        """``p`` (:data:`P_NAMES`: the addresses, counts, ``dt`` and doStep's
        noSetFMUStatePriorToCurrentPoint of the set-up instance, as the Python step passes
        them) and ``s`` (:data:`S_NAMES`). Without an instance the addresses are 0 and the
        kernel hands every call to Python. Refuses an address not exact as a double."""
        p = [0.0] * len(P_NAMES)
        p[VERSION] = float(self.fmi_version)
        p[DT] = float(self.dt)
        p[NOSET] = 1.0
        bad = self._inexact()
        if bad is not None:
            raise FMUError(f"FMU block '{self.name}': {bad}", "pack")
        for k, a in self._addresses().items():
            p[k] = float(a)
        c = self._native
        if self._slave is not None and c is not None:
            p[NVR_IN], p[N_IN], p[NVR_OUT], p[N_OUT] = c.nvr_in, c.nin, c.nvr_out, c.nout
            p[DT] = c.dt_c.value                     # doStep's communicationStepSize
            p[NOSET] = float(int(c.step_tail[0].value))
        return p, [1.0 if self._needs_python() else 0.0, 0.0, 0.0]

    def _needs_python(self) -> bool:
        """True while the next call needs the block's Python methods: initialization to
        finish at the first ``outputs``, a failure or stop request pending, no instance."""
        return bool(self._pending or self._slave is None or self._failed
                    or self._native is None)

    def _sync_flag(self) -> None:
        """Keep ``s[NEEDS_PY]`` current (called wherever :meth:`_needs_python` may change)."""
        a = self.__dict__.get("_arrays")
        if a is not None and a[1].size > NEEDS_PY:
            a[1][NEEDS_PY] = 1.0 if self._needs_python() else 0.0

    def _take_outputs(self, stage: int = 0) -> None:
        """After compiled steps the output buffer is newer than the Python copy ``_y`` (what
        ``outputs`` returns): bring it up to date (not from a get that failed)."""
        a = self.__dict__.get("_arrays")
        if a is not None and a[1].size > STEPPED and a[1][STEPPED] != 0.0:
            a[1][STEPPED] = 0.0
            if stage != GET and self._native is not None:
                self._convert_outputs()

    def escaped(self, phase: int, t, *u):
        """Finish the call the kernel handed back (phase 0: ``outputs``, returning them; 1:
        ``update``) as the Python method would: with escape code 0 the whole call, else the
        rest of the update after the compiled FMI calls (:meth:`_resume`)."""
        s = self.state
        code = int(s[CODE])
        s[CODE] = 0.0
        try:
            self._take_outputs(code // 16)
            if phase == 0:
                return self.outputs(t, *u)
            if code == 0:
                return self.update(t, *u)
            return self._resume(code, t, *u)
        finally:
            self._sync_flag()

    def _resume(self, code: int, t, *u) -> None:
        """Finish the update at ``t`` that the kernel left with escape ``code``
        (``16 * stage + status``), as :meth:`FMUBlock.update` goes on after that call."""
        stage, st = divmod(int(code), 16)
        if stage == SET:
            raise self._fail(self._names[0], st,
                             detail=f" for inputs {self._input_text(u)} at t={t!r}")
        if stage == STEP:
            self._step_status(t, st)
            if self._stop is not None:
                return
            st = self._f_get(*self._get_args)
            stage = GET
        if stage == GET and st > 1:
            raise self._fail(self._names[2], st, detail=f" after the step from t={t!r}")
        self._convert_outputs()
        x = sum(self._out_mv)
        if x - x != 0.0:
            bad = self._nonfinite(t + self.dt, f"read after {self._names[1]}(t={t!r}, "
                                  f"dt={self.dt!r})")
            if bad is not None:  # raised by the next outputs(), at the time it belongs to
                self._pend_bad(bad)
