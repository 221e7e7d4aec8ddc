"""Run a block in a worker process, so that a crash, ``exit()`` or hang inside it (an FMU's
native code) ends the run as *failed* instead of ending or freezing legcosim.

:func:`isolate` turns a block instance into a proxy: the instance keeps its ports, widths,
name and sample period (the master sees no difference), while ``setup``, ``outputs``,
``update``, ``reset``, ``failure``, ``stop_request`` and ``close`` are sent to a copy of the block built in a
worker process (``python -m legcosim.runner.engine.isolate``, its own session so that a terminal's
Ctrl-C reaches only legcosim, killed when legcosim dies). Values go through a pipe as raw
float64 (the time, then the inputs concatenated; the outputs back the same way).

Containment:

* the worker dies (a segfault, ``exit()``, ``abort()``): the call raises :class:`IsolationError`
  naming the block, the call, the simulated time and how the worker ended;
* ``timeout`` seconds pass without an answer to one call (a hang): the worker is killed and
  the call raises the same way;
* the worker's stdout and stderr (an FMU that prints) go to a temporary file, never to
  legcosim's output; the last lines are appended to the error message of a crash;
* SIGINT/SIGTERM while waiting for the worker raise in legcosim as usual (the run stops at
  that tick); ``close`` then ends the worker.

Errors the block raises in the worker (a :class:`~legcosim.blocks.base.BlockError`, a
:class:`~legcosim.blocks.base.StopSimulation`, ...) are raised again in legcosim with the same
type (when it can be rebuilt from its message) and message.
"""
from __future__ import annotations

import ctypes
import importlib
import os
import pickle
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from legcosim.blocks.base import BlockError

# operations (first byte of a request)
_SETUP, _OUTPUTS, _UPDATE, _RESET, _FAILURE, _CLOSE = b"S", b"O", b"U", b"R", b"F", b"C"
_STOP_REQUEST = b"T"
_NAMES = {_SETUP: "setup", _OUTPUTS: "outputs", _UPDATE: "update", _RESET: "reset",
          _FAILURE: "failure", _CLOSE: "close", _STOP_REQUEST: "stop_request"}
# replies: b"K" + float64 payload, b"P" + pickle, b"E" + pickled (module, class, message)
_CLOSE_WAIT = 5.0  # seconds a worker gets to close before it is killed
MAX_FRAME = 1 << 28  # bytes of one reply (outputs, a pickled error): more is a broken worker
_POLL_S = 0.1  # how often a wait for the worker checks that it lives
_DEAD_GRACE_S = 0.3  # after the worker ended: the rest of a reply it wrote may still come


class IsolationError(BlockError):
    """The worker process of an isolated block died, or did not answer in time."""


def _describe(rc: int | None) -> str:
    if rc is None:
        return "it stopped answering"
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = f"signal {-rc}"
        return f"it was killed by {name}"
    if rc == 0:
        return "it exited with status 0 (exit() inside the model?)"
    return f"it exited with status {rc}"


