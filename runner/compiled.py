"""The compiled step loop: one numba function for a whole diagram of kernel blocks.

When every block of a diagram describes itself by a :class:`~legcosim.blocks.kernel.Kernel`
(plain float statements), :func:`prepare` writes the schedule as one Python module: the
kernels (each function they call compiled once, in a module of its own) and a loop over ticks in which every
block's ``self.NAME`` became a local variable (``pd__a_I``; its temporaries ``pd__tv``), every input the local of its driver
and every output a local held from tick to tick. numba compiles it (``cache=True``) and keeps
the machine code beside the module in a cache folder, under a file name that is a hash of the
source and the versions, so only the first run of a diagram's structure pays for compilation:
parameter values are read from an array at run time, so a threshold search or a sweep over
values reuses the same compiled loop.

Per tick the loop does what :mod:`legcosim.runner.codegen` does: outputs in schedule order (a
block of period n only when ``k % n == 0``), the logged row, a check that every output is
finite, the updates. The operations are the kernels' own, in the same order, and numba keeps
IEEE semantics (no fast-math, no contraction), so the traces equal the interpreted path's bit
for bit (the tests check it). The cache folder: ``$LEGCOSIM_CACHE_DIR``, else
``$XDG_CACHE_HOME/legcosim`` or ``~/.cache/legcosim``. :mod:`.compiled_run` runs a prepared
loop chunk by chunk (hand-over to the interpreted loop, replay of a failing chunk).

Kernels that call native code (the ``fmu`` block's, :mod:`legcosim.runner.fmu.compiled`) add
three things, all generic: ``ints`` (attributes holding integers -- C addresses, sizes -- read
at run time from an int64 array ``Q``, so the cached machine code holds no address),
``imports`` (numba functions of other modules their statements call; the modules' source is
part of the cache key) and ``escapes`` (the ``update`` statements may set ``escape`` to a
nonzero code: the loop stops at that point and :mod:`legcosim.runner.handover` lets the
block's ``resume_update`` finish that update in Python; the run goes on interpreted). Such a
block may also say, by ``needs_python()``, that the next tick must run interpreted (its
initialization finishes in its first ``outputs`` call). Their statements are always inlined
into the loop.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import importlib.util
import inspect
import os
import re
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import codegen

_FORMAT = "legcosim compiled loop 4"  # change to invalidate every cached loop
_LOCAL_OK = {"t", "math", "True", "False"}


def available() -> bool:
    """Whether numba is installed (without importing it: that takes a good part of a second)."""
    return importlib.util.find_spec("numba") is not None


def cache_dir() -> str:
    d = os.environ.get("LEGCOSIM_CACHE_DIR")
    if not d:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        d = os.path.join(base, "legcosim")
    return os.path.join(d, "loops")


def why_not(system, order) -> str | None:
    """``None`` when every block has a kernel, else the reason for the first that has not."""
    for n in order:
        blk = system.blocks[n]
        k = blk.kernel() if hasattr(blk, "kernel") else None
        if k is None:
            why = blk.why_not_compiled() if hasattr(blk, "why_not_compiled") else None
            return (f"block '{n}' ({type(blk).type_name or type(blk).__name__}) has no kernel"
                    + (f": {why}" if why else ""))
    return None


_TOKEN = re.compile(r"(?<![\w.])(self\.[A-Za-z_]\w*|[A-Za-z_]\w*)")


def _rename(stmts: str, prefix: str, inputs: dict, outputs: dict) -> list[str]:
    """The statements with ``self.X`` -> ``<prefix>aX``, ``u0``/``y0`` -> the locals of the
    driver / of the port, assigned temporaries ``v`` -> ``<prefix>tv`` (names, not strings:
    a kernel's statements hold no string literals)."""
    text = textwrap.dedent(stmts).strip("\n")
    if not text.strip():
        return []
    tree = ast.parse(text)
    assigned = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)
                and isinstance(n.ctx, ast.Store)} - set(outputs) - set(inputs) - _LOCAL_OK

    def sub(m):
        w = m.group(1)
        if w.startswith("self."):
            return f"{prefix}a{w[5:]}"
        if w in inputs:
            return inputs[w]
        if w in outputs:
            return outputs[w]
        if w in assigned:
            return f"{prefix}t{w}"
        return w

    return _TOKEN.sub(sub, text).splitlines()


