"""The compiled step loop: one numba function for every diagram (imports numba).

:func:`run` walks a diagram given as data (:class:`legcosim.runner.engine.loop.Plan`): per block its
kernel functions as native addresses, its sample period, and index ranges into one
parameter array ``P``, one state array ``S``, one input buffer ``U`` (gathered from the
signal vector ``X`` through ``G``) and ``X`` itself (the block's outputs). It is compiled once
and cached (no diagram is part of its code), and calls each block's compiled function
through its address (:func:`call_outputs`, :func:`call_update`: numba's own calling
convention, so an exception a kernel raises -- a monitor's ``StopSimulation`` -- comes out of
the loop as that exception). What :func:`legcosim.runner.engine.loop.run_python` does, tick for tick.

It releases the GIL while it runs (``nogil``): the CLI's signal watcher thread can then end a
run whose FMU call hangs. Returns a status: 0 the ticks ran, 1 a Python block is next (at ``W``: tick, phase 0 outputs
/ 1 updates, block), 2 an output is not finite after the outputs of tick ``W[0]``. ``W[3]``
holds the next trace row throughout, so a kernel's exception finds it too.
"""
from __future__ import annotations

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

_A = types.float64[::1]
_OUT_ARGS = (_A, _A, _A, _A, types.float64)
_UPD_ARGS = (_A, _A, _A, types.float64)


def _unowned(context, builder, aryty, value):
    """The array ``value`` without its owner (meminfo NULL): the callee's reference counting
    of its arguments (two atomic operations per array per call, most of a small kernel's
    time) finds nothing to count. The arrays outlive the call: the plan holds them."""
    ary = cgutils.create_struct_proxy(aryty)(context, builder, value=value)
    ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
    return ary._getvalue()


def _caller(argtys):
    def codegen(context, builder, sig, args):
        fnty = context.call_conv.get_function_type(types.none, argtys)
        fp = builder.inttoptr(args[0], fnty.as_pointer())
        vals = [_unowned(context, builder, ty, v) if isinstance(ty, types.Array) else v
                for ty, v in zip(argtys, args[1:])]
        status, _ = context.call_conv.call_function(builder, fp, types.none, argtys, vals)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return context.get_dummy_value()
    return codegen


@intrinsic
def call_outputs(typingctx, addr, p, s, u, y, t):
    """Call the compiled ``outputs(p, s, u, y, t)`` at ``addr``."""
    return types.void(types.int64, _A, _A, _A, _A, types.float64), _caller(_OUT_ARGS)


@intrinsic
def call_update(typingctx, addr, p, s, u, t):
    """Call the compiled ``update(p, s, u, t)`` at ``addr``."""
    return types.void(types.int64, _A, _A, _A, types.float64), _caller(_UPD_ARGS)


@njit(cache=True, nogil=True, _nrt=False)
def run(k0, k1, n_ticks, h, le, fo, fu, per, P, pp, S, ss, U, uu, G, X, yy, T, cols, W):
    """Ticks from ``W`` (tick, phase, block) to ``k1`` (see the module docstring).

    ``fo[b]``/``fu[b]``: block b's outputs/update address (0: none, -1: a Python block);
    ``pp, ss, uu, yy``: each block's range in P, S, U, X (``[b]`` to ``[b + 1]``);
    ``U[q] = X[G[q]]`` before a block's call; ``T[j] = (t, X[cols])`` every ``le`` ticks."""
    nb = per.size
    k, ph, b, j = W[0], W[1], W[2], W[3]
    while k < k1:
        t = k * h
        W[0] = k
        if ph == 0:
            while b < nb:
                a = fo[b]
                if a != 0 and (per[b] == 1 or k % per[b] == 0):
                    W[1] = 0
                    W[2] = b
                    if a < 0:
                        return 1
                    for q in range(uu[b], uu[b + 1]):
                        U[q] = X[G[q]]
                    call_outputs(a, P[pp[b]:pp[b + 1]], S[ss[b]:ss[b + 1]],
                                 U[uu[b]:uu[b + 1]], X[yy[b]:yy[b + 1]], t)
                b += 1
            if le == 1 or k % le == 0:
                T[j, 0] = t
                for c in range(cols.size):
                    T[j, c + 1] = X[cols[c]]
                j += 1
                W[3] = j
            chk = 0.0
            for i in range(X.size):
                chk += X[i] - X[i]
            if chk != 0.0:
                W[1] = 1
                W[2] = 0
                return 2
            if k == n_ticks:
                W[0] = k1
                return 0
            ph = 1
            b = 0
        while b < nb:
            a = fu[b]
            if a != 0 and (per[b] == 1 or k % per[b] == 0):
                W[1] = 1
                W[2] = b
                if a < 0:
                    return 1
                for q in range(uu[b], uu[b + 1]):
                    U[q] = X[G[q]]
                call_update(a, P[pp[b]:pp[b + 1]], S[ss[b]:ss[b + 1]], U[uu[b]:uu[b + 1]], t)
            b += 1
        ph = 0
        b = 0
        k += 1
    W[0] = k
    W[1] = 0
    W[2] = 0
    return 0