class Isolated:
    """The parent side of an isolated block (see the module doc)."""

    def __init__(self, block, factory: tuple, timeout: float | None = None,
                 label: str | None = None):
        self.block = block
        self.factory = factory      # (module, class name, name, dt, values): picklable
        self.timeout = timeout
        self._label = label
        self.proc: subprocess.Popen | None = None
        self.conn: Connection | None = None
        self.capture: str | None = None
        self.folder: str | None = None
        self._dead: str | None = None

    @property
    def label(self) -> str:
        return self._label or f"block '{self.block.name}'"

    # -- the worker ------------------------------------------------------------------------
    def _start(self) -> None:
        r_req, w_req = os.pipe()
        r_rep, w_rep = os.pipe()
        # the worker's own temp folder (its FMU extraction lands there, so that it goes even
        # when the worker is killed) holding the file that takes its stdout and stderr
        self.folder = tempfile.mkdtemp(prefix="legcosim_worker_")
        self.capture = os.path.join(self.folder, "output.log")
        fd = os.open(self.capture, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "legcosim.runner.engine.isolate", str(r_req), str(w_rep),
                 str(os.getpid())],
                stdin=subprocess.DEVNULL, stdout=fd, stderr=fd, pass_fds=(r_req, w_rep),
                start_new_session=True, close_fds=True,
                env=dict(os.environ, TMPDIR=self.folder))
        except BaseException:
            os.close(w_req)
            os.close(r_rep)
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = self.capture = None
            raise
        finally:
            os.close(fd)
            os.close(r_req)
            os.close(w_rep)
        self._w = Connection(w_req, readable=False)
        self.conn = Connection(r_rep, writable=False)
        b = self.block
        self._send(b"I" + pickle.dumps((self.factory, list(b.in_widths),
                                        list(b.out_widths), b.dt)), "start", None)
        self._reply("start", None)

    def _tail(self, n: int = 3) -> str:
        if not self.capture:
            return ""
        try:
            with open(self.capture, "rb") as f:
                f.seek(0, 2)
                f.seek(max(0, f.tell() - 4000))
                lines = f.read().decode("utf-8", "replace").strip().splitlines()
        except OSError:
            return ""
        lines = [x.strip() for x in lines if x.strip()][-n:]
        return ("; its output: " + " | ".join(x[:200] for x in lines)) if lines else ""

    def _fail(self, what: str, t, how: str) -> IsolationError:
        at = f" at t={t!r}" if t is not None else ""
        self._dead = (f"{self.label}: the worker process died during {what}{at}: {how}"
                      f"{self._tail()}")
        return IsolationError(self._dead)

    def _send(self, msg: bytes, what: str, t) -> None:
        try:
            self._w.send_bytes(msg)
        except (BrokenPipeError, OSError):
            raise self._fail(what, t, _describe(self._reap())) from None

    def _reply(self, what: str, t):
        data = self._frame(what, t)
        kind, body = data[:1], data[1:]
        if kind == b"K":
            return body
        if kind == b"P":
            return pickle.loads(body)
        mod, cls, msg = pickle.loads(body)
        raise _rebuild(mod, cls, msg)

    def _frame(self, what: str, t, deadline: float | None = None) -> bytes:
        """One reply frame (``multiprocessing.Connection``'s: a 4-byte big-endian length, or
        -1 and an 8-byte one, then the bytes), read with a deadline and a length check: a
        worker that died (even when a child of it keeps the pipe open) or wrote part of a
        frame and ended, or that says nothing for ``timeout`` seconds, fails the call
        instead of making legcosim wait forever."""
        if deadline is None and self.timeout is not None:
            deadline = time.monotonic() + self.timeout
        head = self._read(4, what, t, deadline)
        (n,) = struct.unpack("!i", head)
        if n == -1:
            (n,) = struct.unpack("!Q", self._read(8, what, t, deadline))
        if not 0 < n <= MAX_FRAME:
            self._kill()
            raise self._fail(what, t, f"it sent a frame of {n} bytes (at most {MAX_FRAME}; "
                             "killed)")
        return self._read(n, what, t, deadline)

    def _read(self, n: int, what: str, t, deadline: float | None) -> bytes:
        import select

        fd = self.conn.fileno()
        buf = bytearray()
        dead_at = None
        while len(buf) < n:
            ready, _, _ = select.select([fd], [], [], _POLL_S)
            if ready:
                chunk = os.read(fd, n - len(buf))
                if not chunk:  # every writer gone
                    raise self._fail(what, t, _describe(self._reap()) +
                                     (f" after {len(buf)} of {n} bytes of its answer"
                                      if buf else ""))
                buf += chunk
                continue
            now = time.monotonic()
            if self.proc is not None and self.proc.poll() is not None:
                dead_at = dead_at or now  # the worker is gone; a child of it may hold the
                if now - dead_at > _DEAD_GRACE_S:  # pipe: what it wrote is all there is
                    rc = self.proc.returncode
                    self._kill()
                    raise self._fail(what, t, _describe(rc) + (
                        f", leaving {len(buf)} of {n} bytes of its answer" if buf else ""))
            if deadline is not None and now > deadline:
                self._kill()
                raise self._fail(what, t, f"no answer within {self.timeout or 0:g} s (killed)")
        return bytes(buf)

    def _reap(self, wait: float = 2.0) -> int | None:
        if self.proc is None:
            return None
        try:
            return self.proc.wait(wait)
        except subprocess.TimeoutExpired:
            return None

    def _kill(self) -> None:
        """Kill the worker and every process it started (its session's process group)."""
        if self.proc is None:
            return
        _kill_group(self.proc)
        if self.proc.poll() is None:
            try:
                self.proc.kill()
            except OSError:
                pass
            self._reap(5.0)

    def _call(self, op: bytes, t, u=()) -> bytes:
        if self._dead is not None:
            raise IsolationError(self._dead)
        if self.proc is None:
            self._start()
        what = _NAMES[op]
        if u:
            payload = np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in u])
            msg = op + struct.pack("d", t) + payload.tobytes()
        else:
            msg = op + struct.pack("d", t if t is not None else 0.0)
        self._send(msg, what, t)
        try:
            return self._reply(what, t)
        except (KeyboardInterrupt, SystemExit):
            # interrupted while the worker works (or hangs): it cannot be trusted any more
            self._kill()
            self._dead = f"{self.label}: the worker process was stopped during {what}"
            raise

    # -- the block's methods ---------------------------------------------------------------
    def setup(self) -> None:
        if self.proc is not None:  # set up before: start afresh
            self.close()
        self._dead = None
        self._call(_SETUP, None)
        w = list(self.block.out_widths)
        self._split = np.cumsum(w)[:-1].tolist()
        self._scalar = all(x == 1 for x in w)

    def outputs(self, t, *u):
        y = np.frombuffer(self._call(_OUTPUTS, t, u), dtype=float)
        if self._scalar:
            return tuple(y.tolist())
        return tuple(float(p[0]) if len(p) == 1 else p.copy() for p in np.split(y, self._split))

    def update(self, t, *u) -> None:
        self._call(_UPDATE, t, u)

    def reset(self) -> None:
        if self.proc is None or self._dead is not None:
            self.setup()
            return
        self._call(_RESET, None)

    def failure(self):
        if self.proc is None or self._dead is not None:
            return None
        return self._call(_FAILURE, None)

    def stop_request(self):
        if self.proc is None or self._dead is not None:
            return None
        return self._call(_STOP_REQUEST, None)

    def close(self) -> None:
        proc, self.proc = self.proc, None
        try:
            if proc is not None and proc.poll() is None and self._dead is None:
                try:
                    self._w.send_bytes(_CLOSE + struct.pack("d", 0.0))
                    self.proc = proc  # (read by _frame: whether the worker lives)
                    self._frame("close", None, time.monotonic() + _CLOSE_WAIT)
                except (EOFError, OSError, IsolationError):
                    pass
                finally:
                    self.proc = None
            if proc is not None:
                try:
                    proc.wait(_CLOSE_WAIT)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                _kill_group(proc)  # what the worker started and left (it may hold the pipe)
        finally:
            for c in (getattr(self, "_w", None), self.conn):
                if c is not None:
                    try:
                        c.close()
                    except OSError:
                        pass
            self.conn = None
            self._w = None
            if self.folder:
                shutil.rmtree(self.folder, ignore_errors=True)
                self.folder = self.capture = None


