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
