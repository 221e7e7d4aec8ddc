"""Numbers with units in diagrams: ``t_on: 300 ms``, ``L: 0.08 mH``, ``knee: 10 deg``.

A string ``"<number> <unit>"`` given to a parameter that declares a unit is converted to that
unit when the unit is the declared one, the declared one with an SI prefix (n u µ m k M), or
``deg`` for ``rad``. Anything else is an error naming both units.
"""
from __future__ import annotations

import math
import re

_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s].*?)\s*$")
PREFIX = {"n": 1e-9, "u": 1e-6, "µ": 1e-6, "m": 1e-3, "k": 1e3, "M": 1e6}


def parse(text: str):
    """``(value, unit)`` if ``text`` is a number followed by a unit, else ``None``."""
    m = _NUM.match(text)
    if not m:
        return None
    return float(m.group(1)), m.group(2)


def convert(value: float, unit: str, declared: str) -> float:
    """``value`` in ``unit`` expressed in ``declared`` (which may list alternatives a|b)."""
    u = unit.replace(" ", "")
    for d in declared.split("|"):
        dd = d.replace(" ", "")
        if not dd:
            continue
        if u == dd:
            return value
        if len(u) > len(dd) and u.endswith(dd) and u[:-len(dd)] in PREFIX and \
                not dd.startswith(("m/", "m^")):
            return value * PREFIX[u[:-len(dd)]]
        if dd == "rad" and u == "deg":
            return value * math.pi / 180.0
        if dd == "rad/s" and u == "deg/s":
            return value * math.pi / 180.0
    raise ValueError(unit)
