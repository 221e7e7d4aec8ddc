"""The values of a diagram: ``$name`` references and ``= expr`` strings resolved against the
merged ``params``, ``--set`` items parsed, numbers with units converted (times to seconds,
lists entry by entry), each problem said at the line that wrote the value."""
from __future__ import annotations

from typing import Any

import numpy as np
import yaml

from legcosim.blocks.base import did_you_mean as _mean
from legcosim.runner.core import units
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.core.expr import ExprError, evaluate

from .yamlio import INT64_MAX, INT64_MIN, LMap, _Loader

__all__ = ["Resolver", "convert_list", "parse_set", "plain", "seconds", "unit_error"]


class Resolver:
    """Resolves ``$name`` references and ``= expr`` strings against the merged params."""

    def __init__(self, params: LMap):
        self.params = params
        self.busy: set[str] = set()
        self.from_set: list[str] = []  # the --set items the last lookups read
        # (name, value, file, line) of the named values with a unit the last lookups read
        self.unit_reads: list[tuple] = []

    def lookup(self, name: str):
        node: Any = self.params
        parts = name.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                here = node if isinstance(node, dict) else {}
                prefix = ".".join(parts[:i])
                opts = [(prefix + "." if prefix else "") + str(k) for k in here]
                raise ExprError(f"unknown parameter '{name}'{_mean(name, opts)}")
            origin = getattr(node, "srcfile", {}).get(part)
            if origin and i == len(parts) - 1 and origin.startswith("--set"):
                self.from_set.append(origin)
            if i == len(parts) - 1 and isinstance(node[part], str) and \
                    units.parse(node[part]) is not None:  # a unit no block's from: converted
                from .groupunits import where_of

                self.unit_reads.append((name, node[part], *where_of(node, part)))
            node = node[part]
        if name in self.busy:
            raise ExprError(f"parameter '{name}' refers to itself")
        self.busy.add(name)
        try:
            return self.value(node)
        finally:
            self.busy.discard(name)

    def value(self, v):
        if isinstance(v, str):
            s = v.strip()
            if s.startswith("$"):
                return self.lookup(s[1:].strip())
            if s.startswith("="):
                out = evaluate(s[1:], self.lookup)
                if isinstance(out, int) and not isinstance(out, bool) and \
                        not INT64_MIN <= out <= INT64_MAX:  # as a YAML integer (yamlio)
                    raise ExprError(f"the value {out} is outside the 64-bit integer range "
                                    "(+-9.2e18); write a float if that is what is meant")
                return out
            return v
        if isinstance(v, list):
            return [self.value(x) for x in v]
        if isinstance(v, dict):
            return {k: self.value(x) for k, x in v.items()}
        return v


def parse_set(item: str) -> tuple[str, Any]:
    if "=" not in item:
        raise DiagramError("expected BLOCK.PARAM=VALUE (or GROUP.KEY=VALUE)", f"--set {item}")
    key, val = item.split("=", 1)
    key = key.strip()
    try:  # the diagram files' number rules (YAML 1.2 floats: 1e5, 6e-1)
        value = yaml.load(val, Loader=_Loader) if val.strip() else ""  # noqa: S506 - safe
    except yaml.YAMLError:
        raise DiagramError("cannot parse the value", f"--set {item}") from None
    if isinstance(value, int) and not isinstance(value, bool) and \
            not INT64_MIN <= value <= INT64_MAX:
        raise DiagramError(f"integer {value} is outside the 64-bit range (+-9.2e18); write a "
                           f"float ({float(value):.6g}) if that is what is meant",
                           f"--set {item}")
    return key, value


def seconds(what, v, w):
    """``"300 ms"`` -> 0.3; anything else as it is."""
    pv = units.parse(v) if isinstance(v, str) else None
    if pv is None:
        return v
    try:  # to 15 digits: "100 us" is the step 1e-4, not pint's 9.999999999999999e-05
        return float(f"{units.convert(pv[0], pv[1], 's'):.15g}")
    except ValueError as e:
        raise DiagramError(f"{what} is a time in s; '{v}' is not ({e})", w.file,
                           w.line) from None


def unit_error(block, param, unit, why, pw, reads) -> DiagramError:
    """A unit of the wrong dimension: at the block's line, or, for a value the block read
    through ``$NAME`` from ``params``, at the line that wrote the value."""
    if not reads:
        return DiagramError(f"block '{block}': parameter '{param}' is in {unit}; {why}",
                            pw.file, pw.line)
    name, _, file, line = reads[0]
    at = f"{pw.file}:{pw.line}" if pw.line else pw.file
    return DiagramError(f"params {name}: block '{block}' reads it as '{param}' in {unit} "
                        f"({at}); {why}", file, line)


def convert_list(v, unit: str):
    """A list (or rows) whose ``"<number> <unit>"`` entries are converted to ``unit``."""
    if isinstance(v, list):
        return [convert_list(x, unit) for x in v]
    pv = units.parse(v) if isinstance(v, str) else None
    if pv is None:
        return v
    try:
        return units.convert(pv[0], pv[1], unit)
    except ValueError as e:
        raise ValueError(f"'{v}' is not ({e})") from None


def plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [plain(x) for x in v]
    return v
