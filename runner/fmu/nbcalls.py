"""The ``fmu`` block's kernel: FMI calls from numba-compiled code through integer addresses.

:func:`fmu_outputs` and :func:`fmu_update` are the block's kernel functions
(:mod:`legcosim.blocks.kernel`: ``Kernel(fmu_outputs, fmu_update, native=True)``), one pair
for FMI 2.0 and 3.0 and for every FMU: they read what the FMU is -- the addresses of
``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` (FMI 3.0: ``fmi3SetFloat64``/``fmi3DoStep``/
``fmi3GetFloat64``), the instance pointer, the value-reference arrays, the value buffers and
(FMI 3.0) the doStep out-flags, the counts, ``dt``, ``noSetFMUStatePriorToCurrentPoint`` --
from the block's parameter array ``p`` (floats, exact below 2**53, converted by ``int``), so
the machine code compiled once and cached on disk holds no address. The intrinsics here turn
an integer into a typed pointer (LLVM ``inttoptr``) and call it with the C parameter types of
the FMI headers. They cannot run as Python: the interpreted engine calls the block's own
methods (:class:`legcosim.runner.fmu.block.FMUBlock`) instead.

``fmu_update`` is one ``update`` of the block's Float64 fast path: the inputs into the input
buffer, set (when there are inputs), ``doStep(t, dt)``, get the outputs. Whatever the
interpreted path does not simply accept -- a set/doStep/get status worse than Warning (FMI 3.0:
also ``terminateSimulation`` or ``earlyReturn``), a non-finite output -- is stored as an *escape
code* ``16 * stage + status`` in ``s`` (stage 1 set, 2 doStep, 3 get; stage 4: an output is
not finite) and handed back to Python by raising :class:`~legcosim.blocks.kernel.Escape`; the
block's ``escaped`` finishes that call as its Python ``update`` would
(:mod:`legcosim.runner.fmu.compiled`). While ``s[NEEDS_PY]`` is set (the block's Python side
keeps it: initialization to finish, a failure or a stop request pending, no instance) both
functions escape at once and the block's Python methods run the whole call.

Everything the compiled code depends on is in this file (the layouts of ``p`` and ``s`` too,
the same numbers as in :mod:`.compiled`, checked at import), so an edit here is a new compile.
This is the only module of the FMU code that imports numba; it is imported when the compiled
engine reads the kernel's functions.
"""
from __future__ import annotations

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from legcosim.blocks.kernel import Escape

from . import layout as _layout

__all__ = ["fmu_outputs", "fmu_update", "fmu_peek", "fmu_poke", "SET", "STEP", "GET",
           "NONFINITE"]

SET, STEP, GET, NONFINITE = 1, 2, 3, 4  # stages of an escape code (16 * stage + status)
# p: FMI version, set / doStep / get, instance, value references in / out, buffers in /
# out, value references and values in / out, dt, noSetFMUStatePriorToCurrentPoint, FMI 3.0
# doStep out-flags (eventHandlingNeeded, terminateSimulation, earlyReturn,
# lastSuccessfulTime; 0 for FMI 2.0)
(VERSION, F_SET, F_STEP, F_GET, INST, IN_VR, OUT_VR, IN_BUF, OUT_BUF, NVR_IN, N_IN, NVR_OUT,
 N_OUT, DT, NOSET, EV, TERM, EARLY, LAST) = range(19)
# s: the next call needs Python (1.0), the escape code of the last escape, the last update
# was a compiled step (the output buffer is newer than the block's Python copy)
NEEDS_PY, CODE, STEPPED = range(3)

_SAME = ("VERSION", "F_SET", "F_STEP", "F_GET", "INST", "IN_VR", "OUT_VR", "IN_BUF", "OUT_BUF",
         "NVR_IN", "N_IN", "NVR_OUT", "N_OUT", "DT", "NOSET", "EV", "TERM", "EARLY", "LAST",
         "NEEDS_PY", "CODE", "STEPPED", "SET", "STEP", "GET", "NONFINITE")
if any(getattr(_layout, _n) != globals()[_n] for _n in _SAME) or \
        len(_layout.P_NAMES) != LAST + 1 or len(_layout.S_NAMES) != STEPPED + 1:
    raise ImportError("the layouts of p and s in runner/fmu/nbcalls.py and "
                      "runner/fmu/layout.py differ")  # pragma: no cover

_I8, _I32, _I64 = ir.IntType(8), ir.IntType(32), ir.IntType(64)
_DBL = ir.DoubleType()
_PTR = _I8.as_pointer()


def _ints(context, builder, sig, args):
    """The integer arguments (the leading ones of ``args``) as LLVM i64 values (literals and
    narrower ints are cast)."""
    return [context.cast(builder, a, t, types.int64) for a, t in zip(args, sig.args)]


def _f64(context, builder, sig, args, i):
    return context.cast(builder, args[i], sig.args[i], types.float64)


