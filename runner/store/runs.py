"""Reading run folders back: the traces (from ``traces.parquet``, only the columns asked for;
``traces.csv`` when it is the only trace file; the parts of an incomplete run) and
``run.json``, checked against each other.
"""
from __future__ import annotations

import hashlib
import json
import os

from legcosim.runner.core.errors import DiagramError


def read_run(run: str, allow_incomplete: bool = False, columns: list[str] | None = None):
    """Traces (a DataFrame) and metadata (``run.json``, a dict) of a run folder or of a traces
    file; ``columns``: only these (and ``time``, always first), read from the Parquet file
    alone.

    A folder is checked against its ``run.json``: the trace file read must have the row
    count and SHA-256 recorded there (else the folder mixes two runs), and a folder without
    ``run.json`` or with ``status: "incomplete"`` is refused unless ``allow_incomplete``.
    Problems raise :class:`DiagramError` naming the folder.
    """
    if columns is not None:
        columns = ["time"] + [c for c in dict.fromkeys(columns) if c != "time"]
    kind, paths, meta = locate(run, allow_incomplete)
    if kind == "parts":
        return _read_streamed(run, meta, paths, allow_incomplete, columns), meta
    path = paths[0]
    df = _read_traces(path, run, columns)
    info = _listed(meta).get(os.path.basename(path))
    if info is not None and len(df) != info.get("rows"):
        raise DiagramError(f"{os.path.basename(path)} has {len(df)} rows, run.json says "
                           f"{info.get('rows')}: a mixed folder", run)
    return df, meta


def locate(run: str, allow_incomplete: bool = False) -> tuple[str, list[str], dict]:
    """Where the traces of ``run`` are: ``("parquet" | "csv", [file], run.json)`` or, for a
    run that streamed and did not finish, ``("parts", [part files], run.json)``; checked
    as :func:`read_run` says (the file's SHA-256 against run.json's)."""
    if not os.path.isdir(run):
        if not os.path.exists(run):
            raise DiagramError("no such run folder or file", run)
        return ("parquet" if run.endswith(".parquet") else "csv"), [run], {}
    meta_p = os.path.join(run, "run.json")
    pq, csv = os.path.join(run, "traces.parquet"), os.path.join(run, "traces.csv")
    if os.path.isdir(os.path.join(run, "traces.parts")) and os.path.exists(meta_p):
        from .stream import part_names

        meta = _read_meta(run, meta_p)
        if meta.get("status") == "incomplete" and not allow_incomplete:
            t = meta.get("t_flushed")
            upto = (f"{meta.get('rows', 0)} rows up to t = {t:.6g} s"
                    if isinstance(t, (int, float)) else "no rows")
            raise DiagramError(f"an incomplete run (status: incomplete in run.json; the "
                               f"process writing it was killed or crashed; {upto} on disk; "
                               "--incomplete reads them)", run)
        n = meta.get("parts")
        return "parts", part_names(run, n if isinstance(n, int) and not isinstance(n, bool)
                                   else None), meta
    if not os.path.exists(pq) and not os.path.exists(csv):
        inside = sorted(d for d in os.listdir(run)
                        if os.path.isfile(os.path.join(run, d, "run.json")))
        hint = (f"; it holds runs: name one, {os.path.join(run, inside[0])}"
                + (f" (or {len(inside) - 1} more)" if len(inside) > 1 else "")
                if inside else "")
        raise DiagramError(f"no traces.csv or traces.parquet in this folder{hint}", run)
    meta: dict = {}
    if os.path.exists(meta_p):
        meta = _read_meta(run, meta_p)
    elif not allow_incomplete:
        raise DiagramError("traces but no run.json: an incomplete run (interrupted while "
                           "it was written?)", run)
    if meta.get("status") == "incomplete" and not allow_incomplete:
        raise DiagramError("an incomplete run (status: incomplete in run.json; the "
                           "process writing it was killed)", run)
    listed = _listed(meta)
    for path in (pq, csv):
        name = os.path.basename(path)
        if not os.path.exists(path) or (name == "traces.parquet" and not _have_parquet()):
            continue
        info = listed.get(name)
        if info is not None and not allow_incomplete and _sha256(path) != info.get("sha256"):
            raise DiagramError(f"{name} does not match run.json (another run's file, or "
                               "changed since): a mixed folder", run)
        return ("parquet" if name.endswith(".parquet") else "csv"), [path], meta
    raise DiagramError("reading traces.parquet needs pyarrow", run)