def _kill_group(proc) -> None:
    """SIGKILL to the process group of ``proc`` (a worker: the leader of its own session),
    so that no process it started outlives it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (OSError, ProcessLookupError):
        pass


def _rebuild(mod: str, cls: str, msg: str) -> BaseException:
    """The worker's exception, rebuilt in legcosim (a BlockError if the type cannot be)."""
    try:
        typ = getattr(importlib.import_module(mod), cls)
        if isinstance(typ, type) and issubclass(typ, Exception):
            return typ(msg)
    except Exception:  # noqa: BLE001 - any failure: fall back to a BlockError
        pass
    return BlockError(f"{cls}: {msg}")


def isolate(block, factory: tuple, timeout: float | None = None) -> Isolated:
    """Run ``block`` in a worker process from now on. ``factory`` is ``(module, class name,
    name, dt, keyword arguments)`` that rebuild the block in the worker (without isolation).
    Instance attributes shadow the block's methods, so the master calls the proxy."""
    iso = Isolated(block, factory, timeout)
    block.setup, block.outputs, block.update = iso.setup, iso.outputs, iso.update
    block.reset, block.failure, block.close = iso.reset, iso.failure, iso.close
    block.stop_request = iso.stop_request
    block.isolated = iso
    return iso


def isolate_rebuilt(block, ctor: tuple, drop: tuple = (), timeout: float | None = None):
    """:func:`isolate` with a worker that rebuilds ``block`` from its constructor arguments
    ``ctor = (name, dt, keyword arguments)`` without the keywords in ``drop`` (those that
    asked for isolation). A block isolated already stays as it is."""
    if getattr(block, "isolated", None) is not None:
        return block.isolated
    name, dt, values = ctor
    values = {k: v for k, v in values.items() if k not in drop}
    return isolate(block, (type(block).__module__, type(block).__qualname__, name, dt, values),
                   timeout)


