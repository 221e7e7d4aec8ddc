"""The step loop: a diagram as data, walked by Python or by one compiled function.

:class:`Plan` lays a checked, scheduled diagram out as arrays: every output of every block
is a slot of one signal vector ``X`` (a block's outputs side by side, port after port); each
block has a range of the parameter array ``P`` and of the state array ``S`` (its kernel's
``p`` and ``s``: the block is rebound to these views, so its ``failure()`` reads the state
the run left), and a range of the input buffer ``U``, gathered from ``X`` by the index array
``G`` before each of its calls (a selection ``hip.x[0]`` is just another index).

Each tick ``k`` (time ``t = k h``): the outputs of every block whose sample hits
(``k % period == 0``) in schedule order; the logged row ``T[j] = (t, X[cols])`` every
``log_every`` ticks; a check that every output is finite (``sum(x - x)`` is 0.0 unless some
``x`` is NaN or inf); then, unless ``k`` is the last tick, the updates in schedule order.

Two walkers do exactly that: :meth:`Loop.chunk` with ``engine="python"`` calls the kernel
functions as Python functions on numpy views; otherwise the compiled loop (:mod:`.nbloop`)
calls them compiled (:mod:`.jit`). A block without a kernel, or whose kernel numba cannot
compile, is called back in Python from either (its ``outputs(t, *u)`` / ``update(t, *u)``
methods). A failure -- an exception in a block, a non-finite output -- stops either walker at
that tick and block, as :class:`Fail`.
"""
from __future__ import annotations

import numpy as np

from legcosim.blocks.kernel import Escape, offsets

__all__ = ["Fail", "NonFinite", "Plan", "Loop", "layout"]


class Fail(Exception):
    """Raised by the loop: tick ``k``, schedule index ``c`` of the block being called (-1 for
    none), next trace row ``j`` and the original exception ``exc``."""

    def __init__(self, k: int, c: int, j: int, exc: BaseException):
        super().__init__(str(exc))
        self.k, self.c, self.j, self.exc = k, c, j, exc


class NonFinite(Exception):
    """An output became NaN or infinite at tick ``k`` (:meth:`Loop.first_nonfinite` says
    which)."""

    def __init__(self, k: int):
        super().__init__("non-finite output")
        self.k = k


def layout(system, comp, cols):
    """The trace columns and the signal slots: ``(colnames, colblock, slot)``, ``slot[(block,
    port index)]`` the port's first element in ``X``."""
    blocks = system.blocks
    slot: dict[tuple[str, int], int] = {}
    x = 0
    for n in comp["order"]:
        for pi, w in enumerate(blocks[n].out_widths):
            slot[(n, pi)] = x
            x += w
    colnames, colblock = ["time"], [None]
    for (n, pi) in cols:
        w = blocks[n].out_widths[pi]
        pname = blocks[n].out_ports[pi].name
        if w == 1:
            colnames.append(f"{n}.{pname}")
            colblock.append(n)
        else:
            colnames += [f"{n}.{pname}[{i}]" for i in range(w)]
            colblock += [n] * w
    return colnames, colblock, slot


def _kernel_of(blk):
    return blk.kernel() if hasattr(blk, "kernel") and hasattr(blk, "arrays") else None


def _python_kernel(k):
    """The kernel the Python walker may call as Python (not a native one)."""
    return None if k is None or k.native else k


