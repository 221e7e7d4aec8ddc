"""The trace file of a run, written as the run goes (used by :class:`runner.store.stream.Stream`).

The rows a run hands over are gathered column by column into row groups of a fixed number
of rows (:func:`group_rows`: about ``GROUP_BYTES`` of floats; more for a long run), and
a writer thread appends each full group to ``traces.parquet`` with
``pyarrow.parquet.ParquetWriter`` while the step loop goes on (pyarrow encodes without the
GIL). So a run holds at most a group being filled, one waiting and one being written (a run
whose writer is behind waits for it), and pyarrow's metadata of the groups written, which
it keeps for the file's footer (``METADATA_BYTES`` a column a group): for a long run the
groups grow with the square root of its rows, which keeps the two least together (a 600 s
run of 253 columns at 1 kHz: 93 groups of 6480 rows). The file is the same, byte for byte,
as :func:`write_table` makes of the whole table at once: its bytes depend on the rows and
the run's planned length alone, not on how fast the run went.

For a run killed before its end, the same rows also go to *parts*: complete Parquet files
``traces.parts/part-NNNNNN.parquet`` of the rows since the previous part (cheap to write: no
dictionary, no statistics), each written under a hidden name beside the parts' folder (so
that it holds finished parts only, also after a kill), fsynced and renamed into place
when the stream asks for it (:meth:`TraceWriter.flush`, about every second); the stream's
``on_flush`` callback then writes its ``run.json``. Parts and the callback run in the writer
thread, one after the other, so what ``run.json`` says is on disk; the run waits for them, so
every row it finished before a flush is on disk when it goes on.
"""
from __future__ import annotations

import math
import os
import queue
import threading
import time

import numpy as np

GROUP_BYTES = 4 << 20  # the floats of one row group: 4 MiB (2072 rows of 253 columns)
METADATA_BYTES = 1400  # pyarrow's metadata of one column of one row group, measured: about
#                        0.6 KB kept until the footer is written, 0.8 KB more while it is
PARTS = "traces.parts"
PART_OPTIONS = dict(use_dictionary=False, write_statistics=False, compression="snappy")