# ---- the worker ---------------------------------------------------------------------------

def _die_with_parent(parent: int) -> bool:
    """Ask the kernel to kill this worker when legcosim dies; False if it is dead already."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG (Linux)
    except (OSError, AttributeError):
        pass
    return os.getppid() == parent


def _worker(r_fd: int, w_fd: int, parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if not _die_with_parent(parent):
        return
    req = Connection(r_fd, writable=False)
    rep = Connection(w_fd, readable=False)
    blk: Any = None
    nin: list[int] = []
    while True:
        try:
            data = req.recv_bytes()
        except (EOFError, OSError):
            break
        op = data[:1]
        try:
            if op == b"I":
                (mod, cls, name, dt, values), in_w, out_w, dt = pickle.loads(data[1:])
                blk = getattr(importlib.import_module(mod), cls)(name, dt, **values)
                blk.in_widths, blk.out_widths, blk.dt = in_w, out_w, dt
                nin = list(np.cumsum(in_w)[:-1]) if in_w else []
                rep.send_bytes(b"K")
                continue
            t = struct.unpack_from("d", data, 1)[0]
            if op in (_OUTPUTS, _UPDATE):
                flat = np.frombuffer(data, dtype=float, offset=9)
                parts = np.split(flat, nin) if blk.in_widths else []
                u = [float(p[0]) if len(p) == 1 else p.copy()
                     for p, w in zip(parts, blk.in_widths)]
                if op == _OUTPUTS:
                    y = blk.outputs(t, *u)
                    flat_y = np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in y]) \
                        if len(y) else np.zeros(0)
                    rep.send_bytes(b"K" + flat_y.tobytes())
                else:
                    blk.update(t, *u)
                    rep.send_bytes(b"K")
            elif op == _SETUP:
                blk.setup()
                rep.send_bytes(b"K")
            elif op == _RESET:
                blk.reset()
                rep.send_bytes(b"K")
            elif op == _FAILURE:
                rep.send_bytes(b"P" + pickle.dumps(blk.failure()))
            elif op == _STOP_REQUEST:
                rep.send_bytes(b"P" + pickle.dumps(blk.stop_request()))
            elif op == _CLOSE:
                if blk is not None:
                    blk.close()
                rep.send_bytes(b"K")
                break
        except BaseException as e:  # noqa: BLE001 - every error goes back to legcosim
            rep.send_bytes(b"E" + pickle.dumps((type(e).__module__, type(e).__qualname__,
                                                str(e))))
            if isinstance(e, (SystemExit, KeyboardInterrupt)):
                break
    sys.stdout.flush()


if __name__ == "__main__":
    _worker(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]))
