"""Compiling block kernel functions with numba: once per function, cached on disk.

:func:`address` compiles one kernel function (``outputs(p, s, u, y, t)`` or
``update(p, s, u, t)``, :mod:`legcosim.blocks.kernel`) for its one signature over C-contiguous
float64 arrays, and gives the address of its native entry point, which the generic loop
(:mod:`.nbloop`) calls through a function pointer. The module-level functions a kernel calls
(found from the names its code uses, recursively) are compiled with it
(``numba.extending.register_jitable``), so a user's block and its helpers compile as written.

Cache: numba's on-disk cache, in a folder of its own per function, named by a digest of the
function's source and of every helper it reaches (a helper edited in another file is a new
digest, which numba's own cache, keyed by the function's file alone, would not see) and the
numba, numpy and Python versions. So a new diagram, an include or a structural edit compiles
nothing new; only a new or edited function pays for its own compile. The folder:
``$LEGCOSIM_CACHE_DIR``, else ``$XDG_CACHE_HOME/legcosim`` or ``~/.cache/legcosim``.

A kernel is compiled without numba's reference counting (``_nrt=False``) when it can be:
the arrays it is given belong to the plan, and counting references to them at every call
(two atomic operations per array) was most of a small kernel's cost; one that makes arrays
of its own (a temporary ``A @ x``) is compiled with it. The loop passes every array without
its owner (:mod:`.nbloop`), so nothing is counted either way.

numba semantics chosen to match the interpreted path: ``error_model="numpy"`` (``x / 0.0`` is
inf, as for numpy scalars), and for kernels outside legcosim ``boundscheck=True`` (an index
out of range raises IndexError instead of reading memory; :func:`options`). This module imports numba when it is used, not when imported.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import importlib.util
import os
import shutil
import sys
import time
import types as pytypes
import warnings
from typing import Callable

_FORMAT = "legcosim kernel 3"  # change to invalidate every cached function
OUTPUTS, UPDATE = "outputs", "update"


class CompileError(Exception):
    """A kernel function numba cannot compile (the message is numba's first line)."""


def available() -> bool:
    """Whether numba is installed (without importing it: that takes half a second)."""
    return importlib.util.find_spec("numba") is not None


def cache_dir() -> str:
    d = os.environ.get("LEGCOSIM_CACHE_DIR")
    if not d:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        d = os.path.join(base, "legcosim")
    return d


def signature(which: str):
    """The numba signature of a kernel's ``outputs`` or ``update``."""
    from numba import types

    a = types.float64[::1]
    if which == OUTPUTS:
        return types.void(a, a, a, a, types.float64)
    return types.void(a, a, a, types.float64)


def _names(code):
    """The global (and attribute) names a code object and its nested ones use."""
    yield from code.co_names
    for c in code.co_consts:
        if isinstance(c, pytypes.CodeType):
            yield from _names(c)


def helpers(fn: Callable) -> list[Callable]:
    """The module-level Python functions ``fn`` calls, directly or through each other (in
    the order first reached; numba dispatchers and builtins are not helpers)."""
    seen: dict[int, Callable] = {}

    def visit(f):
        for n in _names(f.__code__):
            g = f.__globals__.get(n)
            if isinstance(g, pytypes.FunctionType) and id(g) not in seen and g is not fn:
                seen[id(g)] = g
                visit(g)

    visit(fn)
    return list(seen.values())


def _code_text(code) -> str:
    """What a code object computes, as text: its bytecode, names and constants (nested code
    objects likewise), not its line numbers or file name: an edit that changes what a
    function does changes this; moving it or editing a comment does not."""
    consts = [_code_text(c) if isinstance(c, pytypes.CodeType) else repr(c)
              for c in code.co_consts]
    return repr((code.co_code.hex(), code.co_names, code.co_varnames, code.co_freevars,
                 code.co_argcount, code.co_flags, consts))


_KEYS: dict[int, tuple[Callable, str]] = {}


@functools.cache
def _versions() -> tuple[str, str]:
    return importlib.metadata.version("numba"), importlib.metadata.version("numpy")


def _plain(v) -> bool:
    """A value numba freezes into the code as a constant, with a repr that is its value."""
    if isinstance(v, tuple):
        return all(_plain(x) for x in v)
    return v is None or isinstance(v, (bool, int, float, complex, str, bytes))


def _read_globals(f: Callable) -> list[str]:
    """What else of its module ``f``'s compiled code holds: the values of the module-level
    constants it reads (a layout index, a flag) and the source of the numba extensions it
    calls (an ``@intrinsic``; a dispatcher's Python function)."""
    out = []
    for n in sorted(set(_names(f.__code__))):
        if n not in f.__globals__:
            continue
        g = f.__globals__[n]
        if _plain(g):
            out.append(f"{n}={g!r}")
            continue
        inner = getattr(g, "_defn", None) or getattr(g, "py_func", None)
        if isinstance(inner, pytypes.FunctionType):  # (with the functions its code calls)
            out.append(f"{n}: " + "\0".join(_code_text(h.__code__)
                                             for h in [inner] + helpers(inner)))
    return out


def digest(fn: Callable) -> str:
    """The cache key of ``fn``: what it and every helper it reaches compute (their code
    objects), the constants and numba extensions they read (:func:`_read_globals`) and the
    versions."""
    hit = _KEYS.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    parts = [_FORMAT, sys.version, *_versions()]
    for f in [fn] + helpers(fn):
        parts += [f.__module__ or "", f.__qualname__, _code_text(f.__code__)]
        parts += _read_globals(f)
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:24]
    _KEYS[id(fn)] = (fn, key)
    return key


