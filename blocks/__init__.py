"""legcosim block library.

``registry()`` maps each YAML ``type:`` name to its Block class. The runner only ever sees
this mapping; it imports no block module by name.
"""
from __future__ import annotations

import importlib

from .base import REQUIRED, Block, BlockError, Param, Port

# Modules whose Block subclasses are registered, in the order `legcosim blocks` lists them.
BLOCK_MODULES = (
    "legcosim.blocks.generic",
    "legcosim.blocks.monitor",
    "legcosim.blocks.leg.trajectory",
    "legcosim.blocks.leg.kinematics",
    "legcosim.blocks.leg.dynamics",
    "legcosim.blocks.leg.force",
    "legcosim.blocks.leg.allocation",
    "legcosim.blocks.leg.muscle",
    "legcosim.blocks.leg.motor",
    "legcosim.blocks.leg.drive",
    "legcosim.blocks.leg.plant",
)


def _subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _subclasses(sub)


def registry() -> dict[str, type[Block]]:
    """All registered block types by YAML type name."""
    for mod in BLOCK_MODULES:
        importlib.import_module(mod)
    reg: dict[str, type[Block]] = {}
    for sub in _subclasses(Block):
        if sub.type_name:
            reg[sub.type_name] = sub
    return reg


__all__ = ["Block", "BlockError", "Param", "Port", "REQUIRED", "registry", "BLOCK_MODULES"]
