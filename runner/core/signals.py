"""SIGINT and SIGTERM: stop a run at a tick boundary, never in the middle of a write.

The command line calls :func:`install` once. Then SIGINT raises ``KeyboardInterrupt`` and
SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``), which the master turns into an
interrupted run with the traces so far, and :func:`received` tells which signal came first
(exit status 128 + its number: 130 for SIGINT, 143 for SIGTERM). Only the first signal
raises; a second one is recorded and ignored (so that the partial traces get written), a
third one raises again (a way out of a block that hangs while it is being closed).

:func:`critical` marks a section that must not be interrupted (writing a run folder): signals
that arrive inside it are held until it ends. With the handlers installed they are then
only recorded (the caller asks :func:`received`); without them (a library user), the
section installs its own holding handlers and delivers the held signal when it ends.
"""
from __future__ import annotations

import contextlib
import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that a run stops the same way."""


_state = {"installed": False, "critical": 0, "first": None, "count": 0}


def _raise(signum: int):
    if signum == signal.SIGTERM:
        raise Terminated()
    raise KeyboardInterrupt()


def _handler(signum, frame):  # noqa: ARG001 - signal handler signature
    _state["count"] += 1
    if _state["first"] is None:
        _state["first"] = signum
    if _state["critical"]:
        return  # held: the write in progress finishes first
    if _state["count"] != 2:
        _raise(signum)


_previous: dict = {}


def install() -> None:
    """Route SIGINT/SIGTERM through this module (the command line does this once);
    :func:`uninstall` puts the previous handlers back."""
    if threading.current_thread() is not threading.main_thread():
        return
    for s in SIGNALS:
        old = signal.signal(s, _handler)
        _previous.setdefault(s, old)
    _state.update(installed=True, first=None, count=0, critical=0)


def uninstall() -> None:
    if _state["installed"] and threading.current_thread() is threading.main_thread():
        for s, h in list(_previous.items()):
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _previous.clear()
    _state.update(installed=False, critical=0)


def received() -> int | None:
    """The first signal received since :func:`install` (None: none)."""
    return _state["first"]


def handled() -> int:
    """How many SIGINT/SIGTERM the handler has seen since :func:`install`."""
    return _state["count"]


def in_critical() -> bool:
    """Whether a section that must not be interrupted (a write) is in progress."""
    return _state["critical"] > 0


def exit_status(default: int = 130) -> int:
    """128 + the number of the first signal received."""
    s = _state["first"]
    return 128 + int(s) if s is not None else default


def raise_held(before: int | None) -> None:
    """After a :func:`critical` section inside a run (a streamed flush): if the first signal
    came during it (``received()`` was ``before``, None), raise it now, as it would have been
    raised outside the section."""
    s = _state["first"]
    if before is None and s is not None and _state["installed"] and _state["count"] == 1:
        _raise(s)


@contextlib.contextmanager
def critical():
    """Hold SIGINT/SIGTERM while the body runs."""
    if _state["installed"]:
        _state["critical"] += 1
        try:
            yield
        finally:
            _state["critical"] -= 1
        return
    if threading.current_thread() is not threading.main_thread():
        yield  # signals are only delivered to the main thread
        return
    held: list[int] = []
    old = {s: signal.signal(s, lambda n, f: held.append(n)) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if held:
            signal.raise_signal(held[0])
