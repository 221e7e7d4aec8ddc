"""legcosim block library.

``registry()`` maps each YAML ``type:`` name to its Block class. Block families register
through ONE mechanism, the entry-point group ``legcosim.blocks`` (this project's
``pyproject.toml`` lists its own families there, the ``fmu`` block included; an installed
package adds its own the same way): each entry point names a module, and every Block
subclass with a ``type_name`` defined in that module (or package) is a block type, in the
module's order. ``module_blocks`` does the same for one module, which is how a diagram's
``python: [my_blocks.py]`` files add types.
"""
from __future__ import annotations

from functools import lru_cache
from types import ModuleType

from .base import REQUIRED, Block, BlockError, Param, Port, StopSimulation
from .kernel import Kernel, KernelBlock, KernelStateBlock

GROUP = "legcosim.blocks"


def module_blocks(mod: ModuleType) -> list[type[Block]]:
    """The Block subclasses with a ``type_name`` that ``mod`` (or its package) defines."""
    out: list[type[Block]] = []
    for v in list(vars(mod).values()):
        if isinstance(v, type) and issubclass(v, Block) and v.type_name and v not in out \
                and (v.__module__ == mod.__name__ or
                     v.__module__.startswith(mod.__name__ + ".")):
            out.append(v)
    return out


def add_types(reg: dict[str, type[Block]], classes, origin: str) -> None:
    """Add ``classes`` to ``reg``; a type name that is taken by another class is an error."""
    for cls in classes:
        old = reg.get(cls.type_name)
        if old is not None and old is not cls:
            raise BlockError(f"{origin}: block type '{cls.type_name}' ({cls.__module__}."
                             f"{cls.__qualname__}) is already defined by {old.__module__}."
                             f"{old.__qualname__}")
        reg[cls.type_name] = cls


@lru_cache(maxsize=1)
def _installed() -> tuple[tuple[str, type[Block]], ...]:
    from importlib.metadata import entry_points

    reg: dict[str, type[Block]] = {}
    for ep in entry_points(group=GROUP):
        origin = f"entry point '{ep.name} = {ep.value}' ({GROUP})"
        try:
            mod = ep.load()
        except Exception as e:  # noqa: BLE001 - a broken installed package
            raise BlockError(f"{origin} failed to load: {type(e).__name__}: {e}") from None
        if not isinstance(mod, ModuleType):
            raise BlockError(f"{origin} must name a module")
        add_types(reg, module_blocks(mod), origin)
    if not reg:
        raise BlockError(f"no block types: the entry-point group '{GROUP}' is empty "
                         "(is legcosim installed? `pip install -e .`)")
    return tuple(reg.items())


def registry() -> dict[str, type[Block]]:
    """All installed block types by YAML type name (a new dict each call)."""
    return dict(_installed())


__all__ = ["Block", "BlockError", "Param", "Port", "REQUIRED", "GROUP", "registry",
           "module_blocks", "add_types"]