def options(f: Callable) -> dict:
    """numba's options for a kernel function or helper: numpy's error model always; bounds
    checks for code outside legcosim (a user's index out of range raises IndexError, as in
    Python); legcosim's own kernels index within the layouts their tests check, and compile
    and run faster without them."""
    own = (f.__module__ or "").startswith("legcosim.")
    return dict(error_model="numpy", boundscheck=not own)
_JITABLE: set[int] = set()
_DIGESTS: dict[int, tuple[Callable, str]] = {}  # kernel function -> its digest, for the locator
_LOCATOR = None


def _install_locator():
    """Put a locator in front of numba's for the kernel functions: their cache folder is
    ``kernels/<digest>`` and their source stamp the digest (numba's own stamp, the hash of the
    whole file, would recompile every kernel of a file when one changes)."""
    global _LOCATOR
    if _LOCATOR is not None:
        return
    from numba.core import caching

    base = getattr(caching, "UserProvidedCacheLocator", None) or \
        caching._UserProvidedCacheLocator  # (the name before numba 0.61)
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl

    class DigestLocator(base):
        def __init__(self, py_func, py_file, key):
            super().__init__(py_func, py_file)
            self._key = key
            self._cache_path = os.path.join(cache_dir(), "kernels", key)

        def get_source_stamp(self):
            return self._key

        @classmethod
        def from_function(cls, py_func, py_file):
            hit = _DIGESTS.get(id(py_func))
            if hit is None or hit[0] is not py_func:
                return None
            self = cls(py_func, py_file, hit[1])
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    impl._locator_classes.insert(0, DigestLocator)
    _LOCATOR = DigestLocator
_DONE: dict[tuple[int, str], tuple[int, object]] = {}
stats = {"compiled": 0, "loaded": 0, "seconds": 0.0}  # of this process
notes: list[str] = []  # what the cache did that a user should hear (taken by the engine)


def cache_refused() -> str | None:
    """Why the cache folder is not used (``None``: it is): it is made ``0700``; one that
    others may write to, or that another user owns, is refused (a planted entry would run
    as this user's code), and kernels are then compiled in memory only."""
    d = cache_dir()
    try:
        os.makedirs(d, mode=0o700, exist_ok=True)
        st = os.stat(d)
    except OSError as e:
        return f"cache folder {d} cannot be made ({e.strerror})"
    why = None
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        why = f"cache folder {d} belongs to another user"
    elif st.st_mode & 0o022:
        why = f"cache folder {d} is writable by other users"
    if why is not None and why not in _REFUSED:  # said once per process
        _REFUSED.add(why)
        notes.append(f"{why}: compiling without the cache")
    return why


_REFUSED: set[str] = set()


@contextlib.contextmanager
def numba_cache(folder: str):
    """numba's cache folder set to ``folder`` while dispatchers are made."""
    from numba.core import config

    old = config.CACHE_DIR
    config.CACHE_DIR = folder
    try:
        yield
    finally:
        config.CACHE_DIR = old