@functools.lru_cache(maxsize=4096)  # the same statements in every run of a search
def _renamed(stmts: str, prefix: str, inputs: tuple, outputs: tuple) -> list[str]:
    return _rename(stmts, prefix, dict(inputs), dict(outputs))


def _function_source(f: Callable) -> str:
    src = textwrap.dedent(inspect.getsource(f))
    tree = ast.parse(src)
    fn = tree.body[0]
    fn.decorator_list = []
    return ast.unparse(fn)


def _collect(f: Callable, funcs: dict, numbers: dict) -> None:
    """``f`` and what it reads of its module: the functions it calls (recursively, callees
    first) and its numeric constants (``T_ON_TOLERANCE = 1e-09``; ``repr`` of a float reads
    back exactly)."""
    if f.__name__ in funcs:
        if funcs[f.__name__] is not f:
            raise TypeError(f"two kernel functions are named '{f.__name__}'")
        return
    funcs[f.__name__] = f  # placeholder against recursion; re-inserted after its callees
    calls, own = _reads(f)
    for v in calls:
        _collect(v, funcs, numbers)
    for name, v in own.items():
        if numbers.setdefault(name, v) != v:
            raise TypeError(f"kernel functions read two values of '{name}'")
    del funcs[f.__name__]
    funcs[f.__name__] = f


def _reads(f: Callable) -> tuple[list, dict]:
    """The other module-level functions ``f`` calls and the numeric constants it reads."""
    calls, numbers = [], {}
    g = f.__globals__
    for name in f.__code__.co_names:
        v = g.get(name)
        if inspect.isfunction(v):
            if v is not f:
                calls.append(v)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            numbers[name] = v
    return calls, numbers


_HEADER = ["import math", "import numba", "from legcosim.blocks.base import StopSimulation"]
_HELPERS: dict = {}  # function -> (file name, text, [(file name, text) of it and its callees])


def _helper(f: Callable, busy: tuple = ()) -> tuple[str, str, list]:
    """The module of one kernel function ``f`` (``fn_<hash>.py``): its constants, its callees
    bound from their own modules (:func:`helper`) and its source, as one numba function.
    Every kernel that calls ``f`` imports it from there, so a function that several kernels
    call (a solver, an integrator step) is compiled once, not once per kernel. The name is a
    hash of the text, which names the callees' modules: a change anywhere below renames it.
    Returns ``(file name, text, modules)``, ``modules`` the ``(file name, text)`` of ``f``'s
    module and its callees', callees first."""
    hit = _HELPERS.get(f)
    if hit is not None:
        return hit
    if f in busy:
        raise TypeError(f"kernel functions call each other in a cycle: "
                        f"{' -> '.join(g.__name__ for g in busy + (f,))}")
    calls, numbers = _reads(f)
    src = _HEADER + ["from legcosim.runner.compiled import helper", ""]
    mods: list = []
    for c in calls:
        cname, _ctext, cmods = _helper(c, busy + (f,))
        mods += [m for m in cmods if m not in mods]
        src.append(f"{c.__name__} = helper({cname!r}, {c.__name__!r})")
    src += [f"{name} = {value!r}" for name, value in numbers.items()]
    src += ["", "", "@numba.njit(cache=True)", _function_source(f)]
    text = "\n".join(src) + "\n"
    name = f"fn_{_key(text, '')}.py"
    hit = _HELPERS[f] = (name, text, mods + [(name, text)])
    return hit


@dataclass
class Prepared:
    loop: Callable
    P: np.ndarray          # constants, in the order the loop reads them
    X: np.ndarray          # state, written back to the blocks after the run
    V: np.ndarray          # held outputs, one per slot
    consts: list           # (block, attribute)
    state: list            # (block, attribute)
    source: str
    path: str
    compiled: bool         # True: this run compiled it (no cache entry before)
    compile_s: float
    widths: list           # width of each slot (V holds one entry per element, in order)
    Q: np.ndarray = None   # integers (C addresses, sizes), in the order the loop reads them
    ints: list = None      # (block, attribute)
    comp: dict = None      # the schedule, the logged ports, the slots and the label: what the
    cols: list = None      # interpreted loop needs when a run hands over to it
    slot: dict = None
    label: str = ""
    handed: bool = False   # the interpreted loop holds the state now (no write_back)
    hand: object = None    # the run's handover.Handover, if it has one