def columns_of(run: str) -> list[str] | None:
    """The trace columns of a run folder or traces file, from the Parquet file's schema (or
    the CSV's header, or an incomplete run's run.json) without reading the traces; None when
    they cannot be told (then :func:`read_run` says why)."""
    try:
        kind, paths, meta = locate(run, allow_incomplete=True)
        if kind == "parts":
            cols = meta.get("columns")
            return [str(c) for c in cols] if isinstance(cols, list) else None
        if kind == "parquet":
            import pyarrow.parquet as pq

            return list(pq.read_schema(paths[0]).names)
        import csv

        with open(paths[0], newline="") as f:
            return next(csv.reader(f))
    except Exception:  # noqa: BLE001 - read_run reports the problem
        return None


def entry_columns(names: list[str], entry: str) -> list[str] | None:
    """The columns of ``names`` that ``entry`` reads: a signal (``hip.x``, ``hip.p[0]``), a
    port (``hip.p``: every element) or an expression over signals (``hip.x - ref.x``: the
    signals it names); None when it is none of these (no such signal here, or not an
    expression)."""
    def port(n):
        return [c for c in names if c != "time" and (c == n or c.startswith(n + "["))]

    cols = port(entry)
    if cols:
        return cols
    from legcosim.runner.core import expr

    try:
        signals = expr.signal_names(entry)
    except Exception:  # noqa: BLE001 - not an expression: the reader says what it is
        return None
    out: list[str] = []
    for n in signals:
        if n != "time":
            c = port(n)
            if not c:
                return None
            out += [x for x in c if x not in out]
    return out if signals else None


def columns_needed(runs_names: list[list[str] | None], entries) -> list[list[str] | None]:
    """Per run (its column names, or None), what to read for ``entries`` (signals, ports,
    expressions): ``time`` and their columns; None (read every column) without entries, for
    a run whose columns are not known, and for all runs when an entry is in none of them
    (then the reader reports it, naming the closest signal)."""
    entries = list(entries or ())
    if not entries or any(n is None for n in runs_names):
        return [None] * len(runs_names)
    per = [[entry_columns(n, e) for e in entries] for n in runs_names]
    if any(all(p[i] is None for p in per) for i in range(len(entries))):
        return [None] * len(runs_names)
    out = []
    for p in per:
        cols = ["time"]
        for c in p:
            cols += [x for x in (c or ()) if x not in cols]
        out.append(cols)
    return out


def _listed(meta: dict) -> dict:
    return {f["name"]: f for f in meta.get("files", []) if isinstance(f, dict) and "name" in f}


def _read_meta(run: str, meta_p: str) -> dict:
    """The run folder's ``run.json`` (a mapping, checked against :data:`META_SCHEMA`); a
    DiagramError when it cannot be read or a field has the wrong type."""
    try:
        with open(meta_p) as f:
            meta = json.load(f)
        if not isinstance(meta, dict):
            raise ValueError("not a mapping")
    except (ValueError, OSError) as e:
        raise DiagramError(f"run.json is unreadable ({e}); the folder is not a complete run",
                           run) from None
    bad = check_meta(meta)
    if bad is not None:
        raise DiagramError(f"run.json: {bad}; the folder is not a run legcosim wrote as it "
                           "is now", run)
    return meta


# -- the one schema of run.json, for every reader (compare, plot, export, the Python API) ----
def _num(v) -> bool:  # a number, or a non-finite one as run.json writes it
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) or \
        v in ("nan", "inf", "-inf")


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _str_map(v) -> bool:
    return isinstance(v, dict) and all(isinstance(k, str) and isinstance(x, str)
                                       for k, x in v.items())


def _str_list(v) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _files(v) -> bool:
    return isinstance(v, list) and all(
        isinstance(f, dict) and isinstance(f.get("name"), str) and _int(f.get("rows"))
        and _int(f.get("bytes")) and isinstance(f.get("sha256"), str) for f in v)


def _opt(check):
    return lambda v: v is None or check(v)