def address(fn: Callable, which: str) -> int:
    """The native address of ``fn`` compiled as a kernel's ``which`` (``outputs`` or
    ``update``); raises :class:`CompileError` when numba cannot compile it."""
    key = (id(fn), which)
    hit = _DONE.get(key)
    if hit is not None and hit[1] is not None and getattr(hit[1], "py_func", None) is fn:
        return hit[0]
    t0 = time.perf_counter()
    import numba
    from numba.extending import register_jitable

    for h in helpers(fn):
        if id(h) not in _JITABLE:
            register_jitable(**options(h))(h)
            _JITABLE.add(id(h))
    sig = signature(which)
    _install_locator()
    dkey = digest(fn)
    _DIGESTS[id(fn)] = (fn, dkey)
    why = cache_refused()
    folder = os.path.join(cache_dir(), "kernels", dkey)
    if why is None and os.path.isdir(folder):
        bad = _entry_mismatch(folder)
        if bad is not None:  # planted, corrupt or half-written: never loaded (unpickled)
            shutil.rmtree(folder, ignore_errors=True)
            notes.append(f"the cached kernel {fn.__module__}.{fn.__qualname__} {bad}; "
                         "deleted it and compiled it again")
    nrt, rebuilt = False, False  # without numba's reference counting when it compiles so
    while True:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", numba.NumbaWarning)  # (one it cannot cache)
                disp = numba.njit(sig, cache=why is None, _nrt=nrt, **options(fn))(fn)
            break
        except Exception as e:  # noqa: BLE001 - numba's typing errors are many classes
            typing = isinstance(e, numba.core.errors.NumbaError)
            if typing and not nrt:  # (it makes arrays or strings: with reference counting)
                nrt = True
                continue
            if not rebuilt and not typing and why is None and os.path.isdir(folder):
                # a corrupt or truncated cache entry (its own folder): rebuilt, and said
                shutil.rmtree(folder, ignore_errors=True)
                notes.append(f"the cached kernel {fn.__module__}.{fn.__qualname__} was "
                             f"unreadable ({type(e).__name__}); compiled it again")
                rebuilt, nrt = True, False
                continue
            first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()),
                         type(e).__name__)
            raise CompileError(first) from None
    cres = disp.overloads[sig.args]
    addr = int(cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name))
    _DONE[key] = (addr, disp)
    hits = sum(disp.stats.cache_hits.values())
    if why is None and not hits and os.path.isdir(folder):
        _seal(folder)  # the entry numba just wrote: its files' hashes, checked before use
    stats["loaded" if hits else "compiled"] += 1
    stats["seconds"] += time.perf_counter() - t0
    return addr


SEAL = "legcosim.sha256"  # in each kernel's cache folder: "SHA-256  name" per file