class Plan:
    """The diagram as arrays (see the module docstring); call after every block's setup."""

    def __init__(self, system, comp, cols, slot):
        blocks = system.blocks
        self.order = order = list(comp["order"])
        self.blocks = [blocks[n] for n in order]
        self.step = float(system.step)
        self.slot = slot
        nb = len(order)
        self.per = np.array([comp["period"][n] for n in order], dtype=np.int64)
        yy, uu, G = [0], [0], []
        for n, blk in zip(order, self.blocks):
            yy.append(yy[-1] + sum(blk.out_widths))
            for pi, w in enumerate(blk.in_widths):
                _ci, src, si = comp["driver"][(n, pi)]
                a = slot[(src.block, si)]
                idx = np.arange(a, a + blocks[src.block].out_widths[si])
                if src.sel is not None:
                    idx = np.atleast_1d(idx[src.sel])
                G.extend(int(i) for i in idx)
            uu.append(len(G))
        self.yy = np.array(yy, dtype=np.int64)
        self.uu = np.array(uu, dtype=np.int64)
        self.G = np.array(G, dtype=np.int64)
        self.X = np.zeros(yy[-1])
        self.U = np.zeros(len(G))
        self.cols = np.array([slot[c] + e for c in cols
                              for e in range(blocks[c[0]].out_widths[c[1]])], dtype=np.int64)
        # the kernels' arrays, gathered; the blocks then use views of them
        self.kernels = [_kernel_of(b) for b in self.blocks]
        ps, ss = [], []
        for blk, k in zip(self.blocks, self.kernels):
            p, s = blk.arrays() if k is not None else (np.zeros(0), np.zeros(0))
            ps.append(p)
            ss.append(s)
        self.pp = np.array(offsets(len(p) for p in ps), dtype=np.int64)
        self.ss = np.array(offsets(len(s) for s in ss), dtype=np.int64)
        self.P = np.concatenate(ps) if ps else np.zeros(0)
        self.S = np.concatenate(ss) if ss else np.zeros(0)
        self.views = []
        for b in range(nb):
            v = (self.P[self.pp[b]:self.pp[b + 1]], self.S[self.ss[b]:self.ss[b + 1]],
                 self.U[self.uu[b]:self.uu[b + 1]], self.X[self.yy[b]:self.yy[b + 1]])
            self.views.append(v)
            if self.kernels[b] is not None:
                self.blocks[b].bind(v[0], v[1])
        # per block: what its outputs / update call is (None: nothing to call)
        self.has_out = [bool(blk.out_widths) or blk.kind == "sink" for blk in self.blocks]
        self.has_upd = [type(blk).has_update() for blk in self.blocks]
        self.interpreted: dict[str, str] = {}  # block -> why it runs in Python

    def port_values(self, b: int) -> list:
        """Block b's inputs as port values (floats, arrays), from ``X``."""
        blk = self.blocks[b]
        out, q = [], int(self.uu[b])
        for w in blk.in_widths:
            idx = self.G[q:q + w]
            out.append(float(self.X[idx[0]]) if w == 1 else self.X[idx])
            q += w
        return out

    def set_outputs(self, b: int, values) -> None:
        blk = self.blocks[b]
        a = int(self.yy[b])
        if len(values) != len(blk.out_widths):
            raise ValueError(f"outputs returned {len(values)} values for "
                             f"{len(blk.out_widths)} output ports")
        for v, w in zip(values, blk.out_widths):
            self.X[a:a + w] = v
            a += w

    def first_nonfinite(self) -> tuple[str, str] | None:
        """(block, port with element) of the first non-finite output in schedule order."""
        for n, blk in zip(self.order, self.blocks):
            for pi, p in enumerate(blk.out_ports):
                a = self.slot[(n, pi)]
                w = blk.out_widths[pi]
                bad = np.nonzero(~np.isfinite(self.X[a:a + w]))[0]
                if bad.size:
                    return n, p.name + (f"[{int(bad[0])}]" if w > 1 else "")
        return None