def _check_ints(*tys):
    if not all(isinstance(t, types.Integer) for t in tys):
        raise numba.core.errors.TypingError("FMI call arguments must be integers "
                                            f"(addresses, sizes), got {tys}")


@intrinsic
def fmu_peek(typingctx, addr, i):
    """The double at ``addr + 8 i``."""
    _check_ints(addr, i)

    def codegen(context, builder, sig, args):
        a, k = _ints(context, builder, sig, args)
        p = builder.inttoptr(a, _DBL.as_pointer())
        return builder.load(builder.gep(p, [k]))

    return types.float64(addr, i), codegen


@intrinsic
def fmu_poke(typingctx, addr, i, x):
    """Store the double ``x`` at ``addr + 8 i``."""
    _check_ints(addr, i)

    def codegen(context, builder, sig, args):
        a, k = _ints(context, builder, sig, args[:2])
        v = _f64(context, builder, sig, args, 2)
        p = builder.inttoptr(a, _DBL.as_pointer())
        builder.store(v, builder.gep(p, [k]))
        return context.get_dummy_value()

    return types.none(addr, i, x), codegen


@intrinsic
def _peek_u8(typingctx, addr):
    """The byte at ``addr`` (a C ``bool``), as an int."""
    _check_ints(addr)

    def codegen(context, builder, sig, args):
        (a,) = _ints(context, builder, sig, args)
        return builder.zext(builder.load(builder.inttoptr(a, _PTR)), _I64)

    return types.int64(addr), codegen


def _status(builder, r):
    return builder.sext(r, _I64)


@intrinsic
def _fmi2_rw(typingctx, f, comp, vr, nvr, buf):
    """``fmi2SetReal``/``fmi2GetReal(c, vr[], nvr, value[])`` through the address ``f``."""
    _check_ints(f, comp, vr, nvr, buf)

    def codegen(context, builder, sig, args):
        f, c, vr, n, b = _ints(context, builder, sig, args)
        fnty = ir.FunctionType(_I32, [_PTR, _PTR, _I64, _PTR])
        fp = builder.inttoptr(f, fnty.as_pointer())
        p = [builder.inttoptr(x, _PTR) for x in (c, vr, b)]
        return _status(builder, builder.call(fp, [p[0], p[1], n, p[2]]))

    return types.int64(f, comp, vr, nvr, buf), codegen


@intrinsic
def _fmi3_rw(typingctx, f, inst, vr, nvr, buf, nval):
    """``fmi3SetFloat64``/``fmi3GetFloat64(inst, vr[], nvr, values[], nValues)``."""
    _check_ints(f, inst, vr, nvr, buf, nval)

    def codegen(context, builder, sig, args):
        f, c, vr, n, b, nv = _ints(context, builder, sig, args)
        fnty = ir.FunctionType(_I32, [_PTR, _PTR, _I64, _PTR, _I64])
        fp = builder.inttoptr(f, fnty.as_pointer())
        p = [builder.inttoptr(x, _PTR) for x in (c, vr, b)]
        return _status(builder, builder.call(fp, [p[0], p[1], n, p[2], nv]))

    return types.int64(f, inst, vr, nvr, buf, nval), codegen


@intrinsic
def _fmi2_do_step(typingctx, f, comp, t, dt, noset):
    """``fmi2DoStep(c, t, dt, noSetFMUStatePriorToCurrentPoint = noset)`` (0 or 1)."""
    _check_ints(f, comp, noset)

    def codegen(context, builder, sig, args):
        fi, c = _ints(context, builder, sig, args[:2])
        tt, hh = _f64(context, builder, sig, args, 2), _f64(context, builder, sig, args, 3)
        ns = builder.trunc(context.cast(builder, args[4], sig.args[4], types.int64), _I32)
        # fmi2Boolean is an int
        fnty = ir.FunctionType(_I32, [_PTR, _DBL, _DBL, _I32])
        fp = builder.inttoptr(fi, fnty.as_pointer())
        r = builder.call(fp, [builder.inttoptr(c, _PTR), tt, hh, ns])
        return _status(builder, r)

    return types.int64(f, comp, t, dt, noset), codegen


@intrinsic
def _fmi3_do_step(typingctx, f, inst, t, dt, noset, ev, term, early, last):
    """``fmi3DoStep(inst, t, dt, noSetFMUStatePriorToCurrentPoint = noset,
    &eventHandlingNeeded, &terminateSimulation, &earlyReturn, &lastSuccessfulTime)``, the
    four out-parameters given by their addresses."""
    _check_ints(f, inst, noset, ev, term, early, last)

    def codegen(context, builder, sig, args):
        fi, c = _ints(context, builder, sig, args[:2])
        tt, hh = _f64(context, builder, sig, args, 2), _f64(context, builder, sig, args, 3)
        ns = builder.trunc(context.cast(builder, args[4], sig.args[4], types.int64), _I32)
        fl = [builder.inttoptr(context.cast(builder, args[i], sig.args[i], types.int64), _PTR)
              for i in range(5, 9)]
        # a C bool argument is passed zero-extended in a register: i32 0 / 1 is exact
        fnty = ir.FunctionType(_I32, [_PTR, _DBL, _DBL, _I32, _PTR, _PTR, _PTR, _PTR])
        fp = builder.inttoptr(fi, fnty.as_pointer())
        r = builder.call(fp, [builder.inttoptr(c, _PTR), tt, hh, ns] + fl)
        return _status(builder, r)

    return types.int64(f, inst, t, dt, noset, ev, term, early, last), codegen



