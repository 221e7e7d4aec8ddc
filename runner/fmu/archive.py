"""The FMU file as a zip archive: safety checks before anything is extracted, and the binary.

A zip entry that would land outside the extraction folder (an absolute path, a drive letter,
a backslash or a ``..`` component) is refused here, before anything is extracted, because
``fmpy.extract`` lets ``..`` through and relies on :mod:`zipfile` silently rewriting it; so is
an archive that would unpack to more than ``MAX_UNPACKED_BYTES`` (alone, or with the other
FMUs this process has unpacked) and one without a binary for this platform. Errors are one-line :class:`BlockError`\\ s naming the ``path`` parameter.
"""
from __future__ import annotations

import os
import re
import shutil
import tempfile
import threading
import zipfile
from pathlib import Path

from legcosim.blocks.base import BlockError

from .errors import one_line

__all__ = ["MAX_UNPACKED_BYTES", "file_key", "archive_names", "library_entry", "check_binary",
           "extract", "remove", "live_folders"]

# an FMU that would unpack to more than this is refused (a zip bomb, or not an FMU), and so
# is one that would bring this process's extraction folders together past it (sweep and
# threshold workers share it: each gets 1/workers)
MAX_UNPACKED_BYTES = 4 * 2**30

_ARCHIVE_CACHE: dict = {}
_SIZES: dict = {}          # file_key -> bytes the archive unpacks to
_LIVE: dict = {}           # this process's extraction folders -> their unpacked bytes
_LIVE_LOCK = threading.Lock()
_SCANNED: set = set()      # (pid, temp folder) whose stale folders were removed
_STALE = re.compile(r"^legcosim_fmu_(\d+)_")
_DRIVE = re.compile(r"^[A-Za-z]:")


def file_key(path: Path) -> tuple:
    """A key that changes when the file is rebuilt (for the per-file caches)."""
    st = path.stat()
    return (str(path.resolve()), st.st_mtime_ns, st.st_size)


def _unsafe_entry(name: str) -> str | None:
    """Why extracting the zip entry ``name`` could write outside the target folder."""
    if "\x00" in name:
        return "contains a NUL character"
    if "\\" in name:
        return "contains a backslash (a path separator on Windows)"
    if name.startswith("/"):
        return "is an absolute path"
    if _DRIVE.match(name) or ":" in name:
        return "contains a drive letter or a colon"
    if ".." in name.split("/"):
        return "climbs out of the folder with '..'"
    return None


def archive_names(path: Path) -> frozenset:
    """The entry names of the FMU archive ``path``, after checking that it is a zip whose
    entries all stay inside the folder it is extracted to; raise BlockError otherwise."""
    key = file_key(path)
    if key in _ARCHIVE_CACHE:
        return _ARCHIVE_CACHE[key]
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError) as e:
        raise BlockError(f"FMU '{path}' is not an FMU: cannot open it as a zip archive "
                         f"({one_line(e)})", "path") from None
    total = 0
    for info in infos:
        why = _unsafe_entry(info.orig_filename)
        if why is not None:
            raise BlockError(f"FMU '{path}' is refused: its zip entry "
                             f"{info.orig_filename!r} {why} and could be written outside the "
                             "extraction folder", "path")
        total += info.file_size
    if total > MAX_UNPACKED_BYTES:
        raise BlockError(f"FMU '{path}' is refused: it would unpack to {total / 2**30:.1f} GiB "
                         f"(more than {MAX_UNPACKED_BYTES / 2**30:g} GiB)", "path")
    names = frozenset(i.filename for i in infos)
    _ARCHIVE_CACHE[key] = names
    _SIZES[key] = total
    return names


def library_entry(fmi_version: int, model_identifier: str) -> str:
    """The archive name of the shared library fmpy loads on this platform."""
    import fmpy
    plat = fmpy.platform if fmi_version == 2 else fmpy.platform_tuple
    return f"binaries/{plat}/{model_identifier}{fmpy.sharedLibraryExtension}"


def check_binary(path: Path, names: frozenset, fmi_version: int, ident: str) -> None:
    entry = library_entry(fmi_version, ident)
    if entry in names:
        return
    plats = sorted({n.split("/")[1] for n in names
                    if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]})
    has = f"binaries for {', '.join(plats)}" if plats else "no binaries"
    src = any(n.startswith("sources/") and n.endswith(".c") for n in names)
    raise BlockError(f"FMU '{path}' has no binary for this platform ({entry} is missing; the "
                     f"FMU has {has}{'; it ships C sources: rebuild it here' if src else ''})",
                     "path")


def extract(path: Path) -> str:
    """Extract the (checked) FMU into a fresh temporary folder and return the folder; the
    folder is removed again if extraction fails."""
    archive_names(path)
    need = _SIZES[file_key(path)]
    with _LIVE_LOCK:
        held = sum(_LIVE.values())
        if held + need > MAX_UNPACKED_BYTES:
            raise BlockError(f"FMU '{path}' is refused: unpacking it ({need / 2**20:.1f} MiB) "
                             f"would bring this process's unpacked FMUs to "
                             f"{(held + need) / 2**30:.2f} GiB (at most "
                             f"{MAX_UNPACKED_BYTES / 2**30:g} GiB; {len(_LIVE)} unpacked now)",
                             "path")
        _remove_stale()
        folder = tempfile.mkdtemp(prefix=f"legcosim_fmu_{os.getpid()}_")
        _LIVE[folder] = need
    try:
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
    except BaseException:
        remove(folder)
        raise
    return folder


def _remove_stale() -> None:
    """Extraction folders of legcosim processes that died without removing them (a segfault
    or SIGKILL in native code): ``legcosim_fmu_PID_*`` in the temp folder whose process is
    gone (no process of that id: a live one, someone else's or this one, keeps its folder).
    Once per process and temp folder: a folder left by a process that dies later is removed
    by the next process that unpacks an FMU (a forked worker is a process of its own)."""
    tmp = tempfile.gettempdir()
    if (os.getpid(), tmp) in _SCANNED:
        return
    _SCANNED.add((os.getpid(), tmp))
    try:
        entries = os.listdir(tmp)
    except OSError:
        return
    for e in entries:
        m = _STALE.match(e)
        if m is None or int(m.group(1)) == os.getpid():
            continue
        try:
            os.kill(int(m.group(1)), 0)
        except ProcessLookupError:
            shutil.rmtree(os.path.join(tmp, e), ignore_errors=True)
        except (PermissionError, OverflowError, OSError):
            pass  # alive (someone else's), or not a pid


def remove(folder: str) -> None:
    """Remove an extraction folder made by :func:`extract` (its bytes leave the budget)."""
    shutil.rmtree(folder, ignore_errors=True)
    with _LIVE_LOCK:
        _LIVE.pop(folder, None)


def live_folders() -> list[str]:
    """This process's extraction folders (removed by the exit path of runner.store.stream)."""
    with _LIVE_LOCK:
        return list(_LIVE)
