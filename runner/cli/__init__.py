"""The ``legcosim`` command: argument parsing and the thin commands over the library.

- ``commands``: every command (``main``); ``args``: their parsers;
- ``guard``: a run guarded against ``exit()`` and hangs in native code (observed runs);
- ``interop``: ``export-fmu`` and ``export-ssp``; ``inspect``: ``legcosim inspect``.

The only part of the runner that prints or exits. May import every other part.
"""
from .commands import main

__all__ = ["main"]
