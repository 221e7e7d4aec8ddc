"""A run's traces as CSV: ``legcosim run --csv`` and ``legcosim export RUN --csv``.

The CSV is made from the Parquet trace file (or an incomplete run's parts) one row group at
a time, so its memory does not grow with the run, by pyarrow's C++ CSV writer: every number
is the shortest text that reads back to the same double (round-trip exact; ``nan``, ``inf``
and ``-inf`` for the non-finite ones), the header is quoted only where a name needs it.
"""
from __future__ import annotations

import os

from .errors import DiagramError

CL = "<command line>"


def _header(columns: list[str]) -> bytes:
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(columns)  # quoted only where needed
    return buf.getvalue().encode()


def write_csv(sources: list[str], path: str) -> int:
    """The rows of the Parquet files ``sources`` (one after the other, same columns) as the
    CSV file ``path``, on disk (fsynced) when it returns; the number of rows."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    rows = 0
    with open(path, "wb") as out:
        writer = None
        try:
            for src in sources:
                f = pq.ParquetFile(src)
                if writer is None:
                    out.write(_header(f.schema_arrow.names))
                    writer = pcsv.CSVWriter(out, f.schema_arrow,
                                            write_options=pcsv.WriteOptions(include_header=False))
                for g in range(f.metadata.num_row_groups):
                    t = f.read_row_group(g)
                    writer.write_table(t)
                    rows += t.num_rows
        finally:
            if writer is not None:
                writer.close()
        out.flush()
        os.fsync(out.fileno())
    return rows


def export_csv(run: str, out: str | None = None, allow_incomplete: bool = False) -> str:
    """Write the traces of the run folder (or traces file) ``run`` as CSV: to ``out``, or,
    without it, to ``RUN/traces.csv``, which ``run.json`` then lists (row count, size,
    SHA-256) like a CSV written by the run; returns the path written. The run is checked as
    :func:`runner.runs.read_run` checks it; an incomplete run (with ``allow_incomplete``)
    goes to ``out`` only. Problems raise :class:`DiagramError`."""
    from . import runs, store
    from .files import atomic_write

    kind, paths, meta = runs.locate(run, allow_incomplete)
    into_run = out is None
    if into_run:
        if not os.path.isdir(run):
            raise DiagramError("a traces file: name the CSV to write with -o FILE", run)
        if kind == "parts" or meta.get("status") == "incomplete" or not meta:
            raise DiagramError("an incomplete run: name the CSV to write with -o FILE "
                               "(the run folder stays as the run left it)", run)
        out = os.path.join(run, "traces.csv")
    elif os.path.isdir(out):
        raise DiagramError("is a folder; name the CSV file to write", out)
    if kind == "csv":
        if os.path.abspath(paths[0]) == os.path.abspath(out):
            return out  # its traces are this CSV already
        raise DiagramError("holds no Parquet traces (its traces are a CSV already)", run)
    fd = store.take_lock(os.path.abspath(run), f"export into {run}") if into_run else None
    try:
        try:
            rows = [0]
            atomic_write(out, lambda p: rows.__setitem__(0, write_csv(paths, p)))
        except OSError as e:
            raise DiagramError(f"cannot write: {e.strerror or e}", out) from None
        if into_run:
            info = store._file_info(out, rows[0])
            files = [f for f in meta.get("files", []) if isinstance(f, dict)
                     and f.get("name") != "traces.csv"]
            meta = dict(meta, files=[info] + files)
            atomic_write(os.path.join(run, "run.json"),
                         lambda p: store.write_meta_file(p, meta))
    finally:
        if fd is not None:
            store.release_lock(os.path.abspath(run), fd)
    return out

