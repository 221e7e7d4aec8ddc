"""The command line's guards against native code inside a run that calls ``exit()`` or hangs.

An FMU that is not isolated and calls ``exit(0)`` in its doStep would end ``legcosim run``
with status 0, no message and no run folder. While a run is in progress
(:func:`runner.stream.current`), this C-level exit handler (``__cxa_atexit``, registered once
per process through ctypes; glibc) lets the run's stream flush every finished row and mark
the run failed (:meth:`runner.stream.Stream.exited`), writes that one line to stderr, removes
the FMU extraction folders and ends the process with status 1. At the interpreter's normal
shutdown the handler is run (doing nothing) and dropped with ``__cxa_finalize`` while Python
still lives: a ctypes callback must not run after the interpreter is gone. A forked child
(a worker) never acts on its parent's run.

Native code that never returns (an FMU's endless loop) would also make Ctrl-C and SIGTERM
useless, since Python's signal handler runs only between bytecodes: :func:`watch_signals`
notices such a signal from a thread and, when the run does not stop at a tick boundary
within a few seconds, ends it as failed and interrupted with its rows (exit 130 / 143).
"""
from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import sys
import time

_hook: dict = {}


def _end(line: str, status: int) -> None:
    """One line to stderr, the FMU extraction folders removed, the process ended."""
    try:
        os.write(2, (line + "\n").encode("utf-8", "replace"))
        from .fmu import archive

        for folder in archive.live_folders():  # the extraction folders, as on every exit
            shutil.rmtree(folder, ignore_errors=True)
    finally:
        os._exit(status)


def _on_exit(arg) -> None:  # noqa: ARG001 - __cxa_atexit's argument
    from . import stream

    s = stream.current()
    if s is None or s.pid != os.getpid():  # no run in progress here (or a forked child)
        return
    try:
        line = s.exited(0)
    except BaseException as e:  # noqa: BLE001 - the process ends here in any case
        line = f"run failed: the process exited during the run ({type(e).__name__})"
    _end(line, 1)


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


GRACE_S = 3.0  # a signal not handled at a tick boundary within this: native code hangs


@contextlib.contextmanager
def watch_signals(grace: float = GRACE_S):
    """While the body runs (``legcosim run``): SIGINT/SIGTERM also wake a watcher thread at
    once, from C (``signal.set_wakeup_fd``), even when the main thread is stuck in native
    code and Python's handler cannot run. If the handler has not seen the signal within
    ``grace`` seconds while a run streams and no write is in progress, the run is abandoned:
    its stream flushes every finished row and marks it failed and interrupted, naming the
    block and time (:meth:`runner.stream.Stream.hung`), one line goes to stderr, the FMU
    extraction folders are removed and the process exits 130 / 143."""
    import signal
    import socket
    import threading

    from . import signals, stream

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    r, w = socket.socketpair()
    w.setblocking(False)
    try:
        old = signal.set_wakeup_fd(w.fileno(), warn_on_full_buffer=False)
    except (ValueError, OSError):
        r.close()
        w.close()
        yield
        return
    done = threading.Event()
    main = threading.main_thread().ident
    woken = {"n": signals.handled()}

    def watch():
        while True:
            try:
                data = r.recv(64)
            except OSError:
                return
            if done.is_set() or not data:
                return
            for signum in data:
                if signum not in (signal.SIGINT, signal.SIGTERM):
                    continue
                woken["n"] += 1
                deadline = time.monotonic() + grace
                while time.monotonic() < deadline and signals.handled() < woken["n"]:
                    time.sleep(0.02)
                s = stream.current()
                if done.is_set() or signals.handled() >= woken["n"] or s is None \
                        or signals.in_critical():
                    continue
                name = signal.Signals(signum).name
                try:
                    line = s.hung(name, sys._current_frames().get(main), grace)
                except BaseException as e:  # noqa: BLE001 - the process ends here in any case
                    line = f"stopped by {name}: the run did not return ({type(e).__name__})"
                _end(line, 128 + signum)

    t = threading.Thread(target=watch, name="legcosim-signal-watch", daemon=True)
    t.start()
    try:
        yield
    finally:
        done.set()
        try:
            signal.set_wakeup_fd(old)
        finally:
            try:
                w.send(b"\0")
            except OSError:
                pass
            t.join(1.0)
            r.close()
            w.close()
