"""The variable table of an FMU generated from the Python block it reimplements.

An FMU source folder in ``fmus/`` holds ``model.c`` and either a hand-written
``variables.json`` (test FMUs without a Python twin, see :mod:`runner.fmu.make.build`) or an
``fmu.yaml`` naming the block whose C twin it is. From ``fmu.yaml`` the builder generates the
table: every name, start value, unit, description, range and enumeration comes from the
block's ``Param`` and ``Port`` declarations, so the Python block stays the one source of truth
for its parameters; ``fmu.yaml`` says only what the block cannot::

    block: dc_motor                    # the YAML type name of the Python block
    description: "..."                 # the FMU's description
    defaultExperiment: {startTime: 0, stopTime: 0.05, stepSize: 1.0e-4}
    python_only: [gear_eff]            # Params the C model does not implement (the block's
                                       # defaults must switch them off)
    ports_with: {start: reference}     # parameter values that give the block all its ports
    stand_ins:                         # a Param whose default is None: the FMU start value
      Jn: {start: 0.0, min: 0, means: J}   # standing for it and what it means
    initialDependencies: {x: [ref, x0]}    # outputs whose initial value reads these
    variants:                          # one FMU per variant (default: one, the folder's name)
      dc_motor:
        description: "..."             # appended to the FMU's description
        units: {m|rad: rad}            # FMI allows ONE unit per variable: the variant picks
                                       # one of the block's alternatives
        choices: {mode: [position]}    # a choice restricted to some of its words

Rules: a ``float`` Param is a Float64 parameter, ``int`` an Integer, ``bool`` a Boolean, a
``str`` with ``choices`` an Enumeration whose items are the words (item k has the value k, the
position of the word in the block's choices), a ``vector`` one Float64 per entry (``q0[1]``,
``q0[2]``, ...). The checks ``positive``/``nonnegative`` of ``blocks.base`` become ``> 0`` /
``>= 0`` in the description and ``nonnegative`` a ``min`` of 0 (an Integer that must be
positive gets ``min`` 1); other checks are the C model's to repeat. Input ports become inputs
(start 0), output ports calculated outputs, a port of width n the variables ``x[1]`` ...
``x[n]``. ``dt`` is never a parameter (the FMU's step is the communication step).

A library: no printing; problems raise :class:`FMUBuildError`.
"""
from __future__ import annotations

import os
from pathlib import Path

from .table import FMUBuildError, read_table_file

__all__ = ["SPEC_FILE", "load_spec", "variant_names", "generate_table", "read_table_file"]

SPEC_FILE = "fmu.yaml"
_SPEC_KEYS = {"block", "description", "defaultExperiment", "python_only", "ports_with",
              "stand_ins", "initialDependencies", "variants", "states"}
_VARIANT_KEYS = {"description", "units", "choices"}


def load_spec(src_dir: str | os.PathLike) -> dict:
    """Read and check ``<src_dir>/fmu.yaml`` (the safe YAML reader of diagrams: duplicate keys
    are an error)."""
    from legcosim.runner.loader.yamlio import load_text

    path = Path(src_dir) / SPEC_FILE
    spec = read_table_file(path, lambda text: load_text(text, str(path)))
    if not isinstance(spec, dict) or not isinstance(spec.get("block"), str):
        raise FMUBuildError(f"{path}: needs 'block: <the Python block type>'")
    unknown = set(spec) - _SPEC_KEYS
    if unknown:
        raise FMUBuildError(f"{path}: unknown keys {sorted(unknown)}; known: "
                            f"{', '.join(sorted(_SPEC_KEYS))}")
    variants = spec.get("variants") or {Path(src_dir).name: {}}
    if not isinstance(variants, dict):
        raise FMUBuildError(f"{path}: 'variants' must map FMU names to their settings")
    for name, v in variants.items():
        if not isinstance(v, dict) or set(v) - _VARIANT_KEYS:
            raise FMUBuildError(f"{path}: variant {name!r}: a mapping with the keys "
                                f"{', '.join(sorted(_VARIANT_KEYS))}")
    return dict(spec, variants=variants, _path=str(path))


def variant_names(src_dir: str | os.PathLike) -> list[str]:
    """The FMUs that the folder's ``fmu.yaml`` describes, in its order."""
    return list(load_spec(src_dir)["variants"])


def _block_class(name: str, where: str):
    from legcosim.blocks import registry

    from legcosim.blocks.base import did_you_mean

    reg = registry()
    if name not in reg:
        raise FMUBuildError(f"{where}: unknown block type {name!r}{did_you_mean(name, reg)}")
    return reg[name]


def _limits(p) -> tuple[str, float | None]:
    """(description suffix, min) of a Param's check."""
    from legcosim.blocks.base import nonnegative, positive

    if p.check is positive:
        return ", > 0", (1.0 if p.kind == "int" else None)
    if p.check is nonnegative:
        return ", >= 0", 0.0
    return "", None


def _unit(unit: str, variant: dict, what: str) -> str:
    """The one unit of a variable: the block's, or the variant's pick among alternatives."""
    if "|" not in unit:
        return unit
    pick = (variant.get("units") or {}).get(unit)
    if pick is None:
        raise FMUBuildError(f"{what}: unit {unit!r} lists alternatives and an FMU variable "
                            f"has one unit: the variant must pick one (units: {{{unit}: ...}})")
    if pick not in unit.split("|"):
        raise FMUBuildError(f"{what}: unit {pick!r} is not one of the block's {unit!r}")
    return pick