def _write_atomic(path: str, text: str) -> None:
    d = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".py")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _elements(ident: dict, slot: dict, blocks) -> dict:
    """The loop's locals of every output port: one per element (``ik__y0_1``)."""
    from legcosim.blocks.kernel import port_names

    out = {}
    for (n, pi) in slot:
        w = blocks[n].out_widths[pi]
        out[(n, pi)] = [f"{ident[n]}__{x}" for x in port_names("y", pi, w)]
    return out


def _selected(elems: list[str], sel) -> list[str]:
    if sel is None:
        return elems
    if isinstance(sel, int):
        return [elems[sel]]
    return elems[sel]


INLINE_LINES = 12  # kernels of at most this many statements (and no functions) are inlined


def _native(k) -> bool:
    return bool(getattr(k, "ints", ()) or getattr(k, "imports", ()) or
                getattr(k, "escapes", False))


def _inline(k, stmts: str) -> bool:
    """Whether the loop holds these statements itself rather than calling a function of
    them: short ones without function calls (sources, sums, gains, mux, a monitor), and
    native kernels. Copies and a few operations cost nothing inlined, and they compile fast
    either way."""
    return _native(k) or "raise StopSimulation" in stmts or (not k.functions and len(
        [ln for ln in stmts.splitlines() if ln.strip()]) <= INLINE_LINES)


def _open(body: list, period: int, mark: str | None, comment: str | None = None) -> str:
    """Start a block's statements in the loop's ``body``: the ``comment`` line, the guard of
    its sample ``period`` (ticks), the ``mark`` of a block that may fail; return the
    indentation of its statements."""
    pad = "        "
    if comment:
        body.append(pad + comment)
    if period != 1:
        body.append(f"{pad}if k % {period} == 0:")
        pad += "    "
    if mark:
        body.append(pad + mark)
    return pad


