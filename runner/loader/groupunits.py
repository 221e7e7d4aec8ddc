"""Numbers with units in ``params`` groups: ``params: {motor: {i_max: 6 A}}``.

A group that blocks take with ``from: GROUP`` gives each of its entries the unit that those
blocks declare for the parameter of that name (``dc_motor`` declares ``i_max`` in ``A``), so a
value written with a unit is converted once, where it was written, to a plain number in that
unit, before anything reads it: an expression over it (``"= motor.Kt * motor.i_max"``) then
computes with the same number as if it had been written plainly. A unit of the wrong
dimension is reported at the line that wrote it (the user's file, or the ``--set``).
"""
from __future__ import annotations

from typing import Any

from legcosim.runner.core import units
from legcosim.runner.core.errors import DiagramError


def group_of(params, path: str):
    """The params group at dotted ``path``, or None."""
    node: Any = params
    for part in str(path).split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node if isinstance(node, dict) else None


def where_of(node, key) -> tuple[str, int | None]:
    """(file, line) where ``node[key]`` was written (``--set ...`` has no line)."""
    src = getattr(node, "srcfile", {}).get(key) or getattr(node, "file", "") or "<params>"
    line = None if str(src).startswith("--set") else getattr(node, "lines", {}).get(key)
    return src, line


def convert_groups(m, reg) -> list[DiagramError]:
    """Convert, in place, every ``"<number> <unit>"`` entry of a group taken by ``from:``
    to the unit its blocks declare; the errors, one per wrong entry."""
    errors: list[DiagramError] = []
    done: dict[tuple[int, str], tuple[str, str, str]] = {}  # entry -> (unit, block, text)
    for name, (spec, _w) in m.blocks.items():
        tname = spec.get("type")
        cls = reg.get(tname) if isinstance(tname, str) else None
        if cls is None or "from" not in spec:
            continue
        declared = {p.name: p for p in cls.param_specs()}
        groups = spec["from"] if isinstance(spec["from"], list) else [spec["from"]]
        for g in groups:
            node = group_of(m.params, g)
            if node is None:
                continue  # the loader reports the unknown group at the block
            for k in list(node):
                p = declared.get(k)
                if p is None or not p.unit or k in spec or p.kind not in ("float", "any"):
                    continue
                key = (id(node), k)
                if key in done:
                    unit, other, text = done[key]
                    if unit != p.unit:
                        file, line = where_of(node, k)
                        errors.append(DiagramError(
                            f"params {g}.{k}: '{text}' is taken in {unit} by block '{other}' "
                            f"and in {p.unit} by block '{name}' ({tname}); write a plain "
                            "number or split the group", file, line))
                    continue
                v = node[k]
                pv = units.parse(v) if isinstance(v, str) else None
                if pv is None:
                    continue
                try:
                    node[k] = units.convert(pv[0], pv[1], p.unit)
                except ValueError as e:
                    file, line = where_of(node, k)
                    errors.append(DiagramError(
                        f"params {g}.{k}: block '{name}' ({tname}) takes it as '{k}' in "
                        f"{p.unit} (from: {g}); '{v}' is not ({e})", file, line))
                    done[key] = (p.unit, name, v)  # one line per entry, not per block
                    continue
                done[key] = (p.unit, name, v)
    return errors
