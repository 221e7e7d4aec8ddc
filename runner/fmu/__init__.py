"""The ``fmu`` block: an FMI 2.0 or 3.0 FMU (co-simulation or Model Exchange) as a legcosim block.

The package splits along the block's seams: ``errors`` (FMUError, message helpers), ``logs``
(FMU log messages), ``archive`` (zip safety, the platform binary, extraction),
``description`` (modelDescription.xml: reading, validation, value-reference checks),
``ports`` (variables -> ports and parameters), ``calls`` (the raw per-step C calls),
``lifecycle`` (set up, initialise, reset, close), ``stepping`` (the general step, stop
requests), ``compiled`` (the block in the compiled loop), ``block`` (:class:`FMUBlock`:
construction and the Float64 step), ``interface`` (co-simulation or Model Exchange) and ``me``
(a Model Exchange FMU integrated by the block's solver). Importing the package registers the
``fmu`` type.
"""
from __future__ import annotations

from .archive import MAX_UNPACKED_BYTES
from .block import FMUBlock
from .calls import NativeCalls
from .errors import FMUError

__all__ = ["FMUBlock", "FMUError", "MAX_UNPACKED_BYTES", "NativeCalls"]
