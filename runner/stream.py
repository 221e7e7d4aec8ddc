"""Streaming a run's traces to its folder while it runs, so that a killed process leaves a
readable partial run.

A :class:`Stream` is the engine's ``on_chunk`` hook (:meth:`runner.engine.System.run`).
About every ``INTERVAL_S`` seconds of wall time (``$LEGCOSIM_STREAM_INTERVAL``) it writes the
rows finished since the last flush as one Parquet file ``traces.parts/part-NNNNNN.parquet``
(each a complete file, written beside and renamed into place, fsynced) and rewrites
``run.json`` with ``status: "incomplete"``, the rows and the last time flushed. The first
flush puts this incomplete run in place of ``--out`` (by rename, as the final publish does;
see :class:`runner.store.RunFolder`), so a run killed within its first ``INTERVAL_S`` leaves
``--out`` as it was. At the end the whole run is published as usual and replaces the
incomplete one (traces.csv, traces.parquet and a final run.json; no parts). So SIGKILL or a
power cut leaves ``--out`` either as it was or holding an incomplete run with everything up
to the last flush, which :func:`runner.store.read_run` refuses unless asked
(``--incomplete``). A signal that arrives during a flush waits for it, then stops the run.

Native code that calls ``exit()`` inside the run (an FMU's doStep, not isolated) would end the
process with status 0 and write nothing: :meth:`Stream.exited` flushes every finished row and
marks the run ``failed`` naming the block and time; the command line calls it from a C-level
exit handler (:mod:`runner.cli_exit`). A segfault cannot run Python code: the CLI's
faulthandler prints where it happened, the process dies by the signal, and the folder holds
the incomplete run.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
import uuid

import numpy as np

from . import signals
from .files import atomic_write
from .files import fsync_dir as _fsync_dir

INTERVAL_S = 1.0  # wall time between flushes (and before the first one)
PARTS = "traces.parts"


def interval() -> float:
    """``$LEGCOSIM_STREAM_INTERVAL`` (seconds; 0: after every chunk of ticks), else
    ``INTERVAL_S``."""
    try:
        v = float(os.environ.get("LEGCOSIM_STREAM_INTERVAL", INTERVAL_S))
    except ValueError:
        return INTERVAL_S
    return v if v >= 0 else INTERVAL_S


def read_parts(folder: str, parts: int | None = None):
    """The rows of an incomplete run's ``traces.parts`` as one DataFrame (parts in order;
    a part left half-written by a power cut ends the list). ``parts``: how many run.json
    records; a later one (a flush killed between renaming its part into place and rewriting
    run.json) is not part of the run yet."""
    import pandas as pd

    d = os.path.join(folder, PARTS)
    names = sorted(n for n in os.listdir(d) if n.startswith("part-") and n.endswith(".parquet"))
    if parts is not None:
        names = names[:parts]  # (numbered from 1 on, as written)
    frames = []
    for n in names:
        try:
            frames.append(pd.read_parquet(os.path.join(d, n)))
        except Exception:  # noqa: BLE001 - a torn last part: keep what came before
            break
    if not frames:
        return None
    return pd.concat(frames, ignore_index=True)


class Stream:
    """The ``on_chunk`` hook that streams a run into ``folder`` (a :class:`RunFolder`);
    ``meta`` is what ``run.json`` says about the run while it is incomplete."""

    def __init__(self, folder, meta: dict, every: float | None = None):
        self.folder, self.meta = folder, dict(meta)
        self.interval = interval() if every is None else every
        self.run_id = uuid.uuid4().hex
        self.pid = os.getpid()
        self.t0 = time.monotonic()
        self.last = self.t0
        self.T: np.ndarray | None = None
        self.j = 0            # rows finished (handed over by the engine)
        self.flushed = 0      # rows on disk
        self.parts = 0
        self.started = False  # the incomplete run is in place of --out
        self.error: str | None = None  # why streaming stopped (a full disk, --out changed)
        self.columns: list[str] = []

    # -- the engine's hook ------------------------------------------------------------------
    def __call__(self, T: np.ndarray, j: int, columns: list[str]) -> None:
        self.T, self.j, self.columns = T, j, columns
        now = time.monotonic()
        if now - self.last >= self.interval:
            self.last = now
            before = signals.received()
            with signals.critical():  # a signal waits for the flush, then stops the run
                self.flush()
            signals.raise_held(before)

    def flush(self, status: str = "incomplete", extra: dict | None = None) -> bool:
        """Write the finished rows not yet on disk (and ``run.json``); False when streaming
        is off (an error, recorded in ``error``)."""
        if self.error is not None:
            return False
        try:
            if not self.started:
                self._start()
            out = self.folder.out
            if self.T is not None and self.j > self.flushed:
                self.parts += 1
                part = os.path.join(out, PARTS, f"part-{self.parts:06d}.parquet")
                rows = self.T[self.flushed:self.j]
                atomic_write(part, lambda p: _write_synced(rows, self.columns, p))
                self.flushed = self.j
            self._write_meta(out, status, extra)
            _fsync_dir(os.path.join(out, PARTS))
            _fsync_dir(out)
            return True
        except Exception as e:  # noqa: BLE001 - a safety net: the run goes on without it
            self.error = f"{type(e).__name__}: {e}"
            return False

    # -- internals ------------------------------------------------------------------------
    def _start(self) -> None:
        rf = self.folder
        rf.check_target()  # --out may have changed since the run started: then no streaming
        d = tempfile.mkdtemp(prefix=f".{rf.base}.staging-", dir=rf.parent)
        try:
            os.mkdir(os.path.join(d, PARTS))
            self._write_meta(d, "incomplete", None)
            rf.streamed_id = self.run_id
            rf.put_in_place(d)
        except BaseException:
            shutil.rmtree(d, ignore_errors=True)
            raise
        self.started = True

    def _write_meta(self, folder: str, status: str, extra: dict | None) -> None:
        t_last = float(self.T[self.flushed - 1, 0]) if self.T is not None and self.flushed \
            else None
        meta = dict(self.meta, status=status, run_id=self.run_id, pid=self.pid,
                    columns=list(self.columns), rows=self.flushed, parts=self.parts,
                    t_flushed=t_last, traces=PARTS)
        if status == "incomplete":
            meta["reason"] = ("the process writing this run stopped before its end (killed, a "
                              "power cut or a crash): the traces up to the last flush are in "
                              f"{PARTS}/")
        if extra:
            meta.update(extra)
        text = json.dumps(meta, indent=2, default=str) + "\n"
        atomic_write(os.path.join(folder, "run.json"), lambda p: _write_text_synced(p, text))

    # -- exit() inside the run --------------------------------------------------------------
    def __enter__(self) -> "Stream":
        _current["stream"] = self
        return self

    def __exit__(self, *exc) -> None:
        if _current["stream"] is self:
            _current["stream"] = None

    def exited(self, status: int) -> str:
        """The process is exiting inside the run (``exit(status)`` in native code): flush,
        mark the run failed, return the line to print."""
        return self._abandon(sys._getframe(1), lambda who: (
            f"native code{who} called exit({status}) during the run (an FMU's own code?); "
            "run the FMU with isolate: true (or legcosim run --isolate-fmus) to contain it"))

    def hung(self, signame: str, frame, grace: float) -> str:
        """A signal came and the run did not reach a tick boundary within ``grace`` seconds
        (``frame``: the main thread's, stuck in native code): flush, mark the run failed and
        interrupted, return the line to print."""
        return self._abandon(frame, lambda who: (
            f"stopped by {signame}: native code{who} did not return within {grace:g} s (an "
            "FMU hanging?); run the FMU with isolate: true and timeout: SECONDS to contain "
            "it"), interrupted=True)

    def _abandon(self, frame, why, interrupted: bool = False) -> str:
        block, t, T, j = _where_in_loop(frame)
        if T is not None and (self.T is None or T is self.T) and self.j <= j <= len(T):
            self.T, self.j = T, j  # with the rows of the chunk in progress, finished before
        elif T is None and self.T is not None:  # the compiled loop (no Python frame): its
            # rows so far are those with a time (a row is written whole, then blocks update)
            nan = np.flatnonzero(np.isnan(self.T[self.j:, 0]))
            self.j += int(nan[0]) if nan.size else len(self.T) - self.j
        if t is None and self.T is not None and self.j:
            t = float(self.T[self.j - 1, 0])
        who = f" in block '{block}'" if block else ""
        reason = why(who)
        extra = dict(failed_at=t, failed_block=block, reason=reason)
        if interrupted:
            extra["interrupted"] = True
        ok = self.flush("failed", extra)
        kept = (f"traces up to t = {float(self.T[self.flushed - 1, 0]):.6g} s kept in "
                f"{self.folder.shown}" if ok and self.flushed else "no traces kept")
        at = f"t = {t:.6g} s" if t is not None else "an unknown time"
        return f"{self.meta.get('diagram', 'run')}: run failed at {at}{who}: {reason}; {kept}"


def _write_synced(rows: np.ndarray, columns: list[str], path: str) -> None:
    """``rows`` as a Parquet file, one float column each (pyarrow directly: a third of the
    time pandas takes for a wide trace), on disk before it is renamed into place."""
    import pyarrow.parquet as pq

    from .arrow import float_table

    pq.write_table(float_table(columns, rows), path)
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _write_text_synced(path: str, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _where_in_loop(frame):
    """(block, time, trace array, rows finished) of the block call in progress, from the
    Python frames from ``frame`` outwards: the block method's ``self``, and the step loop's
    walker (:class:`runner.loop.Loop`): its tick, trace array and next row (the compiled
    walker keeps them in ``W``, with the block it called); None for what is not found."""
    from legcosim.blocks.base import Block

    from .loop import Loop

    f = frame
    block = t = T = j = None
    while f is not None:
        self_ = f.f_locals.get("self")
        if block is None and isinstance(self_, Block):
            block = self_.name
        if isinstance(self_, Loop) and f.f_code.co_name in ("_chunk_python",
                                                              "_chunk_compiled"):
            W = self_.W
            if f.f_code.co_name == "_chunk_python":
                k, j = f.f_locals.get("k"), f.f_locals.get("j")
            else:
                k, j = int(W[0]), int(W[3])
                b = int(W[2])
                if block is None and 0 <= b < len(self_.plan.order):
                    block = self_.plan.order[b]
            if isinstance(k, int):
                t = k * self_.plan.step
            if isinstance(j, int) and isinstance(f.f_locals.get("T"), np.ndarray):
                T = f.f_locals["T"]
            break
        f = f.f_back
    return block, t, T, j


_current: dict = {"stream": None}


def current() -> Stream | None:
    """The stream of the run in progress in this process (the CLI's exit guard asks it,
    :mod:`runner.cli_exit`), or None."""
    return _current["stream"]