@functools.lru_cache(maxsize=None)  # the module this process imported: read once
def _module_source(mod: str) -> str:
    """The source hash of an imported module (part of the cache key: numba does not notice
    when a function that a cached loop calls changes)."""
    spec = importlib.util.find_spec(mod)
    with open(spec.origin, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


_NAMES = re.compile(r"(?<![\w.])(self\.[A-Za-z_]\w*|[uy]\d+(?:_\d+)?)\b")


_KERNEL_MEMO: dict = {}  # this process's kernel modules, by everything they are made of


def _kernel_function(stmts: str, state: tuple, outputs: list[str], functions: tuple
                     ) -> tuple[str, list, list, list, list] | None:
    """:func:`_make_kernel_function`, once per process for the same arguments (the 15
    motors of a muscle diagram, every run of a search)."""
    key = (stmts, tuple(state), tuple(outputs), tuple(functions))
    if key not in _KERNEL_MEMO:
        _KERNEL_MEMO[key] = _make_kernel_function(stmts, state, outputs, functions)
    return _KERNEL_MEMO[key]


def _make_kernel_function(stmts: str, state: tuple, outputs: list[str], functions: tuple
                          ) -> tuple[str, list, list, list, list] | None:
    """One kernel text as the source of a module with one numba function ``kf``: arguments
    ``t``, the inputs it reads (``u0``, ``u2_1``), the constants and state it reads
    (``self.X`` -> ``a__X``); it returns ``outputs`` and the state it assigns, in that order.
    The functions it calls come from their own modules (:func:`_helper`). Returns
    ``(source, inputs, attributes, assigned state, helper modules)`` or ``None`` for no
    statements."""
    text = textwrap.dedent(stmts).strip("\n")
    if not text.strip():
        return None
    from legcosim.blocks.kernel import assigned

    stored = assigned(text)
    ins, attrs = {}, {}
    for m in _NAMES.finditer(text):
        w = m.group(1)
        if w.startswith("self."):
            attrs.setdefault(w[5:], None)
        elif w[0] == "u":
            ins.setdefault(w, None)
    ins = sorted(ins, key=lambda w: tuple(int(x) for x in w[1:].split("_")))
    attrs = list(attrs)
    bad = stored - set(state)
    if bad:
        raise TypeError(f"kernel assigns self.{sorted(bad)[0]}, which is not in its state")
    written = [a for a in attrs if a in stored]
    body = re.sub(r"(?<![\w.])self\.([A-Za-z_]\w*)", r"a__\1", text)
    rets = list(outputs) + [f"a__{a}" for a in written]
    args = ", ".join(["t"] + ins + [f"a__{a}" for a in attrs])
    src = _HEADER + ["from legcosim.runner.compiled import helper", ""]
    mods: list = []
    for f in functions:
        fname, _ftext, fmods = _helper(f)
        mods += [m for m in fmods if m not in mods]
        src.append(f"{f.__name__} = helper({fname!r}, {f.__name__!r})")
    src += ["", "", "@numba.njit(cache=True)", f"def kf({args}):"]
    src += ["    " + ln for ln in body.splitlines()]
    src.append(f"    return ({''.join(r + ', ' for r in rets)})" if rets else "    return 0.0")
    return "\n".join(src) + "\n", ins, attrs, written, mods


_SEEN: set = set()  # the modules this process found in numba's cache


@functools.cache
def _numba_version() -> str:
    return importlib.metadata.version("numba")


def _key(text: str, tag: str) -> str:
    """The cache key of a generated module: its text, ``tag`` and the versions."""
    return hashlib.sha256("\n".join([_FORMAT, tag, text, _numba_version(), np.__version__,
                                     sys.version]).encode()).hexdigest()[:20]


def _load(d: str, kind: str, text: str, tag: str):
    """The module of ``text`` in the cache folder ``d`` (``<kind>_<hash>.py``), imported
    under a name of its own (numba's cache finds a function's module through
    ``sys.modules``); ``(module, cached)`` where ``cached``: numba's cache holds it."""
    key = _key(text, tag)
    path = os.path.join(d, f"{kind}_{key}.py")
    name = f"legcosim_{kind}_{key}"
    mod = _imported(path, name)
    fn = "loop" if kind == "loop" else "kf"
    pyc = os.path.join(d, "__pycache__")
    cached = path in _SEEN or (mod is not None and bool(getattr(mod, fn).signatures)) or (
        os.path.exists(path) and os.path.isdir(pyc) and any(
            f.startswith(f"{kind}_{key}.") and f.endswith(".nbi") for f in os.listdir(pyc)))
    if cached:  # (once in numba's cache, always: no listing of the cache folder per run)
        _SEEN.add(path)
    if not os.path.exists(path):
        _write_atomic(path, text)
    return path, name, mod, cached


def _write_once(path: str, text: str) -> None:
    if not os.path.exists(path):
        _write_atomic(path, text)


def _import(path: str, name: str, mod):
    if mod is None:
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return mod


def prepare(system, comp, cols, slot, label: str = "diagram",
            notify: Callable[[str], None] | None = None,
            only_if_cached: bool = False) -> Prepared | None:
    """Generate, load (compiling it unless cached) and warm up the loop. Call after every
    block's ``setup`` (the constants are read then). ``only_if_cached``: return ``None``
    instead of compiling. ``compile_s`` is the whole time taken here (importing numba,
    generating, compiling or loading from the cache).

    Each distinct kernel text becomes one numba function in a module of its own (the 15
    motors of a muscle diagram share one), which the loop calls with the locals of its
    inputs, constants and state; each function a kernel calls is one more module
    (:func:`_helper`), shared by every kernel that calls it (the QP solver of the stance and
    the swing allocation, the leg plant's RK4 step); so a diagram compiles its loop and
    only the kernels and functions no other diagram compiled before."""
    from legcosim.blocks.kernel import port_names

    t_start = time.perf_counter()
    order, driver, period = comp["order"], comp["driver"], comp["period"]
    blocks = system.blocks
    ident = codegen.identifiers(order)
    out_local = _elements(ident, slot, blocks)
    d = cache_dir()
    os.makedirs(d, exist_ok=True)
    consts, state, body_o, body_u, kmods = {}, {}, [], [], {}
    ints, imports = {}, {}
    for bi, n in enumerate(order):
        blk = blocks[n]
        k = blk.kernel()
        kints = set(getattr(k, "ints", ()))
        for mod, names in getattr(k, "imports", ()):
            imports.setdefault(mod, set()).update(names)
        # the schedule index of a block that may raise, kept for a failure's report
        # (and in W[1], which outlives an exception numba raises out of the loop)
        text_k = k.outputs + k.update
        mark = f"where = {bi}; W[1] = {bi}" if (k.functions or any(
            op in text_k for op in ("raise", "/", "%", "**", "math."))) else None
        funcs, numbers = {}, {}  # (refused as ever: two functions of one name, a constant
        for f in k.functions:    # of two values; each is compiled in a module of its own)
            _collect(f, funcs, numbers)
        prefix = f"{ident[n]}__"
        ins = {}
        for pi in range(len(blk.in_ports)):
            _ci, s, si = driver[(n, pi)]
            src = _selected(out_local[(s.block, si)], s.sel)
            ins.update(zip(port_names("u", pi, blk.in_widths[pi]), src))
        ynames = [y for pi in range(len(blk.out_ports))
                  for y in port_names("y", pi, blk.out_widths[pi])]
        outs = [x for pi in range(len(blk.out_ports)) for x in out_local[(n, pi)]]
        tn = type(blk).type_name or type(blk).__name__
        for body, stmts, what, ys in ((body_o, k.outputs, "outputs", ynames),
                                      (body_u, k.update, "update", [])):
            if _inline(k, stmts):  # a few statements: into the loop itself
                lines = _renamed(stmts, prefix, tuple(ins.items()), tuple(zip(ynames, outs)))
                if not lines:
                    continue
                for a in k.names():
                    if re.search(rf"\bself\.{a}\b", stmts):
                        (ints if a in kints else state if a in k.state else consts
                         ).setdefault((n, a), f"{prefix}a{a}")
                lines = [ln if ln.strip() != "raise StopSimulation" else
                         ln.replace("raise StopSimulation", "status = 4\n" +
                                    ln[:len(ln) - len(ln.lstrip())] + "break")
                         for ln in lines]
                lines = "\n".join(lines).splitlines()
                pad = _open(body, period[n], mark, f"# {n} ({tn}): {what}")
                body += [pad + ln for ln in lines]
                if what == "update" and getattr(k, "escapes", False):
                    body += [f"{pad}if {prefix}tescape != 0:",
                             f"{pad}    status = 3", f"{pad}    where = {bi}",
                             f"{pad}    code = {prefix}tescape", f"{pad}    break"]
                continue
            made = _kernel_function(stmts, k.state, ys, tuple(k.functions))
            if made is None:
                continue
            text, used, attrs, written, helpers = made
            for hname, htext in helpers:  # (before the kernel module that imports them)
                _write_once(os.path.join(d, hname), htext)
            if text not in kmods:
                kmods[text] = (f"kf{len(kmods)}", _load(d, "kern", text, ""))
            fname = kmods[text][0]
            for a in attrs:
                (state if a in k.state else consts).setdefault((n, a), f"{prefix}a{a}")
            args = ", ".join(["t"] + [ins[u] for u in used] + [f"{prefix}a{a}" for a in attrs])
            targets = (outs if what == "outputs" else []) + [f"{prefix}a{a}" for a in written]
            call = f"{fname}({args})"
            if targets:
                call = f"{''.join(x + ', ' for x in targets)}= {call}"
            pad = _open(body, period[n], mark)
            body.append(f"{pad}{call}  # {n} ({tn}): {what}")
    for (n, name) in ints:
        if not isinstance(getattr(blocks[n], name), (int, np.integer)):
            raise TypeError(f"block '{n}': kernel integer '{name}' is not an integer")
    for (n, name) in list(consts) + list(state):
        v = getattr(blocks[n], name)
        if isinstance(v, (bool, int, float, np.floating, np.integer)):
            continue
        raise TypeError(f"block '{n}': kernel attribute '{name}' is {type(v).__name__}, "
                        "not a number")
    # (no diagram name in the text: diagrams of one structure share the loop and its cache)
    src = [f"# legcosim compiled step loop: {len(order)} blocks (generated)",
           "import math", "import numba", "from legcosim.blocks.base import StopSimulation",
           "from legcosim.runner.compiled import kernel"]
    src += [f"from {mod} import {', '.join(sorted(names))}" for mod, names in imports.items()]
    src.append("")
    for text, (fname, (path, mname, _m, _c)) in kmods.items():
        src.append(f"{fname} = kernel({os.path.basename(path)!r}, {mname!r})")
    src += ["", "", "@numba.njit(cache=True)",
            "def loop(k0, k1, N, h, P, Q, X, V, T, j, le, W):"]
    consts_l, state_l, ints_l = list(consts), list(state), list(ints)
    for i, key in enumerate(consts_l):
        src.append(f"    {consts[key]} = P[{i}]")
    for i, key in enumerate(ints_l):
        src.append(f"    {ints[key]} = Q[{i}]")
    for i, key in enumerate(state_l):
        src.append(f"    {state[key]} = X[{i}]")
    locs = [x for key in sorted(slot, key=slot.get) for x in out_local[key]]
    for i, name in enumerate(locs):
        src.append(f"    {name} = V[{i}]")
    # status: 0 ok, 2 a non-finite output, 3 a native kernel escaped, 4 a monitor stopped
    # the run (``raise StopSimulation`` of an inlined kernel, in the block ``where``)
    # W: the tick, the block and the trace row reached, for an exception that numba raises
    # out of the loop (its locals are lost then)
    src += ["    status = 0", "    where = -1", "    code = 0", "    k = k0", "    W[2] = j",
            "    while k < k1:", "        t = k * h", "        W[0] = k"]
    src += body_o
    src.append("        if k % le == 0:")
    src.append("            T[j, 0] = t")
    ci = 1
    for key in cols:
        for x in out_local[key]:
            src.append(f"            T[j, {ci}] = {x}")
            ci += 1
    src.append("            j += 1")
    src.append("            W[2] = j")
    if locs:
        src.append("        chk = " + " + ".join(f"({x} - {x})" for x in locs[:1]))
        for x in locs[1:]:
            src.append(f"        chk += {x} - {x}")
        src += ["        if chk != 0.0:", "            status = 2", "            break"]
    src += ["        if k == N:", "            break"]
    src += body_u
    src += ["        k += 1"]
    for i, key in enumerate(state_l):
        src.append(f"    X[{i}] = {state[key]}")
    for i, name in enumerate(locs):
        src.append(f"    V[{i}] = {name}")
    src += ["    return j, k, status, where, code", ""]
    text = "\n".join(src)
    deps = "\n".join(_module_source(mod) for mod in sorted(imports))
    path, name, mod, cached = _load(d, "loop", text, deps)
    if only_if_cached and not cached:
        return None
    if not cached and notify is not None:
        new = sum(not c for _f, (_p, _n, _m, c) in kmods.values())
        notify(f"compiling the step loop of {label} ({len(order)} blocks, {new} new "
               f"kernel{'s' if new != 1 else ''}; once, then cached)")
    mod = _import(path, name, mod)
    import numba  # noqa: F401 - the generated module needs it

    P = np.array([float(getattr(blocks[n], a)) for n, a in consts_l], dtype=np.float64)
    X = np.array([float(getattr(blocks[n], a)) for n, a in state_l], dtype=np.float64)
    Q = np.array([int(getattr(blocks[n], a)) for n, a in ints_l], dtype=np.int64)
    V = np.zeros(len(locs))
    T0 = np.zeros((1, ci))
    mod.loop(0, 0, 0, float(system.step), P, Q, X.copy(), V.copy(), T0, 0, 1,
             np.zeros(3, dtype=np.int64))  # compile or load
    widths = [blocks[n].out_widths[pi] for (n, pi) in sorted(slot, key=slot.get)]
    return Prepared(loop=mod.loop, P=P, X=X, V=V, consts=consts_l, state=state_l, source=text,
                    path=path, compiled=not cached, compile_s=time.perf_counter() - t_start,
                    widths=widths, Q=Q, ints=ints_l, comp=comp, cols=cols, slot=slot,
                    label=label)


def helper(filename: str, fn: str):
    """Function ``fn`` of a helper module in the cache folder (what a kernel module binds)."""
    name = f"legcosim_{filename[:-3]}"
    return getattr(_cached_module(os.path.join(cache_dir(), filename), name), fn)


def kernel(filename: str, name: str):
    """The ``kf`` of a kernel module in the cache folder (what a generated loop calls)."""
    return _cached_module(os.path.join(cache_dir(), filename), name).kf


def _cached_module(path: str, name: str):
    """Module ``name`` from ``path``, imported once."""
    return _import(path, name, _imported(path, name))


def _imported(path: str, name: str):
    """Module ``name`` if it is imported from ``path``, else None (the same text from another
    cache folder: ``LEGCOSIM_CACHE_DIR`` changed within the process)."""
    mod = sys.modules.get(name)
    return mod if getattr(mod, "__file__", None) == path else None
