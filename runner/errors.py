"""Errors the runner reports to users: one line each, never a traceback."""
from __future__ import annotations


class DiagramError(Exception):
    """Invalid input: a diagram, an include, a ``--set`` override or a block parameter.

    ``str(err)`` is ``FILE:LINE: message`` (or ``FILE: message`` when no line is known).
    The CLI prints it and exits with status 2.
    """

    def __init__(self, message: str, file: str | None = None, line: int | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line

    def __str__(self) -> str:
        if self.file is None:
            return self.message
        if self.line is None:
            return f"{self.file}: {self.message}"
        return f"{self.file}:{self.line}: {self.message}"

