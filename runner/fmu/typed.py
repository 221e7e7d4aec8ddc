"""Ports of the non-Float64 types: values converted between float64 wires and the FMI types.

Float32 and integers are carried exactly (an integer output beyond 2**53 in magnitude, which
float64 cannot hold exactly, is an error rather than a silently rounded value); booleans are
0.0 / 1.0 on the wire and only 0 or 1 is accepted as a boolean input; an enumeration input
must be one of its type's item values. These ports go through fmpy's typed set/get methods
(one call per port and step): slower than the Float64 fast path, which they leave untouched.
"""
from __future__ import annotations

import math

import numpy as np

from .ports import EXACT_ON_WIRE, INT_RANGES, Group

__all__ = ["setter_name", "getter_name", "to_fmi", "from_fmi"]


def setter_name(vtype: str, fmi_version: int) -> str:
    if fmi_version == 2:
        return {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
                "Boolean": "setBoolean", "String": "setString"}[vtype]
    return "setInt64" if vtype == "Enumeration" else "set" + vtype


def getter_name(vtype: str, fmi_version: int) -> str:
    return "g" + setter_name(vtype, fmi_version)[1:]


def to_fmi(g: Group, x) -> list:
    """The wire value ``x`` (a float or a 1-D array) as a list of values for ``g``'s type;
    ValueError (a message) if a value does not fit."""
    xs = [x] if np.ndim(x) == 0 else list(np.asarray(x).reshape(-1))
    t = g.type
    if t == "Float32":
        return [float(v) for v in xs]
    out = []
    for v in xs:
        v = float(v)
        if t == "Boolean":
            if v not in (0.0, 1.0):
                raise ValueError(f"{v!r} is not a boolean (0 or 1)")
            out.append(v == 1.0)
            continue
        if not math.isfinite(v) or v != int(v):
            raise ValueError(f"{v!r} is not an integer")
        n = int(v)
        if t == "Enumeration":
            items = getattr(g.first.declaredType, "items", None) or ()
            values = {int(it.value) for it in items}
            if values and n not in values:
                names = ", ".join(f"{it.name} ({it.value})" for it in items)
                raise ValueError(f"{n} is not an item of the enumeration ({names})")
        else:
            lo, hi = INT_RANGES[t]
            if not lo <= n <= hi:
                raise ValueError(f"{n} is outside the {t} range [{lo}, {hi}]")
        out.append(n)
    return out


def from_fmi(g: Group, values) -> float | np.ndarray:
    """The FMU's values of ``g`` as the wire value (a float, or an array for width > 1);
    ValueError if an integer cannot be carried exactly."""
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or g.type == "Boolean":
            out.append(1.0 if v else 0.0)
            continue
        if g.type != "Float32" and abs(int(v)) > EXACT_ON_WIRE:
            raise ValueError(f"{g.name} = {int(v)} cannot be carried exactly on a float64 "
                             f"wire (|value| > 2^53)")
        out.append(float(v))
    return out[0] if g.width == 1 else np.array(out)
