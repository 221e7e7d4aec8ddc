"""Errors the runner reports to users: one line each, never a traceback."""
from __future__ import annotations


def one_line(text: str) -> str:
    """``text`` without line breaks or other control characters (escaped as Python writes
    them, ``\\n``), so that a name or a file name cannot make one message two lines."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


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

    def __str__(self) -> str:  # one line, whatever a file name or a name in it holds
        message, file = one_line(str(self.message)), self.file
        if file is None:
            return message
        file = one_line(str(file))
        if self.line is None:
            return f"{file}: {message}"
        return f"{file}:{self.line}: {message}"


class FMUWarning(UserWarning):
    """Something about an FMU that a user should hear but that does not stop it (a defect of
    its model description that fmpy's simulation tolerates). The CLI prints it as one line
    ``warning: ...`` on stderr."""


class FMUNote(FMUWarning):
    """A remark about how an FMU runs (inputs no wire drives keep their start values); the
    CLI prints it as one line ``note: ...``."""