def _entry_files(folder: str) -> dict[str, str]:
    """The SHA-256 of every file of a kernel's cache folder but the seal (relative names)."""
    out = {}
    for root, _dirs, files in os.walk(folder):
        for f in files:
            rel = os.path.relpath(os.path.join(root, f), folder)
            if rel == SEAL or f.startswith(".tmp-"):
                continue
            h = hashlib.sha256()
            with open(os.path.join(root, f), "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
            out[rel] = h.hexdigest()
    return out


def _seal(folder: str) -> None:
    """Record the hashes of the files numba wrote into ``folder`` (atomically: a
    concurrent run sealing the same entry writes the same text or, if numba's bytes
    differ, the later seal wins and the other's files fail the check and are rebuilt)."""
    from legcosim.runner.core.files import atomic_write

    try:
        files = _entry_files(folder)
        text = "".join(f"{h}  {n}\n" for n, h in sorted(files.items()))
        def write(path: str) -> None:
            with open(path, "w") as fh:
                fh.write(text)

        atomic_write(os.path.join(folder, SEAL), write)
    except OSError:
        pass  # an unsealed entry is rebuilt by the next run: slower, never wrong


def _entry_mismatch(folder: str) -> str | None:
    """Why the cache entry ``folder`` is not used (None: every file is the one its seal
    records)."""
    try:
        with open(os.path.join(folder, SEAL)) as f:
            sealed = dict(reversed(ln.rstrip("\n").split("  ", 1)) for ln in f if ln.strip())
    except FileNotFoundError:
        return "had no record of its files' hashes"
    except (OSError, ValueError, UnicodeDecodeError):
        return "had an unreadable record of its files' hashes"
    try:
        files = _entry_files(folder)
    except OSError as e:
        return f"could not be read ({e.strerror})"
    if files != sealed:
        return "did not match the hashes recorded when it was written"
    return None


def known(fn: Callable) -> bool:
    """Whether ``fn`` is compiled in this process or waits in the cache (no compile)."""
    if any(k[0] == id(fn) and getattr(v[1], "py_func", None) is fn for k, v in _DONE.items()):
        return True
    folder = os.path.join(cache_dir(), "kernels", digest(fn))
    return os.path.isdir(folder) and any(f.endswith(".nbi") for _r, _d, fs in os.walk(folder)
                                         for f in fs)


def kernel_functions(blocks) -> list[tuple[str, str, str]]:
    """``(module, qualname, which)`` of the kernel functions of ``blocks`` (each once, in
    order): what :func:`compile_named` takes, in any process."""
    out: list[tuple[str, str, str]] = []
    for blk in blocks:
        try:
            k = blk.kernel() if hasattr(blk, "kernel") and hasattr(blk, "arrays") else None
        except Exception:  # noqa: BLE001 - a block that can say so only after setup
            k = None
        for f, which in ((getattr(k, "outputs", None), OUTPUTS),
                         (getattr(k, "update", None), UPDATE)):
            job = (f.__module__, f.__qualname__, which) if f is not None else None
            if job is not None and job not in out:
                out.append(job)
    return out


def compile_named(job: tuple[str, str, str]) -> bool:
    """Compile (or load) the kernel function ``(module, qualname, which)``; whether it
    compiled (False: numba cannot, or it was in the cache)."""
    import importlib

    module, name, which = job
    f = importlib.import_module(module)
    for part in name.split("."):
        f = getattr(f, part)
    before = stats["compiled"]
    try:
        address(f, which)
    except CompileError:
        return False
    return stats["compiled"] > before


def _size(f: Callable) -> int:
    """A measure of the work of compiling ``f``: the bytecode of it and its helpers."""
    return sum(len(g.__code__.co_code) for g in [f] + helpers(f))


def _importable(f: Callable) -> bool:
    """Whether another process finds ``f`` by its module and name (a module of a package,
    not a diagram's ``python:`` file loaded under a name of its own)."""
    mod = sys.modules.get(f.__module__ or "")
    spec = getattr(mod, "__spec__", None)
    return spec is not None and spec.name == f.__module__ and \
        "<locals>" not in f.__qualname__ and importlib.util.find_spec(f.__module__) is not None


def compile_all(jobs: list[tuple[Callable, str]], workers: int | None = None) -> None:
    """Compile (or load) every ``(function, which)``; the ones not in the cache are shared
    with a second process when there are several and a second core (each is compiled once,
    in one of the two; this process then loads the other's from the cache)."""
    todo = [(f, w) for f, w in jobs if not known(f)]
    workers = (os.cpu_count() or 1) - 1 if workers is None else workers
    far = []
    if workers >= 1 and len(todo) >= 4 and cache_refused() is None:
        todo.sort(key=lambda j: -_size(j[0]))
        load = {"here": 0, "there": 3000}  # (the other process starts: numba's import)
        here = []
        for f, w in todo:
            side = "there" if _importable(f) and load["there"] < load["here"] else "here"
            (far if side == "there" else here).append((f, w))
            load[side] += _size(f)
        todo = here
    child = None
    if far:  # a new interpreter (not multiprocessing: it would run a user's script again)
        import json
        import subprocess

        try:
            child = subprocess.Popen(
                [sys.executable, "-c", "from legcosim.runner.engine import jit; jit._worker()"],
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            child.stdin.write(json.dumps([[f.__module__, f.__qualname__, w]
                                          for f, w in far]).encode())
            child.stdin.close()
        except OSError:
            child, todo = None, todo + far
    try:
        for f, w in todo:
            try:
                address(f, w)
            except CompileError:
                pass  # (the engine asks again, and says why)
    finally:
        if child is not None:
            try:
                child.wait(timeout=600)
            except subprocess.TimeoutExpired:  # compiled here instead, when asked
                child.kill()
            except BaseException:
                child.kill()
                raise


def _worker() -> None:
    """The second compiling process of :func:`compile_all`: jobs as JSON on stdin."""
    import json

    for job in json.loads(sys.stdin.read()):
        try:
            compile_named(tuple(job))
        except Exception:  # noqa: BLE001 - the first process compiles it when it asks
            pass


def loop_module():
    """:mod:`.nbloop`, imported with numba's cache in this cache folder: ``loop/<digest of
    the versions>``, checked against its seal first (:func:`loop_ready` seals what the first
    call wrote); a mismatching entry is deleted, and compiled again."""
    mod = sys.modules.get("legcosim.runner.engine.nbloop")
    if mod is None:
        folder = _loop_folder()
        if cache_refused() is None and os.path.isdir(folder) and _entry_files(folder):
            bad = _entry_mismatch(folder)
            if bad is not None:  # planted, corrupt or half-written: never loaded
                shutil.rmtree(folder, ignore_errors=True)
                notes.append(f"the cached step loop {bad}; deleted it and compiled it again")
        with numba_cache(folder):
            from . import nbloop as mod
    return mod


@functools.cache
def _loop_folder() -> str:
    if cache_refused() is not None:
        import tempfile

        return tempfile.mkdtemp(prefix="legcosim-loop-")
    key = hashlib.sha256("\0".join([_FORMAT, sys.version, *_versions()]).encode())
    return os.path.join(cache_dir(), "loop", key.hexdigest()[:16])


def loop_ready(mod) -> None:
    """After the loop's first call: seal what numba wrote into its folder (nothing to do
    when it was loaded from a sealed entry)."""
    if cache_refused() is None and not sum(mod.run.stats.cache_hits.values()):
        _seal(_loop_folder())