def group_rows(n_columns: int, n_rows: int = 0) -> int:
    """Rows per row group of a trace file with ``n_columns`` columns and ``n_rows`` rows (the
    run's planned length): ``GROUP_BYTES`` of floats, or for a long run
    ``sqrt(n_rows * METADATA_BYTES / 20)``, the size at which the groups in memory (about 2.5
    of them, 8 bytes a value) and the metadata of those written take the least together.
    Fixed by the columns and the planned length, so that a run's file does not depend on its
    timing."""
    base = min(65536, GROUP_BYTES // (8 * max(1, n_columns)))
    grow = math.isqrt(int(n_rows) * METADATA_BYTES // 20)
    return int(max(1024, base, min(grow, 1 << 20)))


def _schema(columns):
    import pyarrow as pa

    return pa.schema([(c, pa.float64()) for c in columns])


def _table(cols: np.ndarray, a: int, b: int, schema):
    """Rows ``a:b`` of the column-major block ``cols`` as an Arrow table (no copy; and not
    by ``pa.array``, which imports pandas: see runner/store/arrow.py)."""
    import pyarrow as pa

    return pa.Table.from_arrays([pa.Array.from_buffers(pa.float64(), b - a,
                                                       [None, pa.py_buffer(c[a:b])])
                                 for c in cols], schema=schema)


def write_table(path: str, columns: list[str], rows: np.ndarray,
                planned: int | None = None) -> None:
    """A whole float table (``rows``: one row per time) as a trace file, in the row groups of
    a streamed one (``planned``: the run's planned rows, default ``len(rows)``): the same
    bytes as a run that streamed these rows."""
    import pyarrow.parquet as pq

    schema = _schema(columns)
    cols = np.ascontiguousarray(rows.T) if rows.size else np.zeros((len(columns), 0))
    n = group_rows(len(columns), len(rows) if planned is None else planned)
    with pq.ParquetWriter(path, schema) as w:
        if cols.shape[1] == 0:
            w.write_table(_table(cols, 0, 0, schema))
        for a in range(0, cols.shape[1], n):
            w.write_table(_table(cols, a, min(a + n, cols.shape[1]), schema))


def _fsync(path: str) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


class WriteError(Exception):
    """The trace file could not be written (``cause``: the OSError, or what pyarrow raised)."""

    def __init__(self, cause: BaseException):
        super().__init__(str(cause))
        self.cause = cause


class TraceWriter:
    """Writes ``path`` (the run's ``traces.parquet``) and, while ``parts_dir()`` names a
    folder, the parts, in a thread. :meth:`add` and :meth:`flush` are called by one thread
    at a time (the run's, or the one that ends it), :meth:`close` at the end."""

    def __init__(self, path: str, columns: list[str], parts_dir, on_flush=None,
                 planned: int = 0):
        import pyarrow.parquet as pq

        self.path, self.columns = path, list(columns)
        self.schema = _schema(columns)
        self.n = group_rows(len(columns), planned)  # (planned: the run's rows, if it ends)
        self.parts_dir = parts_dir          # () -> the folder of the parts, or None: no parts
        self.on_flush = on_flush            # (info) -> None, after a part is in place
        self.rows = 0                       # rows handed over (added)
        self.t_last = -np.inf               # the time of the last row added
        self.error: WriteError | None = None  # the trace file failed: the run cannot be kept
        self.part_error: str | None = None  # the parts failed: streaming stopped
        self.parts = 0                      # parts in place
        self._cur = np.empty((len(columns), self.n))  # (pages in use when written)
        self._fill = 0                      # rows in _cur
        self._part_from = 0                 # rows of _cur already in parts
        self._part = None                   # the open part: (writer, hidden name, number)
        self._q: queue.Queue = queue.Queue(maxsize=1)
        self._file = pq.ParquetWriter(path, self.schema)
        self._thread = threading.Thread(target=self._work, name="legcosim-trace-writer",
                                        daemon=True)
        self._thread.start()

    # -- the run's side -------------------------------------------------------------------
    def add(self, rows: np.ndarray) -> None:
        """Rows (one per time, ``time`` first) after those added before."""
        self._check()
        i, m = 0, len(rows)
        while i < m:
            k = min(m - i, self.n - self._fill)
            self._cur[:, self._fill:self._fill + k] = rows[i:i + k].T
            self._fill += k
            i += k
            if self._fill == self.n:
                self._put(("group", self._cur, self.n, self._part_from))
                self._cur = np.empty((len(self.columns), self.n))
                self._fill = self._part_from = 0
        if m:
            self.rows += m
            self.t_last = float(rows[-1, 0])

    def flush(self, info: dict, wait: float | None = None) -> bool:
        """A part of the rows added since the previous one, then ``on_flush(info)`` (with
        ``rows`` and ``t_flushed`` added), in the writer thread; returns when they are done
        (on disk), or after ``wait`` seconds. False when they did not happen (in time)."""
        self._check()
        info = dict(info, rows=self.rows, t_flushed=self.t_last if self.rows else None)
        self._put(("part", self._cur, self._part_from, self._fill))
        self._part_from = self._fill
        done = threading.Event()
        self._put(("flush", info, done))
        deadline = None if wait is None else time.monotonic() + wait
        while not done.wait(0.5):
            if not self._thread.is_alive() or (deadline is not None
                                               and time.monotonic() > deadline):
                return False
        self._check()
        return self.part_error is None

    def close(self) -> None:
        """The last rows and the file's footer; raises :class:`WriteError` when the trace file
        could not be written."""
        if self._fill or self.rows == 0:  # (rows after the last part need no part now)
            self._put(("group", self._cur, self._fill, self._fill))
        self._put(("close",))
        self._thread.join()
        self._check()

    def abandon(self) -> None:
        """Stop without finishing the file (a run that failed to start, an error)."""
        if self._thread.is_alive():
            try:
                self._q.put(("stop",), timeout=60)
            except queue.Full:
                return
            self._thread.join(60)

    def _put(self, item) -> None:
        while True:  # a bounded queue: the run waits for a writer that is behind
            try:
                self._q.put(item, timeout=1.0)
                return
            except queue.Full:
                self._check()
                if not self._thread.is_alive():
                    raise WriteError(RuntimeError("the trace writer stopped")) from None

    def _check(self) -> None:
        if self.error is not None:
            raise self.error

    # -- the writer thread ----------------------------------------------------------------
    def _work(self) -> None:
        while True:
            item = self._q.get()
            kind = item[0]
            if kind == "stop":
                return
            try:
                if kind == "group":
                    _, cols, n, part_from = item
                    if self.error is None:
                        self._file.write_table(_table(cols, 0, n, self.schema))
                    self._to_part(cols, part_from, n)
                elif kind == "part":
                    self._to_part(*item[1:])
                elif kind == "flush":
                    self._end_part(item[1])
                    item[2].set()
                elif kind == "close":
                    if self.error is None:
                        self._file.close()
                    self._drop_part()
                    return
            except Exception as e:  # noqa: BLE001 - the trace file: reported to the run
                if self.error is None:
                    self.error = WriteError(e)
                if kind == "flush":
                    item[2].set()
                if kind == "close":
                    return

    def _to_part(self, cols, a: int, b: int) -> None:
        if b <= a or self.part_error is not None:
            return
        try:
            if self._part is None:
                import pyarrow.parquet as pq

                d = self.parts_dir()
                if d is None:
                    return
                num = self.parts + 1
                hidden = f".part-{num:06d}.parquet.tmp"  # (in the run's folder, beside d)
                self._part = (pq.ParquetWriter(os.path.join(os.path.dirname(d), hidden),
                                               self.schema, **PART_OPTIONS), hidden, num)
            self._part[0].write_table(_table(cols, a, b, self.schema))
        except Exception as e:  # noqa: BLE001 - streaming stops; the run goes on
            self._stop_parts(e)

    def _end_part(self, info: dict) -> None:
        if self.part_error is not None:
            return
        try:
            if self._part is not None:
                w, hidden, num = self._part
                self._part = None
                w.close()
                d = self.parts_dir()
                tmp = os.path.join(os.path.dirname(d), hidden)
                _fsync(tmp)
                os.rename(tmp, os.path.join(d, f"part-{num:06d}.parquet"))
                self.parts = num
            if self.on_flush is not None:
                self.on_flush(dict(info, parts=self.parts))
        except Exception as e:  # noqa: BLE001 - streaming stops; the run goes on
            self._stop_parts(e)

    def _stop_parts(self, e: BaseException) -> None:
        self.part_error = f"{type(e).__name__}: {e}"
        self._drop_part()

    def _drop_part(self) -> None:
        if self._part is not None:
            w, hidden, _ = self._part
            self._part = None
            try:
                w.close()
                d = self.parts_dir()
                if d is not None:
                    os.unlink(os.path.join(os.path.dirname(d), hidden))
            except Exception:  # noqa: BLE001 - a hidden leftover part is ignored by readers
                pass
