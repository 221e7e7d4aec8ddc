"""One extraction folder and one loaded function table per FMU file, shared by its instances.

FMI 2.0 / 3.0 let an FMU be instantiated several times in one process from the same loaded
binary unless it declares ``canBeInstantiatedOnlyOncePerProcess`` (which the block enforces:
:meth:`~.stepping.GeneralStep._claim_instance`); the instances share nothing but the code.
A muscle diagram has fifteen motor FMUs of one file: unpacking the archive fifteen times and
letting fmpy bind its ~80 API functions fifteen times (fmpy reads each Python wrapper's
``inspect.signature``: about 5 ms per instance) was most of the diagram's run time.

:func:`acquire` gives every block of one file (unchanged since: :func:`.archive.file_key`)
the same :class:`Binary`: the folder is unpacked by the first (:func:`.archive.extract`, with
its size budget) and removed when the last one calls :meth:`Binary.release`.
:meth:`Binary.slave` builds the first fmpy slave of a class as fmpy does and keeps the
state fmpy set up before instantiation (its bound function table); the next slaves are copies
of that state, each with its own ``dlopen`` of the same library (``CDLL`` of the same path:
the same handle, one more reference), so fmpy's ``freeInstance`` / ``freeLibrary``
(``dlclose``) stays balanced per slave and the library stays mapped while any of them lives.
The function table is dropped with the last user, before the library can be unloaded.
"""
from __future__ import annotations

import ctypes
import threading
from pathlib import Path

from .archive import extract, file_key, remove

__all__ = ["Binary", "acquire", "shared_folders"]

_BINARIES: dict = {}     # archive.file_key -> Binary
_LOCK = threading.Lock()


class Binary:
    """The unpacked FMU file ``path`` and the fmpy state its slaves share (``users``: the
    blocks holding it)."""

    def __init__(self, key: tuple, folder: str):
        self.key, self.folder = key, folder
        self.users = 1
        self._proto: dict = {}   # slave class -> its attributes after fmpy's __init__

    def slave(self, cls, kw: dict):
        """An fmpy ``cls`` (FMU2Slave / FMU3Slave) for this folder, not instantiated yet."""
        with _LOCK:
            proto = self._proto.get(cls)
        if proto is None:
            s = cls(**kw)
            with _LOCK:
                self._proto.setdefault(cls, dict(s.__dict__))
            return s
        s = cls.__new__(cls)
        s.__dict__.update(proto)
        s.instanceName = kw.get("instanceName") or proto["modelIdentifier"]
        s.dll = ctypes.CDLL(proto["dll"]._name)  # one more reference to the loaded library
        return s

    def release(self) -> None:
        """This block is done with the folder (its slave is freed): the last one removes it."""
        with _LOCK:
            self.users -= 1
            last = self.users <= 0
            if last and _BINARIES.get(self.key) is self:
                del _BINARIES[self.key]
            if last:
                self._proto.clear()
        if last:
            remove(self.folder)


def acquire(path: Path) -> Binary:
    """The shared :class:`Binary` of the FMU file ``path`` (extracted now if no live block
    holds it); the caller calls :meth:`Binary.release` once."""
    key = file_key(path)
    with _LOCK:
        b = _BINARIES.get(key)
        if b is not None:
            b.users += 1
            return b
    folder = extract(path)
    with _LOCK:
        b = _BINARIES.get(key)
        if b is None:
            b = _BINARIES[key] = Binary(key, folder)
            return b
        b.users += 1  # another thread unpacked it meanwhile: use that one
    remove(folder)
    return b


def shared_folders() -> dict[str, int]:
    """The shared extraction folders alive in this process and their number of users."""
    with _LOCK:
        return {b.folder: b.users for b in _BINARIES.values()}
