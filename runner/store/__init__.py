"""Run folders: what a run writes, streams while it runs, and what is read back.

- ``folder``: :class:`folder.RunFolder` (staging, the lock, ``--force``), ``run.json``,
  trace files and their CSV export;
- ``stream``: a run streamed to disk as it goes (a killed run stays readable);
- ``tracewriter``: the Parquet trace file, written by a thread in fixed row groups;
- ``tracecsv``: traces as CSV, one row group at a time; ``arrow``: float tables as pyarrow
  tables without pandas;
- ``runs``: reading run folders back (only the columns asked for), checked against
  ``run.json``.

May import: ``core``, ``engine`` (the run's result and the loop's rows).
"""
