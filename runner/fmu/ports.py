"""Ports and parameters of an FMU block: which variables become ports, gathered how, and how
parameter values from YAML are checked and converted to the variables' types.

Every ``causality="input"`` / ``"output"`` variable of type Real (FMI 2.0) or Float64
(FMI 3.0) becomes a port of width 1 with the variable's unit, except that scalar variables
named ``q[1]``, ``q[2]``, ... ``q[n]`` (flat names, indices 1..n) are gathered into one port
``q`` of width n. ``inputs`` / ``outputs`` restrict and order the ports.
"""
from __future__ import annotations

import difflib
import re

import numpy as np

from legcosim.blocks.base import BlockError

__all__ = ["FLOAT_TYPES", "unit", "group", "select", "plan_parameters"]

FLOAT_TYPES = {"Real", "Float64"}
_FLOAT_TYPES = FLOAT_TYPES
_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def unit(v) -> str:
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return ""


def group(variables: list) -> list[tuple[str, list]]:
    """Ordered (port name, [variables]) with ``q[1..n]`` gathered into ``q``."""
    groups: dict[str, list] = {}
    order: list[str] = []
    for v in variables:
        m = _INDEXED.match(v.name)
        key = m.group(1) if m else v.name
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append(v)
    out = []
    for key in order:
        vs = groups[key]
        m = [_INDEXED.match(v.name) for v in vs]
        if all(m) and sorted(int(x.group(2)) for x in m) == list(range(1, len(vs) + 1)):
            vs = sorted(vs, key=lambda v: int(_INDEXED.match(v.name).group(2)))
            out.append((key, vs))
        else:  # not a clean 1..n array: one port per variable, full names
            out.extend((v.name, [v]) for v in vs)
    return out


def _did_you_mean(name: str, candidates) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=3)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def select(groups: list[tuple[str, list]], wanted, what: str) -> list[tuple[str, list]]:
    if wanted is None:
        return groups
    if isinstance(wanted, str) or not all(isinstance(w, str) for w in wanted):
        raise BlockError(f"'{what}' must be a list of port names", what)
    by_name = dict(groups)
    out = []
    for w in wanted:
        if w not in by_name:
            raise BlockError(f"the FMU has no {what[:-1]} '{w}'{_did_you_mean(w, by_name)}; "
                             f"available: {', '.join(by_name) or 'none'}", what)
        out.append((w, by_name[w]))
    if len({w for w in wanted}) != len(wanted):
        raise BlockError(f"'{what}' lists a port twice", what)
    return out


def plan_parameters(md, parameters: dict, where: str | None, block_params=()
                    ) -> list[tuple[str, list[int], list, str]]:
    """[(type, value references, values, param)] for ``parameters``; errors name ``where``
    (or the parameter itself when it was given directly). ``block_params`` are the block's
    own parameter names, offered as "did you mean" for a parameter given directly."""
    settable = [v for v in md.modelVariables
                if v.causality in ("parameter", "structuralParameter")]
    by_name = {v.name: v for v in settable}
    groups = dict(group(settable))
    others = {v.name: v for v in md.modelVariables}
    plan = []
    for key, value in parameters.items():
        if not isinstance(key, str):
            raise BlockError(f"parameter name {key!r} must be a string", where or key)
        if key in by_name and not isinstance(value, (list, tuple, np.ndarray)):
            vs, vals = [by_name[key]], [value]
        elif key in groups:
            vs = groups[key]
            vals = list(np.asarray(value).reshape(-1)) if not (
                len(vs) == 1 and np.ndim(value) == 0) else [value]
            if len(vals) != len(vs):
                raise BlockError(f"parameter '{key}' has {len(vs)} elements, got "
                                 f"{len(vals)} values", where or key)
        elif key in others:
            raise BlockError(f"'{key}' is not a parameter of the FMU (causality "
                             f"{others[key].causality})", where or key)
        else:
            names = list(groups) + list(by_name)
            if where is None:  # given directly: it may be a mistyped block parameter
                names += list(block_params)
            raise BlockError(f"the FMU has no parameter '{key}'"
                             f"{_did_you_mean(key, names)}; FMU parameters: "
                             f"{', '.join(groups) or 'none'}", where or key)
        types = {v.type for v in vs}
        if len(types) != 1:
            raise BlockError(f"parameter '{key}' mixes types {sorted(types)}", where or key)
        vtype = types.pop()
        conv = []
        for v, x in zip(vs, vals):
            if vtype in _FLOAT_TYPES or vtype == "Float32":
                # a bool is accepted as 1.0 / 0.0: FMUs built from variables.json are
                # Float64-only and encode a Python block's bool parameter as a 0/1 code
                ok = isinstance(x, (int, float, np.floating, np.integer, np.bool_))
                conv.append(float(x) if ok else None)
            elif vtype in ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                           "Int64", "UInt64", "Enumeration"):
                ok = isinstance(x, (int, np.integer)) and not isinstance(x, bool)
                conv.append(int(x) if ok else None)
            elif vtype == "Boolean":
                ok = isinstance(x, (bool, np.bool_))
                conv.append(bool(x) if ok else None)
            elif vtype == "String":
                ok = isinstance(x, str)
                conv.append(x if ok else None)
            else:
                raise BlockError(f"parameter '{key}' has unsupported type {vtype}",
                                 where or key)
            if not ok:
                raise BlockError(f"parameter '{key}' ({vtype}) cannot be set to {x!r}",
                                 where or key)
        plan.append((vtype, [v.valueReference for v in vs], conv, where or key))
    return plan
