"""The compiled step loop: one numba function for a whole diagram of kernel blocks.

When every block of a diagram describes itself by a :class:`~legcosim.blocks.kernel.Kernel`
(plain float statements), :func:`prepare` writes the schedule as one Python module: the
kernels' helper functions (their source, unchanged) and a loop over ticks in which every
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
``$XDG_CACHE_HOME/legcosim`` or ``~/.cache/legcosim``.

Kernels that call native code (the ``fmu`` block's, :mod:`legcosim.runner.fmu.compiled`) add
three things, all generic: ``ints`` (attributes holding integers -- C addresses, sizes -- read
at run time from an int64 array ``Q``, so the cached machine code holds no address),
``imports`` (numba functions of other modules their statements call; the modules' source is
part of the cache key) and ``escapes`` (the ``update`` statements may set ``escape`` to a
nonzero code: the loop stops at that point and :mod:`legcosim.runner.handover` lets the
block's ``resume_update`` finish that update in Python; the run goes on interpreted). Such a
block may also say, by ``needs_python()``, that the next tick must run interpreted (its
initialization finishes in its first ``outputs`` call).
"""
from __future__ import annotations

import ast
import hashlib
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

_FORMAT = "legcosim compiled loop 2"  # change to invalidate every cached loop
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


def _function_source(f: Callable) -> str:
    src = textwrap.dedent(inspect.getsource(f))
    tree = ast.parse(src)
    fn = tree.body[0]
    fn.decorator_list = []
    return ast.unparse(fn)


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
    Q: np.ndarray = None   # integers (C addresses, sizes), in the order the loop reads them
    ints: list = None      # (block, attribute)
    comp: dict = None      # the schedule, the logged ports, the slots and the label: what the
    cols: list = None      # interpreted loop needs when a run hands over to it
    slot: dict = None
    label: str = ""
    handed: bool = False   # the interpreted loop holds the state now (no write_back)


