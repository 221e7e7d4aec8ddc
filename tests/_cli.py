"""What the tests of the ``legcosim`` command share: the executable next to this Python, and
the check that an error is said in one line."""
from __future__ import annotations

import os
import sys

EXE = os.path.join(os.path.dirname(sys.executable), "legcosim")


def one_line(capsys) -> str:
    """The one line the command wrote to stderr (never a traceback), stripped."""
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()