META_SCHEMA: dict = {  # field -> (check, what it must be); fields not named are free
    "status": (lambda v: isinstance(v, str), "a text"),
    "diagram": (lambda v: isinstance(v, str), "a text"),
    "t_end": (_num, "a number"), "step": (_num, "a number"), "log_step": (_num, "a number"),
    "log_every": (_int, "a whole number >= 0"), "ticks": (_int, "a whole number >= 0"),
    "rows": (_int, "a whole number >= 0"), "parts": (_int, "a whole number >= 0"),
    "versions": (_str_map, "a mapping of names to texts"),
    "parameters": (lambda v: isinstance(v, dict), "a mapping"),
    "units": (lambda v: isinstance(v, dict) and all(
        isinstance(k, str) and (isinstance(x, str) or _str_list(x)) for k, x in v.items()),
        "a mapping of signals to unit texts"),
    "files": (_files, "a list of {name, rows, bytes, sha256}"),
    "columns": (_str_list, "a list of texts"), "schedule": (_str_list, "a list of texts"),
    "failed_at": (_opt(_num), "a number or null"), "t_flushed": (_opt(_num), "a number or null"),
    "failed_block": (_opt(lambda v: isinstance(v, str)), "a text or null"),
    "reason": (_opt(lambda v: isinstance(v, str)), "a text or null"),
    "interrupted": (lambda v: isinstance(v, bool), "true or false"),
    "wall_s": (_num, "a number"), "setup_s": (_num, "a number"),
    "compile_s": (_num, "a number"), "process_s": (_num, "a number"),
}


def check_meta(meta: dict) -> str | None:
    """The first field of a ``run.json`` (a mapping) whose value has the wrong type, said as
    one phrase (None: every field is as :data:`META_SCHEMA` says)."""
    for key, (check, what) in META_SCHEMA.items():
        if key in meta and not check(meta[key]):
            shown = json.dumps(meta[key])
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            return f"'{key}' must be {what}, not {shown}"
    return None


def _read_streamed(run: str, meta: dict, paths: list[str], allow_incomplete: bool,
                   columns: list[str] | None):
    """A folder the run streamed into (runner.store.stream) and did not finish: the Parquet
    parts."""
    from .stream import read_parts

    _check_columns(columns, meta.get("columns"), run)
    n = meta.get("parts")
    df = read_parts(run, n if isinstance(n, int) and not isinstance(n, bool) else None,
                    columns)
    if df is None:
        if not meta.get("rows"):
            import pandas as pd

            return pd.DataFrame(columns=columns or meta.get("columns") or ["time"],
                                dtype=float)
        raise DiagramError("traces.parts holds no readable part", run)
    if len(df) < int(meta.get("rows") or 0) and not allow_incomplete:
        raise DiagramError(f"traces.parts has {len(df)} rows, run.json says {meta.get('rows')}"
                           ": parts are missing", run)
    return df


def _check_columns(columns, names, shown: str) -> None:
    if columns is None or not isinstance(names, list):
        return
    for c in columns:
        if c not in names:
            from legcosim.blocks.base import did_you_mean

            raise DiagramError(f"no column '{c}' in the traces"
                               f"{did_you_mean(c, [n for n in names if n != 'time'])}", shown)


def _have_parquet() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _read_traces(path: str, shown: str, columns: list[str] | None = None):
    """A traces file as a DataFrame with a numeric ``time`` column (``columns``: only
    these); one-line errors."""
    import pandas as pd

    try:
        if path.endswith(".parquet"):
            if columns is not None:
                import pyarrow.parquet as pq

                _check_columns(columns, list(pq.read_schema(path).names), shown)
            df = pd.read_parquet(path, columns=columns)
        else:
            df = pd.read_csv(path)
            if columns is not None:
                _check_columns(columns, list(df.columns), shown)
                df = df[columns]
    except DiagramError:
        raise
    except ImportError:
        raise DiagramError("reading Parquet needs pyarrow", shown) from None
    except pd.errors.EmptyDataError:
        raise DiagramError(f"{os.path.basename(path)} is empty", shown) from None
    except Exception as e:  # noqa: BLE001 - a corrupt file: pyarrow/pandas errors vary
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
        raise DiagramError(f"cannot read {os.path.basename(path)}: {first}", shown) from None
    if "time" not in df.columns:
        raise DiagramError(f"{os.path.basename(path)} has no 'time' column", shown)
    if not pd.api.types.is_numeric_dtype(df["time"]):
        raise DiagramError(f"{os.path.basename(path)}: column 'time' is not numeric", shown)
    return df
