"""Everything FMU: the ``fmu`` block (FMI 2.0 / 3.0, co-simulation and Model Exchange),
building FMUs from C sources, and exporting blocks and diagrams as FMUs and SSP packages.

The block: ``block`` (:class:`FMUBlock`, and :class:`FMUModelExchange` over ``me``'s solver),
``description`` (modelDescription.xml), ``archive`` (unpacking safely), ``ports``, ``typed``,
``interface``, ``lifecycle``, ``stepping``, ``calls``, ``logs``, ``shared``, ``unload``,
``errors``, ``inspect``; in the compiled loop: ``compiled`` and ``nbcalls`` over the arrays of
``layout``. Importing the package registers the ``fmu`` type. Building: ``make/``. Exporting:
``export/``.

May import: ``core``, ``engine`` (a block isolated in a worker process), ``loader`` (the
safe YAML reader, a diagram to export).
"""
from __future__ import annotations

from .archive import MAX_UNPACKED_BYTES
from .block import FMUBlock
from .calls import NativeCalls
from .errors import FMUError

__all__ = ["FMUBlock", "FMUError", "MAX_UNPACKED_BYTES", "NativeCalls"]