def _parameters(cls, spec: dict, variant: dict, where: str) -> list[dict]:
    stand_ins = spec.get("stand_ins") or {}
    python_only = set(spec.get("python_only") or ())
    restrict = variant.get("choices") or {}
    names = {p.name for p in cls.param_specs()}
    for key in list(stand_ins) + list(python_only) + list(restrict):
        if key not in names:
            raise FMUBuildError(f"{where}: block '{cls.type_name}' has no parameter {key!r}")
    out = []
    for p in cls.param_specs():
        if p.name == "dt" or p.name in python_only:
            continue
        what = f"{where}: parameter {p.name!r}"
        suffix, vmin = _limits(p)
        doc, default = p.doc + suffix, p.default
        if default is None:
            s = stand_ins.get(p.name)
            if s is None:
                raise FMUBuildError(f"{what}: the block's default is None; give its FMU start "
                                    f"value in stand_ins")
            default, vmin = s["start"], s.get("min")
            doc = p.doc + (f"; FMU start value = the block's default: {s['means']}"
                           if "means" in s else "")
        var = {"name": p.name, "causality": "parameter", "description": doc}
        if p.choices:
            words = list(restrict.get(p.name, p.choices))
            if not set(words) <= set(p.choices):
                raise FMUBuildError(f"{what}: choices {words} are not among the block's "
                                    f"{list(p.choices)}")
            start = default if default in words else words[0]
            out.append(dict(var, type="Enumeration", start=start,
                            items={w: list(p.choices).index(w) for w in words}))
        elif p.kind == "bool":
            out.append(dict(var, type="Boolean", start=bool(default)))
        elif p.kind == "int":
            out.append(dict(var, type="Integer", start=int(default),
                            **({"min": int(vmin)} if vmin is not None else {})))
        elif p.kind in ("float", "vector", "number_or_vector"):
            unit = _unit(p.unit, variant, what)
            values = list(default) if isinstance(default, (list, tuple)) or \
                hasattr(default, "__len__") else None
            extra = ({"unit": unit} if unit else {}) | \
                ({"min": vmin} if vmin is not None else {})
            if values is None:
                out.append(dict(var, start=float(default), **extra))
            else:
                out += [dict(var, name=f"{p.name}[{k}]", start=float(x),
                             description=f"{doc} (entry {k})", **extra)
                        for k, x in enumerate(values, start=1)]
        else:
            raise FMUBuildError(f"{what}: a {p.kind!r} parameter has no FMU type; list it "
                                f"in python_only")
    return out


def _ports(block, spec: dict, variant: dict, where: str) -> list[dict]:
    deps = spec.get("initialDependencies") or {}
    out, seen = [], set()
    for caus, ports in (("input", block.in_ports), ("output", block.out_ports)):
        for p in ports:
            width = block._static_width(p)
            what = f"{where}: port {p.name!r}"
            if width is None:
                raise FMUBuildError(f"{what}: its width is inherited ('*'): an FMU needs a "
                                    f"fixed width")
            unit = _unit(p.unit, variant, what)
            names = [p.name] if width == 1 else [f"{p.name}[{k}]" for k in range(1, width + 1)]
            for k, n in enumerate(names, start=1):
                var = {"name": n, "causality": caus,
                       "description": p.doc + (f" (entry {k})" if width > 1 else "")}
                if unit:
                    var["unit"] = unit
                if caus == "input":
                    var["start"] = 0.0
                elif n in deps:
                    var["initialDependencies"] = list(deps[n])
                seen.add(n)
                out.append(var)
    for n in deps:
        if n not in seen:
            raise FMUBuildError(f"{where}: initialDependencies names {n!r}, not an output "
                                f"of the block")
    return out


def generate_table(src_dir: str | os.PathLike, variant: str | None = None) -> dict:
    """The variable table (the ``variables.json`` form of :mod:`runner.fmu.make.build`) of the FMU
    ``variant`` (default: the first) described by ``<src_dir>/fmu.yaml``."""
    spec = load_spec(src_dir)
    where = spec["_path"]
    if variant is None:
        variant = next(iter(spec["variants"]))
    if variant not in spec["variants"]:
        raise FMUBuildError(f"{where}: no variant {variant!r}; known: "
                            f"{', '.join(spec['variants'])}")
    var = spec["variants"][variant]
    cls = _block_class(spec["block"], where)
    try:
        block = cls(name="fmu", **(spec.get("ports_with") or {}))
    except Exception as e:  # noqa: BLE001 - the block's own refusal, with its words
        raise FMUBuildError(f"{where}: block '{cls.type_name}' with {spec.get('ports_with')}:"
                            f" {e}") from None
    description = " ".join(x for x in (spec.get("description", ""), var.get("description", ""))
                           if x)
    return {
        "modelName": variant, "modelIdentifier": variant, "description": description,
        "defaultExperiment": dict(spec.get("defaultExperiment") or {}),
        "variables": _parameters(cls, spec, var, where) + _ports(block, spec, var, where),
        "states": list(spec.get("states") or []),  # Model Exchange too (runner/fmu/make/table.py)
    }
