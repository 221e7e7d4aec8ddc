"""A block or a diagram exported for other tools.

- ``writer``: ``legcosim export-fmu``, one block as an FMU (pythonfmu): its model
  description, resources and binary;
- ``slave`` / ``slave3``: what that FMU runs (FMI 2.0 / 3.0), the block inside pythonfmu's
  slave; ``binary``: the FMU's binary linking libpython;
- ``ssp``: ``legcosim export-ssp``, a diagram as an SSP package of such FMUs.

May import what :mod:`legcosim.runner.fmu` may.
"""
