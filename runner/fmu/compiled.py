"""The ``fmu`` block in the compiled step loop (a mixin of :class:`~.block.FMUBlock`).

An FMU block with Float64 scalar ports, not isolated and without direct feedthrough describes
itself to :mod:`legcosim.runner.compiled` by a kernel whose statements call the FMU through
its C function pointers (:mod:`.nbcalls`): ``outputs`` reads the output buffer, ``update``
writes the inputs into the input buffer and calls set / doStep / get -- the calls of
:meth:`FMUBlock.update`, with the same arguments (the time ``k * h`` of the loop, the block's
``dt``), so the traces are bit-identical to the interpreted path. Every address (functions,
instance, value references, buffers, FMI 3.0 out-flags) is an integer attribute that the loop
reads at run time (``ints``), never a constant of the cached machine code.

Everything but the plain step goes back to Python: a status the interpreted path does not
simply accept (Discard, Error, Fatal; the FMU's request to stop; a non-finite output) makes the
kernel *escape* (``escape = code``, :mod:`.nbcalls`), and :meth:`CompiledFMU.resume_update`
finishes that update as :meth:`FMUBlock.update` would (the same exception and message, the same
stop request); the run then goes on in the interpreted loop. While the block has work that
only Python does (finishing initialization at the first ``outputs``, a pending failure or stop)
:meth:`CompiledFMU.needs_python` says so and the engine runs those ticks interpreted. The
FMU's log messages reach the block's log as before (its C callbacks are called from the
loop). This module does not import numba; the generated loop imports :mod:`.nbcalls`.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

from legcosim.blocks.kernel import Kernel, port_names

__all__ = ["CompiledFMU", "NativeKernel"]

_NBCALLS = "legcosim.runner.fmu.nbcalls"
_SET, _STEP, _GET = 1, 2, 3  # as in .nbcalls (kept free of a numba import)


@dataclass(frozen=True)
class NativeKernel(Kernel):
    """A kernel that calls native code: ``ints`` are attributes holding integers (addresses,
    sizes) the compiled loop reads at run time, ``imports`` ``(module, names)`` of the
    numba-callable functions its statements call, ``escapes``: its ``update`` may assign
    ``escape`` a nonzero code, on which the loop stops and the block's ``resume_update`` runs
    (see :mod:`legcosim.runner.compiled`). It has no Python form: on the interpreted path the
    block runs its own methods."""

    ints: tuple[str, ...] = ()
    imports: tuple[tuple[str, tuple[str, ...]], ...] = ()
    escapes: bool = False


_ADDR = ("set", "step", "get", "instance", "in_vr", "out_vr", "in_buf", "out_buf")


class CompiledFMU:
    """Methods of :class:`FMUBlock` for the compiled step loop."""

    def why_not_compiled(self) -> str | None:
        """``None`` when the block can run in the compiled loop, else why not."""
        if getattr(self, "isolated", None) is not None:
            return "it runs isolated in a worker process"
        if self._typed:
            return "it has ports of other types than Float64"
        if self._direct:
            return "its outputs depend directly on its inputs"
        return None

    def kernel(self) -> NativeKernel | None:
        if self.why_not_compiled() is not None:
            return None
        v = self.fmi_version
        # the element names of the compiled loop: u0 for a scalar port, u1_0, u1_1, ... for
        # the elements of a vector port; the buffers hold the values in port order
        ins = [x for i, g in enumerate(self._in_groups) for x in port_names("u", i, g.width)]
        outs = [x for i, g in enumerate(self._out_groups) for x in port_names("y", i, g.width)]
        nvr_in = sum(len(g.variables) for g in self._in_groups)
        nvr_out = sum(len(g.variables) for g in self._out_groups)
        outputs = "\n".join(f"{y} = fmu_peek(self._nc_out_buf, {i})" for i, y in enumerate(outs))
        upd = [f"fmu_poke(self._nc_in_buf, {i}, {u})" for i, u in enumerate(ins)]
        common = ("self._nc_set, self._nc_step, self._nc_get, self._nc_instance, "
                  "self._nc_in_vr, {nin}self._nc_in_buf, self._nc_out_vr, {nout}"
                  "self._nc_out_buf, t, self.dt, self._nc_noset")
        if v == 2:
            args = common.format(nin=f"{nvr_in}, ", nout=f"{nvr_out}, ")
            upd.append(f"escape = fmi2_update({args})")
        else:
            args = common.format(nin=f"{nvr_in}, {len(ins)}, ",
                                 nout=f"{nvr_out}, {len(outs)}, ")
            upd.append(f"escape = fmi3_update({args}, self._nc_ev, self._nc_term, "
                       "self._nc_early, self._nc_last)")
        ints = tuple(f"_nc_{a}" for a in _ADDR) + ("_nc_noset",) + (
            ("_nc_ev", "_nc_term", "_nc_early", "_nc_last") if v == 3 else ())
        return NativeKernel(outputs=outputs, update="\n".join(upd), ints=ints,
                            imports=((_NBCALLS, ("fmu_peek", "fmu_poke",
                                                 f"fmi{v}_update")),),
                            escapes=True)

    def _nc_addresses(self) -> dict:
        """The integers of the kernel for the set-up instance (cached per instance)."""
        c = self.native()
        cache = self.__dict__.get("_nc_cache")
        if cache is not None and cache[0] is c:
            return cache[1]
        a = c.addresses()
        d = {k: int(a[k]) for k in ("set", "step", "get", "instance", "in_buf", "out_buf")}
        d["in_vr"] = ctypes.addressof(c.in_vr)
        d["out_vr"] = ctypes.addressof(c.out_vr)
        if c.flags is not None:
            for k, f in zip(("ev", "term", "early", "last"), c.flags):
                d[k] = ctypes.addressof(f)
        # doStep's noSetFMUStatePriorToCurrentPoint: false for an FMU whose state the loop
        # may set back (a failing chunk is replayed from its start, see .handover)
        d["noset"] = 0 if self.can_rewind() else 1
        self.__dict__["_nc_cache"] = (c, d)
        return d

    def needs_python(self) -> bool:
        """True while the next tick needs the block's Python methods: initialization to
        finish at the first ``outputs``, a failure or stop request pending, no instance."""
        return bool(self._pending or self._slave is None or self._failed
                    or self._native is None)

    def can_rewind(self) -> bool:
        """Whether the FMU can save and restore its state (``canGetAndSetFMUstate``): the
        compiled loop then replays a failing chunk from its start with the interpreted one."""
        return bool(getattr(self.model_description.coSimulation, "canGetAndSetFMUstate",
                            False))

    def save_state(self) -> None:
        """fmiGetFMUstate now (at the start of a compiled chunk); the previous one is freed."""
        self.drop_state()
        s = self._slave
        name = "fmi2GetFMUstate" if self.fmi_version == 2 else "fmi3GetFMUState"
        self.__dict__["_nc_saved"] = (s, self._call(name, s.getFMUState))

    def restore_state(self) -> None:
        """fmiSetFMUstate back to the saved state, and read its outputs (the block's copy)."""
        s, state = self.__dict__["_nc_saved"]
        name = "fmi2SetFMUstate" if self.fmi_version == 2 else "fmi3SetFMUState"
        self._call(name, s.setFMUState, state)
        self._read_outputs()

    def drop_state(self) -> None:
        """Free the saved state (before the instance is freed)."""
        saved = self.__dict__.pop("_nc_saved", None)
        if saved is not None and saved[0] is self._slave and not self._fatal:
            try:
                saved[0].freeFMUState(saved[1])
            except Exception:  # noqa: BLE001 - the instance failed meanwhile: nothing to do
                pass

    def sync_from_compiled(self) -> None:
        """The compiled loop read the outputs into the buffer: make the Python-side copy
        (what ``outputs`` returns) current before the interpreted loop takes over."""
        if self._slave is not None and self._native is not None:
            self._convert_outputs()

    def resume_update(self, code: int, t, *u) -> None:
        """Finish the update at ``t`` that the compiled loop left with escape ``code``
        (``16 * stage + status``), as :meth:`FMUBlock.update` goes on after that call."""
        stage, st = divmod(int(code), 16)
        if stage == _SET:
            raise self._fail(self._names[0], st,
                             detail=f" for inputs {self._input_text(u)} at t={t!r}")
        if stage == _STEP:
            self._step_status(t, st)
            if self._stop is not None:
                return
            st = self._f_get(*self._get_args)
            stage = _GET
        if stage == _GET and st > 1:
            raise self._fail(self._names[2], st, detail=f" after the step from t={t!r}")
        self._convert_outputs()
        x = sum(self._out_mv)
        if x - x != 0.0:
            bad = self._nonfinite(t + self.dt, f"read after {self._names[1]}(t={t!r}, "
                                  f"dt={self.dt!r})")
            if bad is not None:  # raised by the next outputs(), at the time it belongs to
                self._bad = bad
                self._pending = True


def _address_property(key: str):
    return property(lambda self: self._nc_addresses()[key],
                    doc=f"the kernel's integer '{key}' (see CompiledFMU._nc_addresses)")


for _k in _ADDR + ("noset", "ev", "term", "early", "last"):
    setattr(CompiledFMU, f"_nc_{_k}", _address_property(_k))
del _k
