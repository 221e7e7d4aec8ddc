"""The command line's guards against native code inside a run that calls ``exit()`` or hangs.

An FMU that is not isolated and calls ``exit(0)`` in its doStep would end ``legcosim run``
with status 0, no message and no run folder. While a run is in progress
(:func:`runner.store.stream.current`), this C-level exit handler (``__cxa_atexit``, registered once
per process through ctypes; glibc) lets the run's stream flush every finished row and mark
the run failed (:meth:`runner.store.stream.Stream.exited`), writes that one line to stderr, removes
the FMU extraction folders and ends the process with status 1. At the interpreter's normal
shutdown the handler is run (doing nothing) and dropped with ``__cxa_finalize`` while Python
still lives: a ctypes callback must not run after the interpreter is gone. A forked child
(a worker) never acts on its parent's run.

Native code that never returns (an FMU's endless loop) would also make Ctrl-C and SIGTERM
useless, since Python's signal handler runs only between bytecodes: :func:`watch_signals`
notices such a signal from a thread and, when the run does not stop at a tick boundary
within half a second, ends it as failed and interrupted with its rows (exit 130 / 143).

An end that runs no handler at all (``_exit()``, a segfault, SIGKILL) is seen from outside:
:func:`observed` runs ``legcosim run`` in a forked child and marks the run folder incomplete
when the child ends without having reported the status it chose.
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
        from legcosim.runner.fmu import archive

        for folder in archive.live_folders():  # the extraction folders, as on every exit
            shutil.rmtree(folder, ignore_errors=True)
    finally:
        report(status)  # an observed child: this end is the one it chose
        os._exit(status)


def _on_exit(arg) -> None:  # noqa: ARG001 - __cxa_atexit's argument
    from legcosim.runner.store import stream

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


GRACE_S = 0.5  # a signal not handled at a tick boundary within this: native code hangs
# (a chunk of the compiled loop returns within milliseconds; the rest of the 2 s a stop may
# take is the flush of the rows and the exit, on a loaded machine)


@contextlib.contextmanager
def watch_signals(grace: float = GRACE_S):
    """While the body runs (``legcosim run``): SIGINT/SIGTERM also wake a watcher thread at
    once, from C (``signal.set_wakeup_fd``), even when the main thread is stuck in native
    code and Python's handler cannot run. If the handler has not seen the signal within
    ``grace`` seconds while a run streams and no write is in progress, the run is abandoned:
    its stream flushes every finished row and marks it failed and interrupted, naming the
    block and time (:meth:`runner.store.stream.Stream.hung`), one line goes to stderr, the FMU
    extraction folders are removed and the process exits 130 / 143."""
    import signal
    import socket
    import threading

    from legcosim.runner.core import signals
    from legcosim.runner.store import stream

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


# -- the observer: `legcosim run` watched from a parent process ------------------------------
# Native code can end the process with no exit handler running (``_exit()``, a segfault,
# SIGKILL): only a process outside can then say that the run did not finish. ``observed``
# forks; the child runs and, on every end it controls (its return, :func:`_end`), reports its
# exit status through a pipe before exiting. The parent forwards SIGINT/SIGTERM to it, waits,
# and when the child ended without a report marks the run folder incomplete and says so in
# one line: an ended process is never a success.
_report: dict = {"fd": None}
BACKSTOP_S = 5.0  # after a forwarded signal: the child is killed if it has not ended by then


def report(status: int) -> None:
    """In an observed child: tell the parent that the process ends with ``status`` on purpose
    (once; nothing elsewhere)."""
    fd = _report.pop("fd", None)
    _report["fd"] = None
    if fd is not None:
        try:
            os.write(fd, f"{int(status)}\n".encode())
        except OSError:
            pass


def observed(body, out: str, label: str, enabled: bool = True) -> int:
    """``body()`` (``legcosim run``'s work, returning its exit status) in a forked child
    observed from this process; see the comment above. ``out``: the run folder, ``label``:
    the diagram as the user named it. Without ``enabled`` (or ``fork``), ``body()`` here."""
    import signal

    if not enabled or not hasattr(os, "fork"):
        return body()
    r, w = os.pipe()
    parent = os.getpid()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: the run, dying with its parent
        os.close(r)
        _die_with(parent)
        _report["fd"] = w
        return body()  # main() reports the status it returns (or _end() the one it ends with)
    os.close(w)
    forwarded: dict = {}

    def forward(signum, frame):  # noqa: ARG001
        forwarded.setdefault("at", time.monotonic())
        forwarded.setdefault("sig", signum)
        try:
            os.kill(pid, signum)
        except OSError:
            pass

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        st = _wait(pid, forwarded)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    with os.fdopen(r, "rb") as f:
        said = f.read().decode("ascii", "replace").strip()
    code = os.waitstatus_to_exitcode(st)
    if said and said.lstrip("-").isdigit() and int(said) == code:
        return code  # an end the child chose (a status it reported)
    how = (f"was killed by {_signame(-code)}" if code < 0 else
           f"ended with status {code}" + (" (native code calling _exit()?)" if code == 0
                                          else ""))
    try:
        kept = mark_unfinished(out, pid, f"the legcosim process running the run {how} "
                               "before its end", label)
    except Exception as e:  # noqa: BLE001 - the line below is said in any case
        kept = f"{out} could not be marked ({type(e).__name__})"
    from legcosim.runner.core.errors import one_line

    print(one_line(f"{label}: run failed: the process running it {how} before the run's end "
                   "(an FMU's native code? run it with isolate: true or legcosim run "
                   f"--isolate-fmus); {kept}"), file=sys.stderr)
    sys.stderr.flush()
    if code < 0:  # die as the child did (a shell shows 139 for a segfault), with no core
        import resource

        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
        return 128 - code
    return code if code != 0 else 1


def _die_with(parent: int) -> None:
    """This (forked) process gets SIGKILL when its parent dies (Linux), as if one process."""
    import signal

    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent is gone already
        os._exit(128 + int(signal.SIGKILL))


def _wait(pid: int, forwarded: dict) -> int:
    """The child's wait status; a child that outlives a forwarded signal by BACKSTOP_S is
    killed."""
    import select
    import signal

    try:
        pidfd = os.pidfd_open(pid)  # readable when the child ends (Linux >= 5.3)
    except (AttributeError, OSError):
        pidfd = None
    try:
        while True:
            try:
                done, st = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                return 0
            if done:
                return st
            at = forwarded.get("at")
            if at is not None and time.monotonic() - at > BACKSTOP_S:
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
                forwarded["at"] = float("inf")
            if pidfd is not None:
                select.select([pidfd], [], [], 0.5)  # a forwarded signal wakes it too
            else:
                time.sleep(0.02)
    finally:
        if pidfd is not None:
            os.close(pidfd)


def _signame(n: int) -> str:
    import signal

    try:
        return signal.Signals(n).name
    except ValueError:
        return f"signal {n}"


def mark_unfinished(out: str, pid: int, reason: str, label: str = "") -> str:
    """After the process ``pid`` running a run into ``out`` ended without finishing: the
    incomplete run it streamed there says why; with none, and ``out`` free, an incomplete
    run without rows says it. Returns what is kept, for the one line."""
    import json

    from legcosim.runner.store import folder as store
    from legcosim.runner.core.errors import DiagramError
    from legcosim.runner.core.files import atomic_write

    out_abs = os.path.abspath(out)
    try:
        fd = store.take_lock(out_abs, f"--out {out}")
    except DiagramError:
        return f"{out} is locked by another process and was not marked"
    try:
        path = os.path.join(out_abs, "run.json")
        meta = None
        try:
            with open(path, "rb") as f:
                meta = json.loads(f.read(1 << 24))
        except (OSError, ValueError):
            pass
        if isinstance(meta, dict) and meta.get("pid") == pid and \
                meta.get("status") in ("incomplete", "failed"):
            meta.setdefault("reason", reason)
            if meta.get("status") == "incomplete":
                meta["reason"] = reason
            text = json.dumps(meta, indent=2, default=str) + "\n"

            def write(p):
                with open(p, "w") as f:
                    f.write(text)
                    f.flush()
                    os.fsync(f.fileno())
            atomic_write(path, write)
            t = meta.get("t_flushed")
            at = f"up to t = {t:.6g} s " if isinstance(t, (int, float)) else ""
            return f"traces {at}kept in {out}, marked {meta.get('status')}"
        if os.path.lexists(out_abs):
            return f"{out} is unchanged (no row of this run had reached it)"
        parent, base = os.path.split(out_abs)
        import tempfile

        home = tempfile.mkdtemp(prefix=f".{base}.staging-", dir=parent)
        os.mkdir(os.path.join(home, "traces.parts"))
        meta = {"status": "incomplete", "reason": reason, "pid": pid, "rows": 0, "parts": 0,
                "traces": "traces.parts", "columns": [], "versions": store.versions(),
                "diagram": label}
        store.write_meta(home, meta)
        os.rename(home, out_abs)
        store._fsync_dir(parent)
        return f"no row had reached the disk; {out} holds the run, marked incomplete"
    finally:
        store.release_lock(out_abs, fd)
