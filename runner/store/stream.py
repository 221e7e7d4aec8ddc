"""Streaming a run's traces to disk while it runs: its trace file grows as it goes, and a
killed process leaves a readable partial run.

A :class:`Stream` is the engine's ``on_chunk`` hook (:meth:`runner.engine.master.System.run`, with
``keep=False`` from the command line: the run then keeps no rows in memory). It hands every
finished row to a :class:`runner.store.tracewriter.TraceWriter`, which appends them in row groups to
the run's ``traces.parquet`` in the staging folder of its :class:`runner.store.folder.RunFolder`
(a thread encodes them while the loop goes on), and also, for a run that does not reach its
end, to Parquet parts. About every ``INTERVAL_S`` seconds of wall time
(``$LEGCOSIM_STREAM_INTERVAL``) the rows since the last flush become one complete part
``traces.parts/part-NNNNNN.parquet`` (written under a hidden name, fsynced, renamed into
place) and ``run.json`` is rewritten with ``status: "incomplete"``, the rows and the last
time flushed. The first flush puts this incomplete run in place of ``--out`` (by rename, as
the final publish does; see :class:`runner.store.folder.RunFolder`), so a run killed within its
first ``INTERVAL_S`` leaves ``--out`` as it was. At the end the trace file is closed and the
whole run is published as usual, replacing the incomplete one (traces.parquet, traces.csv
when asked, a final run.json; no parts). So SIGKILL or a power cut leaves ``--out`` either
as it was or holding an incomplete run with everything up to the last flush, which
:func:`runner.store.folder.read_run` refuses unless asked (``--incomplete``). A signal that arrives
while the hook hands rows over waits for it, then stops the run.

Native code that calls ``exit()`` inside the run (an FMU's doStep, not isolated) would end the
process with status 0 and write nothing: :meth:`Stream.exited` flushes every finished row and
marks the run ``failed`` naming the block and time; the command line calls it from a C-level
exit handler (:mod:`runner.cli.guard`). A segfault cannot run Python code: the CLI's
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

from legcosim.runner.core import signals
from legcosim.runner.core.files import atomic_write
from legcosim.runner.core.files import fsync_dir as _fsync_dir
from .tracewriter import PARTS, TraceWriter, WriteError  # noqa: F401 - WriteError: api's

INTERVAL_S = 1.0  # wall time between flushes (and before the first one)
FLUSH_WAIT_S = 30.0  # the last flush of a run that ends inside (exit(), a hang)


def interval() -> float:
    """``$LEGCOSIM_STREAM_INTERVAL`` (seconds; 0: after every chunk of ticks), else
    ``INTERVAL_S``."""
    try:
        v = float(os.environ.get("LEGCOSIM_STREAM_INTERVAL", INTERVAL_S))
    except ValueError:
        return INTERVAL_S
    return v if v >= 0 else INTERVAL_S


def part_names(folder: str, parts: int | None = None) -> list[str]:
    """The paths of an incomplete run's parts, in order; ``parts``: how many run.json
    records (a later one, of a flush killed between renaming its part into place and
    rewriting run.json, is not part of the run yet)."""
    d = os.path.join(folder, PARTS)
    names = sorted(n for n in os.listdir(d) if n.startswith("part-") and n.endswith(".parquet"))
    if parts is not None:
        names = names[:parts]  # (numbered from 1 on, as written)
    return [os.path.join(d, n) for n in names]


def read_parts(folder: str, parts: int | None = None, columns: list[str] | None = None):
    """The rows of an incomplete run's ``traces.parts`` as one DataFrame (parts in order;
    a part left half-written by a power cut ends the list; ``parts`` as for
    :func:`part_names`; ``columns``: only these), or None when no part is readable."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = []
    for p in part_names(folder, parts):
        try:
            tables.append(pq.read_table(p, columns=columns))
        except Exception:  # noqa: BLE001 - a torn last part: keep what came before
            break
    if not tables:
        return None
    df = pa.concat_tables(tables).to_pandas()
    return df if columns is None else df[list(columns)]


