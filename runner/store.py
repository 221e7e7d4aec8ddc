"""Run folders: ``traces.csv``, ``traces.parquet`` and ``run.json``, written atomically.

Also reading runs back (``read_run``); comparing runs is ``runner.compare``, plotting them
``runner.plot``.
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import platform
import shutil
import tempfile
from importlib import metadata
from typing import Any

import numpy as np

from .errors import DiagramError


def versions() -> dict[str, str]:
    """The versions of Python and of the packages a run depends on (a copy to keep)."""
    return dict(_versions())


@functools.cache  # each lookup scans the installed packages; a process's versions are fixed
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("legcosim", "fmpy", "numpy", "scipy", "pandas"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


# The atomic write is public in runner.files; the old private names stay importable.
from .files import atomic_write as _atomic_write  # noqa: E402
from .files import fsync_dir as _fsync_dir  # noqa: E402
from .files import umask as _umask  # noqa: E402,F401


CL = "<command line>"
RUN_FILES = ("run.json", "traces.csv", "traces.parquet", "traces.parts")
TABLE_FILES = ("results.csv", "results.parquet")


class RunFolder:
    """``--out`` as a transaction: the folder always holds one whole run (or nothing).

    Built before the simulation starts, it refuses an impossible ``--out`` at once (an empty
    name, a file, a folder holding files that are not a run's, an existing run without
    ``force``, a parent that cannot be created or written), takes a lock that a second
    writer of the same folder fails on (``.NAME.lock`` beside the folder, held with
    ``flock`` so that a killed process leaves no stale lock; it names the owner's pid), and
    creates the staging folder ``.NAME.staging-*`` beside it. :meth:`publish` writes every
    file into the staging folder (``run.json`` last, with the row count and SHA-256 of each
    trace file), checks the target again (``force`` is re-checked at publish time) and puts
    the staging folder in place by rename. :meth:`close` removes an unpublished staging
    folder and releases the lock. SIGINT/SIGTERM are held while publishing
    (:func:`runner.signals.critical`).
    """

    def __init__(self, out: str, force: bool = False, files: tuple = RUN_FILES):
        if not isinstance(out, str) or not out.strip():
            raise DiagramError("--out: empty folder name", CL)
        self.shown, self.force, self.files = out, force, tuple(files)
        self.out = os.path.abspath(out)
        self.parent, self.base = os.path.split(self.out)
        cwd = os.getcwd()
        if self.out == cwd or cwd.startswith(self.out.rstrip(os.sep) + os.sep):
            raise DiagramError(f"--out {out}: is the current folder or holds it; name a new "
                               "folder for the run", CL)
        self.staging: str | None = None
        self._lockfd: int | None = None
        self.streamed_id: str | None = None  # the run_id of the incomplete run streamed here
        self._check_target()
        try:
            os.makedirs(self.parent, exist_ok=True)
        except OSError as e:
            raise DiagramError(f"--out {out}: cannot create {self.parent}: "
                               f"{e.strerror or e}", CL) from None
        if not os.access(self.parent, os.W_OK | os.X_OK):
            raise DiagramError(f"--out {out}: cannot write in {self.parent} (permission "
                               "denied)", CL)
        self._lock()
        try:
            self._check_target()  # again, under the lock
            self._remove_leftovers()
            self.staging = tempfile.mkdtemp(prefix=f".{self.base}.staging-", dir=self.parent)
        except OSError as e:
            self.close()
            raise DiagramError(f"--out {out}: cannot write in {self.parent}: "
                               f"{e.strerror or e}", CL) from None
        except BaseException:
            self.close()
            raise

    # -- checks and lock -------------------------------------------------------------------
    def _check_target(self) -> None:
        out, shown = self.out, self.shown
        if os.path.lexists(out) and not os.path.isdir(out):
            raise DiagramError(f"--out {shown}: exists and is not a folder", CL)
        if not os.path.isdir(out):
            return
        try:
            entries = os.listdir(out)
        except OSError as e:
            raise DiagramError(f"--out {shown}: cannot read the folder: {e.strerror}", CL) \
                from None
        ours = [e for e in entries if e in self.files]
        if ours and not self.force and not self._holds_our_stream():
            raise DiagramError(f"--out {shown}: already holds a run ({', '.join(sorted(ours))}"
                               "; use --force to overwrite)", CL)
        if entries and not ours:
            shown_entries = ", ".join(sorted(entries)[:3]) + (", ..." if len(entries) > 3
                                                               else "")
            raise DiagramError(f"--out {shown}: is a folder that holds no run but other files "
                               f"({shown_entries}); name a new or empty folder", CL)

    check_target = _check_target

    def _holds_our_stream(self) -> bool:
        """Whether ``--out`` holds the incomplete run this run streamed (runner.stream)."""
        if self.streamed_id is None:
            return False
        try:
            with open(os.path.join(self.out, "run.json")) as f:
                return json.load(f).get("run_id") == self.streamed_id
        except (OSError, ValueError, AttributeError):
            return False

    def _remove_leftovers(self) -> None:
        """Staging and old folders of this ``--out`` left by a killed process (SIGKILL, power
        cut): nobody else can be writing them, since we hold the lock."""
        for prefix in (f".{self.base}.staging-", f".{self.base}.old-"):
            for e in os.listdir(self.parent):
                if e.startswith(prefix):
                    shutil.rmtree(os.path.join(self.parent, e), ignore_errors=True)

    @property
    def lock_path(self) -> str:
        return os.path.join(self.parent, f".{self.base}.lock")

    def _lock(self) -> None:
        import fcntl

        path = self.lock_path
        for _ in range(20):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise DiagramError(f"--out {self.shown}: cannot create the lock file: "
                                   f"{e.strerror}", CL) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                try:
                    owner = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
                finally:
                    os.close(fd)
                raise DiagramError(f"--out {self.shown}: another legcosim process (pid {owner}) "
                                   "is writing this run folder", CL) from None
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the owner removed the lock file between our open and flock
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self._lockfd = fd
            return
        raise DiagramError(f"--out {self.shown}: cannot take the lock {path}", CL)

    # -- publishing -----------------------------------------------------------------------
    def publish(self, write) -> None:
        """``write(staging_folder)`` writes the files; then the folder replaces ``--out``."""
        from . import signals

        if self.staging is None:
            raise RuntimeError("run folder already published or closed")
        with signals.critical():
            try:
                write(self.staging)
            except OSError as e:
                raise DiagramError(f"--out {self.shown}: cannot write the run: "
                                   f"{e.strerror or e}; {self.shown} is unchanged", CL) from None
            try:
                self._check_target()
            except DiagramError as e:
                kept = self._keep_aside()
                raise DiagramError(f"{e.message} (it changed during the run); this run is "
                                   f"kept in {kept}", CL) from None
            self.put_in_place(self.staging)
            self.staging = None

    def put_in_place(self, folder: str) -> None:
        """Replace ``--out`` by ``folder`` (beside it) by rename; the old one is removed."""
        from . import signals

        with signals.critical():
            old = None
            if os.path.isdir(self.out):
                old = tempfile.mkdtemp(prefix=f".{self.base}.old-", dir=self.parent)
                os.rename(self.out, os.path.join(old, "run"))
            os.rename(folder, self.out)
            _fsync_dir(self.parent)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)

    def _keep_aside(self) -> str:
        for i in range(1, 1000):
            name = f"{self.out}.new-{i}"
            if not os.path.lexists(name):
                os.rename(self.staging, name)
                self.staging = None
                return f"{self.shown}.new-{i}"
        return self.staging or ""

    def close(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lockfd is not None:
            try:
                os.unlink(self.lock_path)
            except OSError:
                pass
            os.close(self._lockfd)
            self._lockfd = None

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _file_info(path: str, rows: int) -> dict:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
        os.fsync(f.fileno())
    return {"name": os.path.basename(path), "rows": int(rows), "bytes": os.path.getsize(path),
            "sha256": h.hexdigest()}


def prepare_out(out: str, force: bool, marker: str = "run.json") -> None:
    """Check that ``out`` can take a run (see :class:`RunFolder`), without keeping a lock."""
    files = TABLE_FILES if marker.startswith("results") else RUN_FILES
    RunFolder(out, force, files).close()


def _table(traces) -> tuple[list[str], np.ndarray]:
    """``(columns, rows)`` of a trace table given as a DataFrame or as ``(columns, rows)``."""
    if isinstance(traces, tuple):
        return [str(c) for c in traces[0]], np.asarray(traces[1], dtype=float)
    return [str(c) for c in traces.columns], traces.to_numpy(dtype=float)


def _csv_header(columns: list[str]) -> str:
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(columns)  # quoted only where needed
    return buf.getvalue()


def write_trace_files(folder: str, columns: list[str], rows: np.ndarray) -> list[dict]:
    """``traces.csv`` and ``traces.parquet`` of one float table, by pyarrow (its C++ writers;
    the CSV's numbers are the shortest text that reads back to the same double); their
    ``files`` entries for ``run.json``."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    from .arrow import float_table

    table = float_table(columns, rows)
    csv = os.path.join(folder, "traces.csv")
    with open(csv, "wb") as f:
        f.write(_csv_header(columns).encode())
        pcsv.write_csv(table, f, pcsv.WriteOptions(include_header=False))
    pqt = os.path.join(folder, "traces.parquet")
    pq.write_table(table, pqt)
    n = len(rows)
    return [_file_info(csv, n), _file_info(pqt, n)]


def write_files(folder: str, traces, meta: dict[str, Any]) -> None:
    """Write ``traces.csv``, ``traces.parquet`` and then ``run.json`` (listing both with row
    count, size and SHA-256) into ``folder``. ``traces``: a DataFrame or ``(columns,
    rows)``."""
    meta = dict(meta)
    columns, rows = _table(traces)
    meta["files"] = write_trace_files(folder, columns, rows)
    meta["columns"] = columns
    text = json.dumps(_jsonable(meta), indent=2, default=_json_default, allow_nan=False)
    with open(os.path.join(folder, "run.json"), "w") as f:
        f.write(text + "\n")
        f.flush()
        os.fsync(f.fileno())


def write_run(out: str, traces, meta: dict[str, Any], force: bool = True,
              folder: RunFolder | None = None) -> None:
    """Write a whole run folder ``out`` as one transaction (see :class:`RunFolder`)."""
    rf = folder or RunFolder(out, force)
    try:
        rf.publish(lambda d: write_files(d, traces, meta))
    finally:
        if folder is None:
            rf.close()


def write_table(out: str, stem: str, df: pd.DataFrame, force: bool = True,
                folder: RunFolder | None = None) -> None:
    """``OUT/STEM.csv`` and ``OUT/STEM.parquet``, published together (see :class:`RunFolder`)."""
    def w(d):
        df.to_parquet(os.path.join(d, stem + ".parquet"))
        df.to_csv(os.path.join(d, stem + ".csv"), index=False, float_format="%.17g")

    rf = folder or RunFolder(out, force, (stem + ".csv", stem + ".parquet"))
    try:
        rf.publish(w)
    finally:
        if folder is None:
            rf.close()


def _jsonable(o):
    """``o`` with non-finite floats as strings ("nan", "inf", "-inf"): JSON has no NaN."""
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (float, np.floating)) and not math.isfinite(float(o)):
        return str(float(o))
    return o


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def read_run(run: str, allow_incomplete: bool = False) -> tuple[pd.DataFrame, dict]:
    """Traces and metadata of a run folder (or of a traces file).

    A folder is checked against its ``run.json``: the trace file read must have the row
    count and SHA-256 recorded there (else the folder mixes two runs), and a folder without
    ``run.json`` or with ``status: "incomplete"`` is refused unless ``allow_incomplete``.
    Problems raise :class:`DiagramError` naming the folder.
    """
    if os.path.isdir(run):
        meta_p = os.path.join(run, "run.json")
        pq, csv = os.path.join(run, "traces.parquet"), os.path.join(run, "traces.csv")
        if os.path.isdir(os.path.join(run, "traces.parts")) and os.path.exists(meta_p):
            return _read_streamed(run, meta_p, allow_incomplete)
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
        listed = {f["name"]: f for f in meta.get("files", []) if isinstance(f, dict)}
        for path in (pq, csv):
            name = os.path.basename(path)
            if not os.path.exists(path):
                continue
            if name == "traces.parquet" and not _have_parquet():
                continue
            info = listed.get(name)
            if info is not None and not allow_incomplete:
                got = _sha256(path)
                if got != info.get("sha256"):
                    raise DiagramError(f"{name} does not match run.json (another run's file, "
                                       "or changed since): a mixed folder", run)
            df = _read_traces(path, run)
            if info is not None and len(df) != info.get("rows"):
                raise DiagramError(f"{name} has {len(df)} rows, run.json says "
                                   f"{info.get('rows')}: a mixed folder", run)
            return df, meta
    if not os.path.exists(run):
        raise DiagramError("no such run folder or file", run)
    return _read_traces(run, run), {}


def _read_meta(run: str, meta_p: str) -> dict:
    """The run folder's ``run.json`` (a mapping); a DiagramError when it cannot be read."""
    try:
        with open(meta_p) as f:
            meta = json.load(f)
        if not isinstance(meta, dict):
            raise ValueError("not a mapping")
    except (ValueError, OSError) as e:
        raise DiagramError(f"run.json is unreadable ({e}); the folder is not a complete run",
                           run) from None
    return meta


def _read_streamed(run: str, meta_p: str, allow_incomplete: bool):
    """A folder the run streamed into (runner.stream) and did not finish: run.json and the
    Parquet parts. Refused when incomplete unless ``allow_incomplete``."""
    from .stream import read_parts

    meta = _read_meta(run, meta_p)
    t = meta.get("t_flushed")
    upto = f"{meta.get('rows', 0)} rows up to t = {t:.6g} s" if isinstance(t, (int, float)) \
        else "no rows"
    if meta.get("status") == "incomplete" and not allow_incomplete:
        raise DiagramError(f"an incomplete run (status: incomplete in run.json; the process "
                           f"writing it was killed or crashed; {upto} on disk; --incomplete "
                           "reads them)", run)
    n = meta.get("parts")
    df = read_parts(run, n if isinstance(n, int) and not isinstance(n, bool) else None)
    if df is None:
        if not meta.get("rows"):
            import pandas as pd

            return pd.DataFrame(columns=meta.get("columns") or ["time"], dtype=float), meta
        raise DiagramError("traces.parts holds no readable part", run)
    if len(df) < int(meta.get("rows") or 0) and not allow_incomplete:
        raise DiagramError(f"traces.parts has {len(df)} rows, run.json says {meta.get('rows')}"
                           ": parts are missing", run)
    return df, meta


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


def _read_traces(path: str, shown: str) -> pd.DataFrame:
    """A traces file as a DataFrame with a numeric ``time`` column; one-line errors."""
    import pandas as pd

    try:
        if path.endswith(".parquet"):
            df = pd.read_parquet(path)
        else:
            df = pd.read_csv(path)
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
