"""The FMU block's error type and the text helpers its messages share."""
from __future__ import annotations

from legcosim.blocks.base import BlockError
from legcosim.runner.core.errors import FMUNote, FMUWarning  # the loader filters them too

__all__ = ["FMUError", "FMUNote", "FMUWarning", "STATUS", "one_line", "status_name"]

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class FMUError(BlockError):
    """An FMU call failed. ``function`` is the FMI function, ``status`` its return code and
    ``messages`` the FMU's log messages (``(status, category, message)``)."""

    def __init__(self, message: str, function: str | None = None, status: int | None = None,
                 messages: tuple = (), param: str | None = None):
        super().__init__(message, param)
        self.function = function
        self.status = status
        self.messages = tuple(messages)


def status_name(status) -> str:
    """``"Error"`` for 3, the number itself for a code outside FMI's list."""
    return STATUS[status] if isinstance(status, int) and 0 <= status < 6 else str(status)


def one_line(text, limit: int = 400) -> str:
    t = " ".join(str(text).split())
    return t if len(t) <= limit else t[:limit - 3] + "..."
