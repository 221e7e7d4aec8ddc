"""The interpreted step loop: Python source generated from a schedule.

:func:`generate` writes one function ``_step(k0, k1, N, v, T, j)`` that runs ticks ``k0 ..
k1-1`` as straight-line code: every block call on its own line, named after the block
(``mus_st__outputs(t, v[12], ...)``) with a comment giving its type, so a traceback through the
loop reads like the diagram. The source is registered with :mod:`linecache` under a file name
of its own, so tracebacks and debuggers show its lines.

Each tick: the outputs of every block in schedule order, the logged signals into ``T``, a
check that every output is finite, every tick (``x - x`` is ``0.0`` for a finite ``x`` and NaN
for NaN or ±inf, so one sum per group of ports decides; unlogged vector ports by one numpy call
per group of them), then the updates. The master checks the logged rows of each chunk as
well, so a logged signal's first non-finite value is found at its exact tick.
"""
from __future__ import annotations

import itertools
import keyword
import linecache
import re
from typing import Any

import numpy as np

_serial = itertools.count(1)
_CODE: dict = {}  # generated source -> its code object (its linecache entry stays)


class Fail(Exception):
    """Raised by the loop: tick ``k``, schedule index ``c`` of the block being called (-1 for
    none), next trace row ``j`` and the original exception ``exc``."""

    def __init__(self, k: int, c: int, j: int, exc: BaseException):
        super().__init__(str(exc))
        self.k, self.c, self.j, self.exc = k, c, j, exc


class NonFinite(Exception):
    """An output became NaN or infinite at tick ``k`` (the master finds which one)."""

    def __init__(self, k: int):
        super().__init__("non-finite output")
        self.k = k


