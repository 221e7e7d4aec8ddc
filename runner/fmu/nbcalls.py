"""FMI calls from numba-compiled code: C function pointers given as integers at run time.

The compiled step loop (:mod:`legcosim.runner.compiled`) is cached on disk, so it may not
hold ctypes objects (numba refuses to cache a function with dynamic ctypes globals). The FMU
block therefore hands it plain integers -- the addresses of ``fmi2SetReal``/``fmi2DoStep``/
``fmi2GetReal`` (FMI 3.0: ``fmi3SetFloat64``/``fmi3DoStep``/``fmi3GetFloat64``), the instance
pointer, the value-reference arrays, the value buffers and (FMI 3.0) the doStep out-flags --
and the intrinsics here turn an integer into a typed function pointer (LLVM ``inttoptr``) and
call it, with the C parameter types of the FMI headers. Importing this module imports numba;
only the generated loop modules import it.

:func:`fmi2_update` / :func:`fmi3_update` are one ``update`` of the block's Float64 fast path
(:meth:`legcosim.runner.fmu.block.FMUBlock.update`): set the inputs (when there are any),
``doStep(t, dt)``, get the outputs. They return 0 when the interpreted path would have gone
on without a word (OK, or Warning where the block accepts it) and otherwise an *escape code*
``16 * stage + status`` (stage 1 set, 2 doStep, 3 get; stage 4: an output is not finite),
on which the loop hands the rest of the update back to the block's Python code
(:meth:`legcosim.runner.fmu.compiled.CompiledFMU.resume_update`), which fails or stops
exactly as the interpreted path does.
"""
from __future__ import annotations

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["fmu_peek", "fmu_poke", "fmi2_update", "fmi3_update", "SET", "STEP", "GET",
           "NONFINITE"]

SET, STEP, GET, NONFINITE = 1, 2, 3, 4  # stages of an escape code (16 * stage + status)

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


@numba.njit(cache=True)
def _finite(out_buf, n_out):
    for i in range(n_out):
        x = fmu_peek(out_buf, i)
        if x - x != 0.0:
            return False
    return True


@numba.njit(cache=True)
def fmi2_update(f_set, f_step, f_get, comp, in_vr, n_in, in_buf, out_vr, n_out, out_buf,
                t, dt, noset):
    """One FMI 2.0 update (the inputs are in ``in_buf`` already); 0 or an escape code.
    ``noset``: doStep's noSetFMUStatePriorToCurrentPoint (0 when the loop may set the
    FMU's state back to replay a failing chunk)."""
    if n_in:
        st = _fmi2_rw(f_set, comp, in_vr, n_in, in_buf)
        if st > 1:
            return 16 * SET + st
    st = _fmi2_do_step(f_step, comp, t, dt, noset)
    if st > 1:  # Warning is fine; Discard (a stop request?), Error, Fatal: Python decides
        return 16 * STEP + st
    st = _fmi2_rw(f_get, comp, out_vr, n_out, out_buf)
    if st > 1:
        return 16 * GET + st
    if not _finite(out_buf, n_out):
        return 16 * NONFINITE
    return 0


@numba.njit(cache=True)
def fmi3_update(f_set, f_step, f_get, inst, in_vr, nvr_in, n_in, in_buf, out_vr, nvr_out,
                n_out, out_buf, t, dt, noset, ev, term, early, last):
    """One FMI 3.0 update; ``ev``, ``term``, ``early``, ``last``: the addresses of the doStep
    out-flags (terminateSimulation and earlyReturn are read here, the others by the Python
    side: an early return the block did not allow fails there)."""
    if nvr_in:
        st = _fmi3_rw(f_set, inst, in_vr, nvr_in, in_buf, n_in)
        if st > 1:
            return 16 * SET + st
    st = _fmi3_do_step(f_step, inst, t, dt, noset, ev, term, early, last)
    if st > 1 or _peek_u8(term) != 0 or _peek_u8(early) != 0:  # a failure, a stop request
        return 16 * STEP + st
    st = _fmi3_rw(f_get, inst, out_vr, nvr_out, out_buf, n_out)
    if st > 1:
        return 16 * GET + st
    if not _finite(out_buf, n_out):
        return 16 * NONFINITE
    return 0