def _finite(out_buf, n_out):
    """Whether the ``n_out`` doubles at ``out_buf`` are finite (``x - x`` is 0.0 unless x
    is NaN or infinite)."""
    for i in range(n_out):
        x = fmu_peek(out_buf, i)
        if x - x != 0.0:
            return False
    return True


def _fmi2_step(p, t):
    """fmi2SetReal (with inputs), fmi2DoStep(t, dt), fmi2GetReal: 0, or the escape code."""
    inst, n_in, out_buf, n_out = int(p[INST]), int(p[N_IN]), int(p[OUT_BUF]), int(p[N_OUT])
    if n_in > 0:
        st = _fmi2_rw(int(p[F_SET]), inst, int(p[IN_VR]), int(p[NVR_IN]), int(p[IN_BUF]))
        if st > 1:
            return 16 * SET + st
    st = _fmi2_do_step(int(p[F_STEP]), inst, t, p[DT], int(p[NOSET]))
    if st > 1:  # Warning is fine; Discard (a stop request?), Error, Fatal: Python decides
        return 16 * STEP + st
    st = _fmi2_rw(int(p[F_GET]), inst, int(p[OUT_VR]), int(p[NVR_OUT]), out_buf)
    if st > 1:
        return 16 * GET + st
    if not _finite(out_buf, n_out):
        return 16 * NONFINITE
    return 0


def _fmi3_step(p, t):
    """fmi3SetFloat64 (with inputs), fmi3DoStep(t, dt, ...), fmi3GetFloat64: 0, or the
    escape code. terminateSimulation and earlyReturn are read here; the other out-flags by
    the Python side (an early return the block did not allow fails there)."""
    inst, n_in, out_buf, n_out = int(p[INST]), int(p[N_IN]), int(p[OUT_BUF]), int(p[N_OUT])
    if n_in > 0:
        st = _fmi3_rw(int(p[F_SET]), inst, int(p[IN_VR]), int(p[NVR_IN]), int(p[IN_BUF]),
                      n_in)
        if st > 1:
            return 16 * SET + st
    term, early = int(p[TERM]), int(p[EARLY])
    st = _fmi3_do_step(int(p[F_STEP]), inst, t, p[DT], int(p[NOSET]), int(p[EV]), term,
                       early, int(p[LAST]))
    if st > 1 or _peek_u8(term) != 0 or _peek_u8(early) != 0:  # a failure, a stop request
        return 16 * STEP + st
    st = _fmi3_rw(int(p[F_GET]), inst, int(p[OUT_VR]), int(p[NVR_OUT]), out_buf, n_out)
    if st > 1:
        return 16 * GET + st
    if not _finite(out_buf, n_out):
        return 16 * NONFINITE
    return 0


def fmu_outputs(p, s, u, y, t):
    """y(t_k) = the outputs read after doStep(t_{k-1}, dt) (after initialisation for k = 0):
    the FMU's output buffer, the Float64 output values in port order. While the block needs
    Python (``s[NEEDS_PY]``) its ``outputs`` method runs instead (an escape)."""
    if s[NEEDS_PY] != 0.0:
        s[CODE] = 0.0
        raise Escape
    out_buf = int(p[OUT_BUF])
    for i in range(len(y)):
        y[i] = fmu_peek(out_buf, i)


def fmu_update(p, s, u, t):
    """The zero-order-hold step of the FMU over [t, t + dt]: the inputs u (held) into the
    input buffer, set them, doStep(t, dt), get the outputs at t + dt into the output buffer
    (:meth:`FMUBlock.update` on the Float64 fast path, call for call). Anything else than
    the plain step escapes to the block's Python side with its code in ``s[CODE]`` (see the
    module docstring); so does every call while ``s[NEEDS_PY]`` is set."""
    if s[NEEDS_PY] != 0.0:
        s[CODE] = 0.0
        raise Escape
    in_buf = int(p[IN_BUF])
    for i in range(int(p[N_IN])):
        fmu_poke(in_buf, i, u[i])
    if p[VERSION] == 2.0:
        code = _fmi2_step(p, t)
    else:
        code = _fmi3_step(p, t)
    if code != 0:
        s[CODE] = code
        raise Escape
    s[STEPPED] = 1.0
