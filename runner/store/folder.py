"""Run folders: ``traces.parquet`` (``traces.csv`` when asked) and ``run.json``, written
atomically.

Reading runs back is :mod:`runner.store.runs` (``read_run``, also importable from here); comparing
runs is ``runner.view.compare``, plotting them ``runner.view.plot``.
"""
from __future__ import annotations

import functools
import errno
import hashlib
import json
import math
import os
import re
import platform
import shutil
import stat
import tempfile
from importlib import metadata
from typing import Any

import numpy as np

from legcosim.runner.core.errors import DiagramError


def versions() -> dict[str, str]:
    """The versions of Python and of the packages a run depends on (a copy to keep)."""
    return dict(_versions())


@functools.cache  # each lookup scans the installed packages; a process's versions are fixed
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("legcosim", "fmpy", "numpy", "scipy", "pandas", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


# The atomic write is public in runner.core.files; the old private names stay importable.
from legcosim.runner.core.files import atomic_write as _atomic_write  # noqa: E402
from legcosim.runner.core.files import fsync_dir as _fsync_dir  # noqa: E402
from legcosim.runner.core.files import umask as _umask  # noqa: E402,F401


CL = "<command line>"
RUN_FILES = ("run.json", "traces.csv", "traces.parquet", "traces.parts")
TABLE_FILES = ("results.csv", "results.parquet")
# the temporary files of a run's writers in its folder (runner.store.tracewriter, runner.core.files)
_RUN_TEMP = re.compile(r"\.part-\d+\.parquet\.tmp|\.tmp-.*", re.S)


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
    (:func:`runner.core.signals.critical`).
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
        self.restored: list[str] = []  # finished runs of killed processes put back (shown)
        if not self._leftovers():  # else checked under the lock, after the recovery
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
            self._remove_leftovers()  # what a killed run left: a finished run is restored
            try:
                self._check_target()  # again, under the lock
            except DiagramError as e:
                if self.shown in self.restored:
                    e.message += (" (the finished run of a killed legcosim process, put in "
                                  "place now)")
                raise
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
        foreign = sorted(e for e in entries if e not in self.files)
        if foreign and not ours:
            raise DiagramError(f"--out {shown}: is a folder that holds no run but other files "
                               f"({_listed(foreign)}); name a new or empty folder", CL)
        if ours and self._holds_our_stream():
            return
        if ours and not self.force:
            raise DiagramError(f"--out {shown}: already holds a run ({', '.join(sorted(ours))}"
                               "; use --force to overwrite)", CL)
        if ours and not written_by_legcosim(out, self.files):
            raise DiagramError(f"--out {shown}: holds {', '.join(sorted(ours))}, not written by "
                               "legcosim (no run.json of its own lists them); --force replaces "
                               "only a run folder legcosim wrote", CL)

    check_target = _check_target

    def _holds_our_stream(self) -> bool:
        """Whether ``--out`` holds the incomplete run this run streamed (runner.store.stream)."""
        if self.streamed_id is None:
            return False
        try:
            with open(os.path.join(self.out, "run.json")) as f:
                return json.load(f).get("run_id") == self.streamed_id
        except (OSError, ValueError, AttributeError):
            return False

    def _leftovers(self) -> list[str]:
        """The staging and old folders of this ``--out`` beside it (names)."""
        try:
            entries = sorted(os.listdir(self.parent))
        except OSError:
            return []
        return [e for e in entries if e.startswith((f".{self.base}.staging-",
                                                     f".{self.base}.old-"))]

    def _remove_leftovers(self) -> None:
        """What a killed process (SIGKILL, a power cut) left beside this ``--out``; nobody
        else can be writing it, since we hold the lock. A finished staged run (its
        ``run.json`` written, which is written last) is put in place, never deleted: in
        place of a missing ``--out`` or of the incomplete run it streamed there, else kept
        beside it as ``NAME.new-N``; a previous run moved aside (``.NAME.old-*``: killed
        between the two renames of :meth:`put_in_place`) comes back when ``--out`` is still
        missing. Only then are unfinished staging folders and replaced old runs removed."""
        entries = self._leftovers()
        for e in entries:
            path = os.path.join(self.parent, e)
            if not e.startswith(f".{self.base}.staging-") or os.path.islink(path):
                continue
            if not _finished(path):
                shutil.rmtree(path, ignore_errors=True)
            elif not os.path.lexists(self.out) or _incomplete(self.out):
                self.put_in_place(path)
                self.restored.append(self.shown)
            else:
                self.restored.append(self._keep_aside(path))
        for e in entries:
            path = os.path.join(self.parent, e)
            if not e.startswith(f".{self.base}.old-") or os.path.islink(path):
                continue
            run = os.path.join(path, "run")
            if not os.path.lexists(self.out) and os.path.isdir(run) \
                    and not os.path.islink(run):
                os.rename(run, self.out)
                _fsync_dir(self.parent)
                self.restored.append(self.shown)
            shutil.rmtree(path, ignore_errors=True)

    @property
    def lock_path(self) -> str:
        return lock_path(self.out)

    def _lock(self) -> None:
        self._lockfd = take_lock(self.out, f"--out {self.shown}")

    # -- publishing -----------------------------------------------------------------------
    def publish(self, write) -> None:
        """``write(staging_folder)`` writes the files; then the folder replaces ``--out``."""
        from legcosim.runner.core import signals

        if self.staging is None:
            raise RuntimeError("run folder already published or closed")
        with signals.critical():
            try:
                write(self.staging)
            except OSError as e:
                from legcosim.runner.core.files import write_problem

                raise DiagramError(f"--out {self.shown}: {write_problem(e, 'the run')}; "
                                   f"{self.shown} is unchanged", CL) from None
            try:
                self._check_target()
            except DiagramError as e:
                kept = self._keep_aside()
                raise DiagramError(f"{e.message} (it changed during the run); this run is "
                                   f"kept in {kept}", CL) from None
            self._carry_over()
            self.put_in_place(self.staging)
            self.staging = None

    def _carry_over(self) -> None:
        """Move what the user keeps in ``--out`` beside the run (a figure, notes: every entry
        that is not a run file) into the staging folder, which then replaces ``--out``: the
        new run keeps them, and a kill meanwhile leaves them in the finished staged run,
        which the next run puts in place or keeps beside (:meth:`_remove_leftovers`)."""
        if not os.path.isdir(self.out) or os.path.islink(self.out):
            return
        for e in sorted(os.listdir(self.out)):
            if e in self.files or _RUN_TEMP.fullmatch(e) or \
                    os.path.lexists(os.path.join(self.staging, e)):
                continue  # (a run's own file, or a killed writer's temporary one)
            os.rename(os.path.join(self.out, e), os.path.join(self.staging, e))

    def put_in_place(self, folder: str, hold: bool = True) -> None:
        """Replace ``--out`` by ``folder`` (beside it) by rename; the old one is removed.
        ``hold``: SIGINT/SIGTERM wait until it is done (False in a thread other than the
        main one, where no signal is raised)."""
        import contextlib

        from legcosim.runner.core import signals

        with signals.critical() if hold else contextlib.nullcontext():
            old = None
            if os.path.isdir(self.out):
                old = tempfile.mkdtemp(prefix=f".{self.base}.old-", dir=self.parent)
                os.rename(self.out, os.path.join(old, "run"))
            os.rename(folder, self.out)
            _fsync_dir(self.parent)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)

    def _keep_aside(self, folder: str | None = None) -> str:
        """Rename ``folder`` (default: the staging folder) to ``--out``'s first free
        ``NAME.new-N``; returns that name as the user wrote ``--out``."""
        src = folder or self.staging
        for i in range(1, 1000):
            name = f"{self.out}.new-{i}"
            if not os.path.lexists(name):
                os.rename(src, name)
                if folder is None:
                    self.staging = None
                return f"{self.shown}.new-{i}"
        return src or ""

    def close(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lockfd is not None:
            release_lock(self.out, self._lockfd)
            self._lockfd = None

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _finished(folder: str) -> bool:
    """Whether a staging folder holds a finished run (``run.json``, written last, not
    saying ``incomplete``)."""
    path = os.path.join(folder, "run.json")
    try:
        with open(path, "rb") as f:
            meta = json.loads(f.read(1 << 24))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("status") not in (None, "incomplete")


def _incomplete(folder: str) -> bool:
    """Whether ``folder`` holds an incomplete run streamed by legcosim (runner.store.stream)."""
    path = os.path.join(folder, "run.json")
    try:
        with open(path, "rb") as f:
            meta = json.loads(f.read(1 << 24))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("status") == "incomplete" and \
        written_by_legcosim(folder)


def _listed(names: list[str]) -> str:
    return ", ".join(repr(n)[1:-1] for n in names[:3]) + (", ..." if len(names) > 3 else "")


def written_by_legcosim(folder: str, files: tuple = RUN_FILES) -> bool:
    """Whether ``folder`` is one legcosim wrote, so that ``--force`` may replace it: a run
    folder's marker is its ``run.json`` (an object naming legcosim's version in
    ``versions`` and listing its trace files, which must be there); a table folder
    (``results.csv`` / ``.parquet``, which legcosim writes together) holds both."""
    if "run.json" not in files:
        return all(os.path.isfile(os.path.join(folder, f)) and
                   not os.path.islink(os.path.join(folder, f)) for f in files)
    path = os.path.join(folder, "run.json")
    if os.path.islink(path) or not os.path.isfile(path):
        return False
    try:
        with open(path, "rb") as f:
            meta = json.loads(f.read(1 << 24))
    except (OSError, ValueError):
        return False
    if not isinstance(meta, dict) or not isinstance(meta.get("versions"), dict) or \
            not isinstance(meta["versions"].get("legcosim"), str):
        return False
    listed = meta.get("files", [])
    if not isinstance(listed, list):
        return False
    for entry in listed:
        name = entry.get("name") if isinstance(entry, dict) else None
        if not isinstance(name, str) or name not in files or \
                not os.path.lexists(os.path.join(folder, name)):
            return False
    return True


def lock_path(out: str) -> str:
    """The lock file of the run folder ``out`` (an absolute path): ``.NAME.lock`` beside it."""
    parent, base = os.path.split(out)
    return os.path.join(parent, f".{base}.lock")


def take_lock(out: str, label: str) -> int:
    """Lock the run folder ``out`` (absolute) for this process: ``flock`` on its lock file,
    which names our pid; a DiagramError (its message starting ``label``: ``--out DIR``) when
    another process holds it. Returns the file descriptor for :func:`release_lock`."""
    import fcntl

    path = lock_path(out)
    for _ in range(20):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
        except OSError as e:
            if e.errno == errno.ELOOP:  # a link planted in its place: never written through
                raise DiagramError(f"{label}: the lock file {path} is a symbolic link; "
                                   "remove it (legcosim never follows one)", CL) from None
            raise DiagramError(f"{label}: cannot create the lock file: "
                               f"{e.strerror}", CL) from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1 or st.st_uid != os.geteuid():
            os.close(fd)  # a hard link to another file, a FIFO, someone else's file
            raise DiagramError(f"{label}: the lock file {path} is not a plain file of this "
                               "user's own (a link, a device or another user's); remove it",
                               CL)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                owner = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise DiagramError(f"{label}: another legcosim process (pid {owner}) "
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
        return fd
    raise DiagramError(f"{label}: cannot take the lock {path}", CL)


def release_lock(out: str, fd: int) -> None:
    try:
        os.unlink(lock_path(out))
    except OSError:
        pass
    os.close(fd)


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


def write_trace_files(folder: str, columns: list[str], rows: np.ndarray,
                      csv: bool = False) -> list[dict]:
    """``traces.parquet`` of one float table (in the row groups of a streamed run:
    :func:`runner.store.tracewriter.write_table`) and, with ``csv``, ``traces.csv``; their
    ``files`` entries for ``run.json``."""
    from .tracewriter import write_table as write_parquet

    write_parquet(os.path.join(folder, "traces.parquet"), columns, rows)
    return trace_file_infos(folder, len(rows), csv)


def trace_file_infos(folder: str, rows: int, csv: bool = False) -> list[dict]:
    """The ``files`` entries of ``folder``'s ``traces.parquet`` (written) and, with ``csv``,
    of ``traces.csv``, made from it now (:func:`runner.store.tracecsv.write_csv`)."""
    from .tracecsv import write_csv

    pqt = os.path.join(folder, "traces.parquet")
    infos = [_file_info(pqt, rows)]
    if csv:
        path = os.path.join(folder, "traces.csv")
        write_csv([pqt], path)
        infos.insert(0, _file_info(path, rows))
    return infos


def write_meta(folder: str, meta: dict[str, Any]) -> None:
    """``FOLDER/run.json`` (``meta``: its content), on disk."""
    write_meta_file(os.path.join(folder, "run.json"), meta)


def write_meta_file(path: str, meta: dict[str, Any]) -> None:
    """``meta`` as the JSON of a ``run.json`` (non-finite floats as strings) in ``path``, on
    disk."""
    text = json.dumps(_jsonable(meta), indent=2, default=_json_default, allow_nan=False)
    with open(path, "w") as f:
        f.write(text + "\n")
        f.flush()
        os.fsync(f.fileno())


def write_files(folder: str, traces, meta: dict[str, Any], csv: bool = False) -> None:
    """Write ``traces.parquet`` (and ``traces.csv`` with ``csv``) and then ``run.json``
    (listing them with row count, size and SHA-256) into ``folder``. ``traces``: a DataFrame
    or ``(columns, rows)``."""
    meta = dict(meta)
    meta.setdefault("versions", versions())  # with the file list: the folder is legcosim's
    columns, rows = _table(traces)
    meta["files"] = write_trace_files(folder, columns, rows, csv)
    meta["columns"] = columns
    meta["rows"] = len(rows)
    write_meta(folder, meta)


def finish_files(folder: str, meta: dict[str, Any], columns: list[str], rows: int,
                 csv: bool = False) -> None:
    """The end of a run streamed into ``folder`` (``traces.parquet`` written as it went,
    ``rows`` rows): ``traces.csv`` with ``csv``, then ``run.json``."""
    meta = dict(meta, files=trace_file_infos(folder, rows, csv), columns=list(columns),
                rows=int(rows))
    write_meta(folder, meta)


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


def export_csv(run: str, out: str | None = None, allow_incomplete: bool = False) -> str:
    """Write the traces of the run folder (or traces file) ``run`` as CSV: to ``out``, or,
    without it, to ``RUN/traces.csv``, which ``run.json`` then lists (row count, size,
    SHA-256) like a CSV written by the run; returns the path written. The run is checked as
    :func:`runner.store.runs.read_run` checks it; an incomplete run (with ``allow_incomplete``)
    goes to ``out`` only. Problems raise :class:`DiagramError`."""
    from . import runs
    from .tracecsv import write_csv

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
    fd = take_lock(os.path.abspath(run), f"export into {run}") if into_run else None
    cols = meta.get("columns") if isinstance(meta.get("columns"), list) else None
    try:
        rows = [0]
        try:
            _atomic_write(out, lambda p: rows.__setitem__(
                0, write_csv(paths, p, parts=kind == "parts", columns=cols)))
        except OSError as e:
            raise DiagramError(f"cannot write: {e.strerror or e}", out) from None
        except Exception as e:  # noqa: BLE001 - a corrupt trace file: pyarrow's errors vary
            first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
            raise DiagramError(f"cannot read the traces: {first}", run) from None
        if into_run:
            info = _file_info(out, rows[0])
            files = [f for f in meta.get("files", []) if isinstance(f, dict)
                     and f.get("name") != "traces.csv"]
            meta = dict(meta, files=[info] + files)
            _atomic_write(os.path.join(run, "run.json"),
                         lambda p: write_meta_file(p, meta))
    finally:
        if fd is not None:
            release_lock(os.path.abspath(run), fd)
    return out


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


# reading runs (runner.store.runs), importable from here as before
from .runs import _sha256, columns_of, read_run  # noqa: E402,F401