def identifiers(names) -> dict[str, str]:
    """A distinct Python identifier for each block name (``m-1`` -> ``m_1``)."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for n in names:
        base = re.sub(r"_+", "_", re.sub(r"\W", "_", n))  # no "__": it delimits names
        if not base.isidentifier() or keyword.iskeyword(base):
            base = "b_" + base
        ident, i = base, 2
        while ident in used:
            ident, i = f"{base}_{i}", i + 1
        used.add(ident)
        out[n] = ident
    return out


def first_nonfinite(system, order, slot, v) -> tuple[str, str] | None:
    """(block, port with element) of the first non-finite output in schedule order."""
    for n in order:
        blk = system.blocks[n]
        for pi, p in enumerate(blk.out_ports):
            val = np.asarray(v[slot[(n, pi)]], dtype=float).reshape(-1)
            bad = np.nonzero(~np.isfinite(val))[0]
            if bad.size:
                el = f"[{int(bad[0])}]" if blk.out_widths[pi] > 1 else ""
                return n, p.name + el
    return None


def register(src: str, label: str) -> str:
    """Put generated source into :mod:`linecache` under a unique file name; return it."""
    filename = f"<legcosim loop {next(_serial)}: {label}>"
    linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
    return filename


def layout(system, comp, cols):
    """The loop's value slots and trace columns: ``(colnames, colblock, slot)``, as
    :func:`generate` uses them (without generating the loop)."""
    blocks = system.blocks
    slot: dict[tuple[str, int], int] = {}
    for n in comp["order"]:
        for pi in range(len(blocks[n].out_ports)):
            slot[(n, pi)] = len(slot)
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


def generate(system, comp, cols, label: str = "diagram", laid=None):
    """The interpreted loop for ``system`` (compiled schedule ``comp``), logging ``cols``;
    ``laid``: what :func:`layout` gave for them, if the caller has it.

    Returns ``(fn, colnames, colblock, slot, source, filename)``."""
    order, driver, period = comp["order"], comp["driver"], comp["period"]
    blocks = system.blocks
    ident = identifiers(order)
    colnames, colblock, slot = layout(system, comp, cols) if laid is None else laid
    env: dict[str, Any] = {"_Fail": Fail, "_NonFinite": NonFinite, "h": system.step,
                           "_dot": np.dot, "_cat": np.concatenate}
    nsel = itertools.count()

    def arg(n, pi):
        ci, s, si = driver[(n, pi)]
        src = f"v[{slot[(s.block, si)]}]"
        if s.sel is None:
            return src
        if isinstance(s.sel, int):
            return f"float({src}[{s.sel}])"
        key = f"_S{next(nsel)}"
        env[key] = s.sel
        return f"{src}[{key}]"

    lines = [f"# legcosim step loop for {label}: {len(order)} blocks, step {system.step!r} s",
             "def _step(k0, k1, N, v, T, j):",
             "    c = -1; k = k0",
             "    try:",
             "        for k in range(k0, k1):",
             "            t = k * h",
             "            # outputs, in schedule order"]
    ind = " " * 12

    def emit(bi: int, n: str, fn: str, what: str, targets: str = "") -> None:
        """One block call, guarded by the block's sample period."""
        args = ", ".join(["t"] + [arg(n, pi) for pi in range(len(blocks[n].in_ports))])
        tn = type(blocks[n]).type_name or type(blocks[n]).__name__
        rate = "" if period[n] == 1 else f", every {period[n]} steps"
        call = f"c = {bi}; {targets}{fn}({args})  # {n} ({tn}{rate}): {what}"
        if period[n] == 1:
            lines.append(f"{ind}{call}")
        else:
            lines.extend([f"{ind}if k % {period[n]} == 0:", f"{ind}    {call}"])

    for bi, n in enumerate(order):
        blk = blocks[n]
        nout = len(blk.out_ports)
        if nout == 0 and blk.kind != "sink":
            continue
        fn = f"{ident[n]}__outputs"
        km = blk.kernel_methods() if hasattr(blk, "kernel_methods") else None
        env[fn] = km[0] if km else blk.outputs
        targets = "".join(f"v[{slot[(n, pi)]}], " for pi in range(nout))
        emit(bi, n, fn, "outputs", targets[:-1] + " = " if nout else "")
    # logging
    lg, ci = [], 1
    for (n, pi) in cols:
        w = blocks[n].out_widths[pi]
        s = slot[(n, pi)]
        lg.append(f"row[{ci}] = v[{s}]" if w == 1 else f"row[{ci}:{ci + w}] = v[{s}]")
        ci += w
    le = 1 if system.log_step is None else round(system.log_step / system.step)
    lines.append(f"{ind}# logged signals")
    li = ind
    if le > 1:
        lines.append(f"{ind}if k % {le} == 0:")
        li = ind + "    "
    lines.append(f"{li}c = -1; row = T[j]; row[0] = t")
    lines += [f"{li}{s}" for s in lg]
    lines.append(f"{li}j += 1")
    # every output finite, every tick? scalars by x - x (0.0 unless x is nan/inf); vector
    # ports by one numpy call per group of up to 32: their concatenation . 0. A vector port
    # logged every tick needs no check here: the master scans each chunk's logged rows and
    # finds its first non-finite value at its exact tick. Groups keep expressions shallow.
    logged = set(cols) if le == 1 else set()
    sterms, vports = [], []
    for n in order:
        for pi in range(len(blocks[n].out_ports)):
            s = slot[(n, pi)]
            w = blocks[n].out_widths[pi]
            if w == 1:
                sterms.append(f"(v[{s}] - v[{s}])")
            elif (n, pi) not in logged:
                vports.append((s, w))
    if sterms or vports:
        lines.append(f"{ind}# every output finite (x - x and x . 0 are 0.0 unless x is nan/inf)")
    for g in range(0, len(sterms), 32):
        lines.append(f"{ind}if {' + '.join(sterms[g:g + 32])} != 0.0: raise _NonFinite(k)")
    for g in range(0, len(vports), 32):
        grp = vports[g:g + 32]
        tot = sum(w for _, w in grp)
        env[f"_VB{g}"], env[f"_VZ{g}"] = np.empty(tot), np.zeros(tot)
        parts = "".join(f"v[{s}], " for s, _ in grp)
        lines.append(f"{ind}if _dot(_cat(({parts}), out=_VB{g}), _VZ{g}) != 0.0: "
                     "raise _NonFinite(k)")
    # updates
    lines.append(f"{ind}if k == N: break")
    lines.append(f"{ind}# state updates")
    for bi, n in enumerate(order):
        blk = blocks[n]
        if not type(blk).has_update():
            continue
        fn = f"{ident[n]}__update"
        km = blk.kernel_methods() if hasattr(blk, "kernel_methods") else None
        env[fn] = km[1] if km else blk.update
        emit(bi, n, fn, "update")
    lines += ["    except BaseException as e:",
              "        raise _Fail(k, c, j, e) from e",
              "    return j", ""]
    src = "\n".join(lines)
    code = _CODE.get(src)  # the same source in every run of a search: compiled once
    if code is None:
        if len(_CODE) >= 256:
            _CODE.clear()
        code = _CODE[src] = compile(src, register(src, label), "exec")
    filename = code.co_filename
    if filename not in linecache.cache:  # (cleared meanwhile: tracebacks show its lines)
        linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
    exec(code, env)  # noqa: S102 - our own generated straight-line schedule
    return env["_step"], colnames, colblock, slot, src, filename