class Stream:
    """The ``on_chunk`` hook that streams a run into ``folder`` (a :class:`RunFolder`);
    ``meta`` is what ``run.json`` says about the run while it is incomplete. Use it as a
    context manager (:func:`current` names it while the run goes on); :meth:`finish` closes
    the trace file of a run that ended."""

    def __init__(self, folder, meta: dict, every: float | None = None, planned: int = 0):
        self.folder, self.meta = folder, dict(meta)
        self.planned = planned  # the rows the run logs if it reaches its end
        self.interval = interval() if every is None else every
        self.run_id = uuid.uuid4().hex
        self.pid = os.getpid()
        self.t0 = time.monotonic()
        self.last = self.t0
        self.T: np.ndarray | None = None  # the trace array of the last call
        self.writer: TraceWriter | None = None
        self.home: str | None = None  # the incomplete run's folder: hidden beside --out until
        #                               the first flush puts it in place of --out
        self.started = False  # the incomplete run is in place of --out
        self.columns: list[str] = []
        self.flushed = 0      # rows on disk in parts (run.json says so)
        self.parts = 0
        self.hook_s = 0.0     # time the run spent in this hook

    @property
    def error(self) -> str | None:
        """Why streaming into ``--out`` stopped (a full disk, ``--out`` changed), or None."""
        return self.writer.part_error if self.writer is not None else None

    @property
    def rows(self) -> int:
        """Rows handed to the trace file so far."""
        return self.writer.rows if self.writer is not None else 0

    # -- the engine's hook ------------------------------------------------------------------
    def __call__(self, T: np.ndarray, j: int, columns: list[str]) -> None:
        t0 = time.perf_counter()
        before = signals.received()
        with signals.critical():  # a signal waits until the rows are handed over
            if self.writer is None:
                self._open(columns)
            self.T = T
            self._take(T[:j])
            now = time.monotonic()
            if now - self.last >= self.interval:
                self.last = now
                self.writer.flush(dict(status="incomplete"))
        self.hook_s += time.perf_counter() - t0
        signals.raise_held(before)

    def _take(self, rows: np.ndarray) -> None:
        """The rows not handed over yet (later than the last one: the engine may show a row
        again after an interruption)."""
        w = self.writer
        if len(rows) and not rows[0, 0] > w.t_last:
            rows = rows[np.searchsorted(rows[:, 0], w.t_last, side="right"):]
        if len(rows):
            w.add(rows)

    def finish(self, columns: list[str]) -> None:
        """The run (whose columns are ``columns``) ended: its last rows and the trace file's
        footer (raises :class:`runner.store.tracewriter.WriteError`)."""
        if self.writer is None:  # the run ended before its first tick: an empty table
            self._open(columns)
        self.writer.close()

    def close(self) -> None:
        """Stop the writer if it still runs; remove the incomplete run's folder if it never
        went in place of --out."""
        if self.writer is not None:
            self.writer.abandon()
        if self.home is not None and not self.started:
            shutil.rmtree(self.home, ignore_errors=True)
            self.home = None

    # -- internals ------------------------------------------------------------------------
    def _open(self, columns) -> None:
        rf = self.folder
        self.columns = list(columns)
        try:
            self.home = tempfile.mkdtemp(prefix=f".{rf.base}.staging-", dir=rf.parent)
            os.mkdir(os.path.join(self.home, PARTS))
            self.writer = TraceWriter(os.path.join(rf.staging, "traces.parquet"),
                                      self.columns,
                                      parts_dir=lambda: os.path.join(self.home, PARTS),
                                      on_flush=self._flushed, planned=self.planned)
        except Exception as e:  # noqa: BLE001 - OSError, or pyarrow's: the run stops
            raise WriteError(e) from None

    def _flushed(self, info: dict) -> None:
        """A part is in place (in the writer thread): run.json says so; the first time, the
        incomplete run goes in place of --out."""
        rf = self.folder
        self._write_meta(self.home, info)
        _fsync_dir(os.path.join(self.home, PARTS))
        _fsync_dir(self.home)
        if not self.started:
            rf.check_target()  # --out may have changed since the run started: no streaming
            rf.streamed_id = self.run_id
            rf.put_in_place(self.home, hold=False)  # (no signal is raised in this thread)
            self.home, self.started = rf.out, True
        self.flushed, self.parts = info["rows"], info["parts"]

    def _write_meta(self, folder: str, info: dict) -> None:
        status = info["status"]
        meta = dict(self.meta, status=status, run_id=self.run_id, pid=self.pid,
                    columns=list(self.columns), rows=info["rows"], parts=info["parts"],
                    t_flushed=info["t_flushed"], traces=PARTS)
        if status == "incomplete":
            meta["reason"] = ("the process writing this run stopped before its end (killed, a "
                              "power cut or a crash): the traces up to the last flush are in "
                              f"{PARTS}/")
        meta.update(info.get("extra") or {})
        text = json.dumps(meta, indent=2, default=str) + "\n"
        atomic_write(os.path.join(folder, "run.json"), lambda p: _write_text_synced(p, text))

    # -- exit() inside the run --------------------------------------------------------------
    def __enter__(self) -> "Stream":
        _current["stream"] = self
        return self

    def __exit__(self, *exc) -> None:
        if _current["stream"] is self:
            _current["stream"] = None
        self.close()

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
        ok = False
        if self.writer is not None:
            if T is not None and isinstance(j, int) and 0 <= j <= len(T):
                self._take(T[:j])  # with the rows of the chunk in progress, finished before
            elif T is None and self.T is not None:  # the compiled loop (no Python frame): its
                # rows so far are those with a time (a row is written whole, then blocks
                # update; the array's other rows are NaN)
                self._take(self.T[np.flatnonzero(self.T[:, 0] > self.writer.t_last)])
            if t is None and self.writer.rows:
                t = self.writer.t_last
        who = f" in block '{block}'" if block else ""
        reason = why(who)
        extra = dict(failed_at=t, failed_block=block, reason=reason)
        if interrupted:
            extra["interrupted"] = True
        try:
            if self.writer is None:
                self._open(self.columns or ["time"])
            ok = self.writer.flush(dict(status="failed", extra=extra), wait=FLUSH_WAIT_S)
        except WriteError:
            ok = False
        kept = (f"traces up to t = {self.writer.t_last:.6g} s kept in {self.folder.shown}"
                if ok and self.flushed else "no traces kept")
        at = f"t = {t:.6g} s" if t is not None else "an unknown time"
        return f"{self.meta.get('diagram', 'run')}: run failed at {at}{who}: {reason}; {kept}"


def _write_text_synced(path: str, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _where_in_loop(frame):
    """(block, time, trace array, rows finished) of the block call in progress, from the
    Python frames from ``frame`` outwards: the block method's ``self``, and the step loop's
    walker (:class:`runner.engine.loop.Loop`): its tick, trace array and next row (the compiled
    walker keeps them in ``W``, with the block it called); None for what is not found."""
    from legcosim.blocks.base import Block

    from legcosim.runner.engine.loop import Loop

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
    :mod:`runner.cli.guard`), or None."""
    return _current["stream"]
