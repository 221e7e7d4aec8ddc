"""The pieces every other part of the runner shares, and that import nothing of it.

- ``errors``: :class:`DiagramError` (``FILE:LINE: message``, one line), ``one_line``, and
  the FMU warning and note classes the CLI prints;
- ``files``: atomic writes (``atomic_write``) and the umask every written file honours;
- ``units``: numbers with units (pint), parsed and converted;
- ``expr``: the expressions of ``= expr`` parameters and of ``plot``'s signals, evaluated
  without ``eval``;
- ``signals``: SIGINT and SIGTERM, turned into a stop at a tick boundary.

May import: nothing of ``legcosim.runner`` (only ``legcosim.blocks`` where a block's own
error type is needed).
"""
