"""A run's traces as CSV: ``legcosim run --csv`` and ``legcosim export RUN --csv``.

The CSV is made from the Parquet trace file (or an incomplete run's parts) one row group at
a time, so its memory does not grow with the run, by pyarrow's C++ CSV writer: every number
is the shortest text that reads back to the same double (round-trip exact; ``nan``, ``inf``
and ``-inf`` for the non-finite ones), the header is quoted only where a name needs it.
"""
from __future__ import annotations

import os

from legcosim.runner.core.errors import DiagramError

CL = "<command line>"


def _header(columns: list[str]) -> bytes:
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(columns)  # quoted only where needed
    return buf.getvalue().encode()


def _tables(sources: list[str], parts: bool):
    """The row groups of the Parquet files ``sources``, in order; ``parts`` (an incomplete
    run's): each part read whole first, and a part that cannot be read (torn by a power cut)
    ends them, as :func:`runner.store.stream.read_parts` reads them."""
    import pyarrow.parquet as pq

    for src in sources:
        if parts:
            try:
                t = pq.read_table(src)
            except Exception:  # noqa: BLE001 - a torn last part: keep what came before
                return
            yield t
            continue
        f = pq.ParquetFile(src)
        for g in range(f.metadata.num_row_groups):
            yield f.read_row_group(g)


def write_csv(sources: list[str], path: str, parts: bool = False,
              columns: list[str] | None = None) -> int:
    """The rows of the Parquet files ``sources`` (one after the other, same columns; the
    parts of an incomplete run with ``parts``) as the CSV file ``path``, on disk (fsynced)
    when it returns; the number of rows. ``columns``: the header when there is no row."""
    import pyarrow.csv as pcsv

    rows = 0
    with open(path, "wb") as out:
        writer = None
        try:
            for t in _tables(sources, parts):
                if writer is None:
                    out.write(_header(t.schema.names))
                    writer = pcsv.CSVWriter(out, t.schema,
                                            write_options=pcsv.WriteOptions(include_header=False))
                writer.write_table(t)
                rows += t.num_rows
        finally:
            if writer is not None:
                writer.close()
        if writer is None and columns:
            out.write(_header(list(columns)))
        out.flush()
        os.fsync(out.fileno())
    return rows


def export_csv(run: str, out: str | None = None, allow_incomplete: bool = False) -> str:
    """Write the traces of the run folder (or traces file) ``run`` as CSV: to ``out``, or,
    without it, to ``RUN/traces.csv``, which ``run.json`` then lists (row count, size,
    SHA-256) like a CSV written by the run; returns the path written. The run is checked as
    :func:`runner.store.runs.read_run` checks it; an incomplete run (with ``allow_incomplete``)
    goes to ``out`` only. Problems raise :class:`DiagramError`."""
    from . import runs, folder as store
    from legcosim.runner.core.files import atomic_write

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
    cols = meta.get("columns") if isinstance(meta.get("columns"), list) else None
    try:
        rows = [0]
        try:
            atomic_write(out, lambda p: rows.__setitem__(
                0, write_csv(paths, p, parts=kind == "parts", columns=cols)))
        except OSError as e:
            raise DiagramError(f"cannot write: {e.strerror or e}", out) from None
        except Exception as e:  # noqa: BLE001 - a corrupt trace file: pyarrow's errors vary
            first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
            raise DiagramError(f"cannot read the traces: {first}", run) from None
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

