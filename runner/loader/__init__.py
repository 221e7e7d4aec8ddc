"""Diagram files -> a checked :class:`~legcosim.runner.engine.master.System`.

- ``diagram``: the entry, :func:`diagram.load` (a YAML diagram or an SSP package) and
  :class:`diagram.Loaded`;
- ``assemble``: a YAML diagram read, resolved and checked, in named stages;
- ``merge``, ``includes``, ``yamlio``: reading the files (includes, the safe YAML reader
  with line numbers, the limits on what a file may make the loader do);
- ``schema``: the keys a diagram may hold; ``reference``: the reference page made from it;
- ``groupunits``, ``portunits``: units in ``params`` groups; the unit of every port;
- ``ssp``: an SSP package as a YAML diagram, then loaded as one.

May import: ``core``, ``engine``. FMU blocks reach it through the block registry, as every
block type does.
"""