class Loop:
    """Runs a :class:`Plan` chunk by chunk, by Python or compiled (``compiled=True``: the
    kernels are compiled now, or loaded from the cache; a kernel numba cannot compile makes
    its block a Python one, named in ``plan.interpreted``)."""

    def __init__(self, plan: Plan, log_every: int, compiled: bool):
        self.plan = plan
        self.le = int(log_every)
        self.W = np.zeros(4, dtype=np.int64)  # tick, phase, block, next trace row
        self.compiled = compiled
        if compiled:
            self._compile()

    def _compile(self) -> None:
        from . import jit

        p = self.plan
        self.nb = jit.loop_module()
        # every kernel function of the plan, those not in the cache compiled by two processes
        jit.compile_all([(f, w) for k in p.kernels if k is not None
                         for f, w in ((k.outputs, jit.OUTPUTS), (k.update, jit.UPDATE))
                         if f is not None])
        nb = len(p.blocks)
        self.fo = np.zeros(nb, dtype=np.int64)
        self.fu = np.zeros(nb, dtype=np.int64)
        for b, (blk, k) in enumerate(zip(p.blocks, p.kernels)):
            fo = -1 if p.has_out[b] else 0
            fu = -1 if p.has_upd[b] else 0
            if k is not None:
                try:
                    fo = jit.address(k.outputs, jit.OUTPUTS) if k.outputs is not None else 0
                    fu = jit.address(k.update, jit.UPDATE) if k.update is not None else fu
                except jit.CompileError as e:
                    p.interpreted[p.order[b]] = f"numba cannot compile its kernel: {e}"
                    fo, fu = (-1 if p.has_out[b] else 0), (-1 if p.has_upd[b] else 0)
            else:
                why = blk.why_not_compiled() if hasattr(blk, "why_not_compiled") else None
                p.interpreted[p.order[b]] = why or "it has no kernel"
            self.fo[b], self.fu[b] = fo, fu
        # the loop itself, compiled or loaded now (zero ticks), not in the first chunk's time
        self.nb.run(0, 0, 0, p.step, self.le, self.fo, self.fu, p.per, p.P, p.pp, p.S, p.ss,
                    p.U, p.uu, p.G, p.X, p.yy, np.zeros((1, len(p.cols) + 1)), p.cols,
                    np.zeros(4, dtype=np.int64))
        jit.loop_ready(self.nb)

    # -- one Python call (a Python block in either walker) ------------------------------
    def _python_call(self, b: int, ph: int, t: float) -> None:
        p = self.plan
        blk = p.blocks[b]
        k = _python_kernel(p.kernels[b])
        if k is not None:  # a kernel numba could not compile: its functions, in Python
            pv, sv, uv, yv = p.views[b]
            np.take(p.X, p.G[p.uu[b]:p.uu[b + 1]], out=uv)
            if ph == 0:
                k.outputs(pv, sv, uv, yv, t)
            else:
                k.update(pv, sv, uv, t)
            return
        u = p.port_values(b)
        if ph == 0:
            p.set_outputs(b, blk.outputs(t, *u))
        else:
            blk.update(t, *u)

    def chunk(self, k0: int, k1: int, n_ticks: int, T: np.ndarray, j: int) -> int:
        """Ticks ``k0 .. k1 - 1`` (the last tick ``n_ticks``: outputs only); returns the next
        trace row; raises :class:`Fail`."""
        W = self.W
        if W[0] != k0 or W[1] != 0 or W[2] != 0:  # (a fresh chunk always starts a tick)
            W[0], W[1], W[2] = k0, 0, 0
        W[3] = j
        if self.compiled:
            return self._chunk_compiled(k1, n_ticks, T)
        return self._chunk_python(k1, n_ticks, T)

    def _chunk_compiled(self, k1, n_ticks, T) -> int:
        p, W = self.plan, self.W
        run = self.nb.run
        while True:
            escaped = False
            try:
                st = run(0, k1, n_ticks, p.step, self.le, self.fo, self.fu, p.per, p.P, p.pp,
                         p.S, p.ss, p.U, p.uu, p.G, p.X, p.yy, T, p.cols, W)
            except Escape:
                st, escaped = 1, True
            except BaseException as e:  # noqa: BLE001 - a kernel raised: at W
                raise Fail(int(W[0]), int(W[2]), int(W[3]), e) from e
            if st == 0:
                return int(W[3])
            k, ph, b = int(W[0]), int(W[1]), int(W[2])
            if st == 2:
                raise Fail(k, -1, int(W[3]), NonFinite(k))
            try:
                if escaped:  # the kernel handed this call back: the block finishes it
                    r = p.blocks[b].escaped(ph, k * p.step, *p.port_values(b))
                    if ph == 0:
                        p.set_outputs(b, r)
                else:
                    self._python_call(b, ph, k * p.step)
            except BaseException as e:  # noqa: BLE001 - reported by the master
                raise Fail(k, b, int(W[3]), e) from e
            W[2] = b + 1

    def _chunk_python(self, k1, n_ticks, T) -> int:
        p, W = self.plan, self.W
        h, le = p.step, self.le
        per = p.per.tolist()
        outs, upds = [], []
        for b, (blk, kern) in enumerate(zip(p.blocks, p.kernels)):
            kern = _python_kernel(kern)
            pv, sv, uv, yv = p.views[b]
            g = p.G[p.uu[b]:p.uu[b + 1]]
            if kern is not None:
                o = (kern.outputs, pv, sv, uv, yv, g) if kern.outputs is not None else None
                u = (kern.update, pv, sv, uv, None, g) if kern.update is not None else None
            else:
                o = (None, b, None, None, None, None) if p.has_out[b] else None
                u = (None, b, None, None, None, None) if p.has_upd[b] else None
            outs.append(o)
            upds.append(u)
        X, take, cols = p.X, np.take, p.cols
        zeros = np.zeros(X.size)
        nb = len(outs)
        k, j = int(W[0]), int(W[3])
        b = c = -1
        try:
            while k < k1:
                t = k * h
                for b in range(nb):
                    o = outs[b]
                    if o is None or k % per[b]:
                        continue
                    f, pv, sv, uv, yv, g = o
                    if f is None:
                        u = p.port_values(pv)
                        p.set_outputs(pv, p.blocks[pv].outputs(t, *u))
                    else:
                        take(X, g, out=uv)
                        f(pv, sv, uv, yv, t)
                b = -1
                if k % le == 0:
                    row = T[j]
                    row[0] = t
                    take(X, cols, out=row[1:])
                    j += 1
                if X.dot(zeros) != 0.0:
                    raise NonFinite(k)
                if k == n_ticks:
                    k = k1
                    break
                for c in range(nb):
                    o = upds[c]
                    if o is None or k % per[c]:
                        continue
                    b = c
                    f, pv, sv, uv, _y, g = o
                    if f is None:
                        p.blocks[pv].update(t, *p.port_values(pv))
                    else:
                        take(X, g, out=uv)
                        f(pv, sv, uv, t)
                b = -1
                k += 1
        except BaseException as e:  # noqa: BLE001 - reported by the master
            W[0] = k
            raise Fail(k, b, j, e) from e
        W[0], W[1], W[2], W[3] = k, 0, 0, j
        return j
