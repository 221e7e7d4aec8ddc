"""Writing files so that a reader never sees half of one.

``atomic_write`` is the public helper for every file legcosim writes (run folders, tables,
figures, the reproduction report): write to a temporary file in the target's folder, then
rename it over the target (atomic on POSIX and Windows within one file system).
"""
from __future__ import annotations

import os
import tempfile
from typing import Callable


def umask() -> int:
    """The process' current umask (read without changing it for longer than the call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write: Callable[[str], object]) -> None:
    """Call ``write(tmp)`` to write a temporary file next to ``path``, then rename it to
    ``path``. On any exception (also KeyboardInterrupt) the temporary file is removed and
    ``path`` is left as it was. The file gets the permissions of an ordinary new file
    (0666 minus the umask), not ``mkstemp``'s 0600."""
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=d)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def fsync_dir(path: str) -> None:
    """Flush a folder's entries (new or renamed files) to disk; best effort: a folder that
    cannot be opened or synced (some file systems) is left as it is."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_problem(e: BaseException, path: str) -> str:
    """What went wrong writing ``path`` (the file the error names, when it names one), as
    a phrase: a full disk (or quota) says so plainly, as ``no space left on the device
    writing FILE``."""
    import errno

    name = getattr(e, "filename", None) or path
    code = getattr(e, "errno", None)
    text = getattr(e, "strerror", None) or str(e)
    if code in (errno.ENOSPC, errno.EDQUOT) or "No space left on device" in str(e):
        return f"no space left on the device writing {name}"
    return f"cannot write {name}: {text}"