def _write_atomic(path: str, text: str) -> None:
    d = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".py")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def prepare(system, comp, cols, slot, label: str = "diagram",
            notify: Callable[[str], None] | None = None,
            only_if_cached: bool = False) -> Prepared | None:
    """Generate, load (compiling it unless cached) and warm up the loop. Call after every
    block's ``setup`` (the constants are read then). ``only_if_cached``: return ``None``
    instead of compiling. ``compile_s`` is the whole time taken here (importing numba,
    generating, compiling or loading from the cache)."""
    from importlib.metadata import version

    t_start = time.perf_counter()
    order, driver, period = comp["order"], comp["driver"], comp["period"]
    blocks = system.blocks
    ident = codegen.identifiers(order)
    out_local = {(n, pi): f"{ident[n]}__y{pi}" for (n, pi) in slot}
    consts, state, body_o, body_u, funcs = [], [], [], [], {}
    ints, imports = [], {}
    for n in order:
        blk = blocks[n]
        k = blk.kernel()
        for f in k.functions:
            funcs.setdefault(f.__name__, f)
        prefix = f"{ident[n]}__"
        ins = {}
        for pi in range(len(blk.in_ports)):
            _ci, s, si = driver[(n, pi)]
            ins[f"u{pi}"] = out_local[(s.block, si)]
        outs = {f"y{pi}": out_local[(n, pi)] for pi in range(len(blk.out_ports))}
        kints = set(getattr(k, "ints", ()))
        for name in k.names():
            (ints if name in kints else state if name in k.state else consts).append((n, name))
        for mod, names in getattr(k, "imports", ()):
            imports.setdefault(mod, set()).update(names)
        tn = type(blk).type_name or type(blk).__name__
        for body, stmts, what in ((body_o, k.outputs, "outputs"), (body_u, k.update, "update")):
            lines = _rename(stmts, prefix, ins, outs)
            if not lines:
                continue
            pad = "        "
            body.append(f"{pad}# {n} ({tn}): {what}")
            if period[n] != 1:
                body.append(f"{pad}if k % {period[n]} == 0:")
                pad += "    "
            body += [pad + ln for ln in lines]
            if what == "update" and getattr(k, "escapes", False):
                body += [f"{pad}if {prefix}tescape != 0:",
                         f"{pad}    status = 3", f"{pad}    where = {order.index(n)}",
                         f"{pad}    code = {prefix}tescape", f"{pad}    break"]
    for (n, name) in ints:
        if not isinstance(getattr(blocks[n], name), (int, np.integer)):
            raise TypeError(f"block '{n}': kernel integer '{name}' is not an integer")
    for (n, name) in consts + state:
        v = getattr(blocks[n], name)
        if isinstance(v, (bool, int, float, np.floating, np.integer)):
            continue
        raise TypeError(f"block '{n}': kernel attribute '{name}' is {type(v).__name__}, "
                        "not a number")
    src = [f"# legcosim compiled step loop for {label}: {len(order)} blocks (generated)",
           "import math", "import numba"]
    src += [f"from {mod} import {', '.join(sorted(names))}" for mod, names in imports.items()]
    src.append("")
    for name, f in funcs.items():
        src += ["@numba.njit(cache=True)", _function_source(f), ""]
    src += ["@numba.njit(cache=True)",
            "def loop(k0, k1, N, h, P, Q, X, V, T, j, le):"]
    for i, (n, name) in enumerate(consts):
        src.append(f"    {ident[n]}__a{name} = P[{i}]")
    for i, (n, name) in enumerate(ints):
        src.append(f"    {ident[n]}__a{name} = Q[{i}]")
    for i, (n, name) in enumerate(state):
        src.append(f"    {ident[n]}__a{name} = X[{i}]")
    locs = [out_local[key] for key in sorted(slot, key=slot.get)]
    for i, name in enumerate(locs):
        src.append(f"    {name} = V[{i}]")
    src += ["    status = 0", "    where = -1", "    code = 0", "    k = k0", "    while k < k1:",
            "        t = k * h"]
    src += body_o
    src.append("        if k % le == 0:")
    src.append("            T[j, 0] = t")
    ci = 1
    for (n, pi) in cols:
        src.append(f"            T[j, {ci}] = {out_local[(n, pi)]}")
        ci += 1
    src.append("            j += 1")
    if locs:
        src.append("        chk = " + " + ".join(f"({x} - {x})" for x in locs[:1]))
        for x in locs[1:]:
            src.append(f"        chk += {x} - {x}")
        src += ["        if chk != 0.0:", "            status = 2", "            break"]
    src += ["        if k == N:", "            break"]
    src += body_u
    src.append("        k += 1")
    for i, (n, name) in enumerate(state):
        src.append(f"    X[{i}] = {ident[n]}__a{name}")
    for i, name in enumerate(locs):
        src.append(f"    V[{i}] = {name}")
    src += ["    return j, k, status, where, code", ""]
    text = "\n".join(src)
    deps = [_module_source(mod) for mod in sorted(imports)]
    key = hashlib.sha256("\n".join([_FORMAT, text, version("numba"), np.__version__,
                                    sys.version] + deps).encode()).hexdigest()[:20]
    d = cache_dir()
    os.makedirs(d, exist_ok=True)
    path = os.path.join(d, f"loop_{key}.py")
    name = f"legcosim_loop_{key}"
    mod = sys.modules.get(name)
    if mod is not None and getattr(mod, "__file__", None) != path:
        mod = None  # the same loop from another cache folder
    pyc = os.path.join(d, "__pycache__")
    cached = (mod is not None and bool(mod.loop.signatures)) or (
        os.path.exists(path) and os.path.isdir(pyc) and any(
            f.startswith(f"loop_{key}.") and f.endswith(".nbi") for f in os.listdir(pyc)))
    if only_if_cached and not cached:
        return None
    if not os.path.exists(path):
        _write_atomic(path, text)
    if not cached and notify is not None:
        notify(f"compiling the step loop of {label} ({len(order)} blocks; once, then cached)")
    if mod is None:  # numba's cache finds the functions' module through sys.modules
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    import numba  # noqa: F401 - the generated module needs it

    P = np.array([float(getattr(blocks[n], a)) for n, a in consts], dtype=np.float64)
    X = np.array([float(getattr(blocks[n], a)) for n, a in state], dtype=np.float64)
    Q = np.array([int(getattr(blocks[n], a)) for n, a in ints], dtype=np.int64)
    V = np.zeros(len(locs))
    T0 = np.zeros((1, 1 + len(cols)))
    mod.loop(0, 0, 0, float(system.step), P, Q, X.copy(), V.copy(), T0, 0, 1)  # compile/load
    return Prepared(loop=mod.loop, P=P, X=X, V=V, consts=consts, state=state, source=text,
                    path=path, compiled=not cached, compile_s=time.perf_counter() - t_start,
                    Q=Q, ints=ints, comp=comp, cols=cols, slot=slot, label=label)


def _module_source(mod: str) -> str:
    """The source of an imported module (part of the cache key: numba does not notice when
    a function that a cached loop calls changes)."""
    spec = importlib.util.find_spec(mod)
    with open(spec.origin, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def step_function(system, prep: Prepared, log_every: int):
    """A function with the interpreted loop's interface, ``fn(k0, k1, N, v, T, j) -> j``,
    running the compiled loop; a non-finite output raises :class:`codegen.Fail` as there.
    Blocks that escape or need Python for some ticks go through :mod:`.handover`."""
    h = float(system.step)
    loop, P, Q, X, V = prep.loop, prep.P, prep.Q, prep.X, prep.V
    hand = None
    if any(hasattr(system.blocks[n], "needs_python") or hasattr(system.blocks[n],
                                                                  "resume_update")
           for n in prep.comp["order"]):
        from .handover import Handover

        hand = Handover(system, prep)

    def fn(k0, k1, N, v, T, j):
        if hand is not None:
            k0, j = hand.before(k0, k1, N, v, T, j)
            if k0 >= k1:
                return j
        j, k, status, where, code = loop(k0, k1, N, h, P, Q, X, V, T, j, log_every)
        if status == 2:
            for i in range(len(V)):
                v[i] = float(V[i])
            raise codegen.Fail(k, -1, j, codegen.NonFinite(k))
        if status == 3:
            return hand.escaped(k, where, code, k1, N, v, T, j)
        return j

    return fn


def write_back(system, prep: Prepared) -> None:
    """Give the blocks their state after a compiled run (``pid.integral`` and the like)."""
    if prep.handed:  # the interpreted loop ran last: the blocks have it
        return
    for i, (n, name) in enumerate(prep.state):
        setattr(system.blocks[n], name, float(prep.X[i]))


