"""The command line's guard against ``exit()`` called by native code inside a run.

An FMU that is not isolated and calls ``exit(0)`` in its doStep would end ``legcosim run``
with status 0, no message and no run folder. While a run is in progress
(:func:`runner.stream.current`), this C-level exit handler (``__cxa_atexit``, registered once
per process through ctypes; glibc) lets the run's stream flush every finished row and mark
the run failed (:meth:`runner.stream.Stream.exited`), writes that one line to stderr, removes
the FMU extraction folders and ends the process with status 1. At the interpreter's normal
shutdown the handler is run (doing nothing) and dropped with ``__cxa_finalize`` while Python
still lives: a ctypes callback must not run after the interpreter is gone. A forked child
(a worker) never acts on its parent's run.
"""
from __future__ import annotations

import atexit
import os
import shutil

_hook: dict = {}


def _on_exit(arg) -> None:  # noqa: ARG001 - __cxa_atexit's argument
    from . import stream

    s = stream.current()
    if s is None or s.pid != os.getpid():  # no run in progress here (or a forked child)
        return
    try:
        line = s.exited(0)
    except BaseException as e:  # noqa: BLE001 - the process ends here in any case
        line = f"run failed: the process exited during the run ({type(e).__name__})"
    try:
        os.write(2, (line + "\n").encode("utf-8", "replace"))
        from .fmu import archive

        for folder in archive.live_folders():  # the extraction folders, as on every exit
            shutil.rmtree(folder, ignore_errors=True)
    finally:
        os._exit(1)


def install() -> bool:
    """Register the exit handler once per process; False where it cannot be (no glibc)."""
    if "ok" in _hook:
        return _hook["ok"]
    _hook["ok"] = False
    try:
        import ctypes

        libc = ctypes.CDLL(None)
        reg, fin = libc.__cxa_atexit, libc.__cxa_finalize
        import pyarrow.parquet  # noqa: F401 - loaded first: its own exit handlers run after ours
    except (OSError, AttributeError, ImportError):
        return False
    cb_type = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
    cb = cb_type(_on_exit)
    token = ctypes.create_string_buffer(1)  # our "DSO handle": only compared, never read
    reg.argtypes = [cb_type, ctypes.c_void_p, ctypes.c_void_p]
    fin.argtypes = [ctypes.c_void_p]
    if reg(cb, None, ctypes.addressof(token)) != 0:
        return False
    _hook.update(cb=cb, token=token, ok=True)
    atexit.register(lambda: fin(ctypes.addressof(token)))
    return True
