"""Numbers with units in diagrams and ``--set``: ``t_on: 300 ms``, ``r_j: 3 cm``,
``J: 13.4 g cm^2``, ``w: 3000 rpm``.

A string ``"<number> <unit>"`` given to a parameter that declares a unit is converted with
pint to that unit (a declared unit may list alternatives, ``m|rad``: the first one of the
same dimension wins). Anything pint does not know, or a unit of another dimension, is a
``ValueError`` whose text says why. pint's registry is built on first use only (it takes a
noticeable fraction of a second), so commands that meet no unit never pay for it.

Units may also be written in the Modelica / FMI syntax that FMUs declare (Modelica Language
Specification, section 19.1): ``.`` for a product and a signed integer after a symbol for its
power, ``m/s2``, ``m.s-1``, ``N.m``, ``kg.m2``, ``1/s``, ``degC``, ``Ohm``: a unit pint
does not read as written is read in that syntax (:func:`modelica`), so ``g: -981 cm/s2``
sets an FMU parameter declared ``m/s2`` to -9.81.

The angle is a dimension of its own here (pint's default makes the radian dimensionless):
``3000 rpm`` -> ``rad/s`` is 2*pi*50 rad/s, ``10 deg`` -> ``rad`` is pi/18, but ``50 Hz`` -> ``rad/s``
is refused instead of silently becoming 50 rad/s (a frequency in Hz is cycles per second, an
angular frequency is 2*pi times it: write ``314.16 rad/s`` or ``50 rps``).
"""
from __future__ import annotations

import re
from functools import lru_cache

_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s].*?)\s*$")


def parse(text: str):
    """``(value, unit)`` if ``text`` is a number followed by a unit, else ``None``."""
    m = _NUM.match(text)
    if not m:
        return None
    return float(m.group(1)), m.group(2)


@lru_cache(maxsize=1)
def registry():
    import pint

    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True, on_redefinition="ignore")
    ureg.define("radian = [angle] = rad")
    ureg._build_cache()  # re-derive degree, revolution, rpm, ... from the redefined radian
    return ureg


_M_OPERAND = re.compile(r"^([A-Za-z_%][A-Za-z_]*)([+-]?\d+)?$")
_M_SYMBOL = {"Ohm": "ohm"}  # Modelica symbols that pint spells otherwise


def modelica(text: str) -> str | None:
    """The Modelica unit expression ``text`` (``kg.m2/s2``, ``m.s-1``, ``1/s``) in pint's
    syntax (``(kg*m**2)/(s**2)``), or None if it is not one."""
    t = text.strip()
    if not re.fullmatch(r"[A-Za-z0-9_.+\-/()%]+", t):
        return None
    parts = t.split("/")
    if len(parts) > 2:
        return None

    def factors(x: str) -> str | None:
        if x.startswith("(") and x.endswith(")"):
            x = x[1:-1]
        if x == "1":
            return "1"
        out = []
        for op in x.split("."):
            m = _M_OPERAND.match(op)
            if not m:
                return None
            sym, exp = m.groups()
            for a, b in _M_SYMBOL.items():  # with a prefix too: kOhm
                if sym.endswith(a):
                    sym = sym[:-len(a)] + b
            out.append(sym if exp is None else f"{sym}**{int(exp)}")
        return "*".join(out)

    num = factors(parts[0])
    den = factors(parts[1]) if len(parts) == 2 else None
    if num is None or (len(parts) == 2 and den is None):
        return None
    return num if den is None else f"({num})/({den})"


def unit_of(text: str):
    """The pint unit of ``text`` (pint's syntax or Modelica's); ValueError if unknown."""
    return _unit(text)


@lru_cache(maxsize=256)
def _unit(text: str):
    ureg = registry()
    t = text.strip().replace("µ", "u").replace("μ", "u")
    try:
        return ureg.parse_units(t)
    except Exception:  # noqa: BLE001 - pint raises several kinds for a bad unit
        pass
    # "N m/rad" style (space as product) with a power pint's unit parser misreads, and
    # the Modelica syntax ("m.s-1", "cm/s2")
    for x in (t, modelica(t)):
        if x is None:
            continue
        try:
            return ureg.parse_expression(x).units
        except Exception:  # noqa: BLE001
            pass
    raise ValueError(f"unknown unit '{text}'")


def convert(value: float, unit: str, declared: str) -> float:
    """``value`` in ``unit`` expressed in ``declared`` (which may list alternatives a|b)."""
    src = _unit(unit)
    q = registry().Quantity(value, src)
    dims = []
    for d in declared.split("|"):
        if not d.strip():
            continue
        dst = _unit(d)
        try:
            return float(q.to(dst).magnitude)
        except Exception:  # noqa: BLE001 - pint.DimensionalityError and friends
            dims.append(f"{d.strip()} is {_dim(dst)}")
    raise ValueError(f"{unit} is {_dim(src)}; {' and '.join(dims)}")


def _dim(u) -> str:
    d = str(registry().get_dimensionality(u))
    return "dimensionless" if d == "dimensionless" else d


def declared_errors(cls) -> list[tuple[str, int | None, str]]:
    """``(file, line, message)`` for each port or parameter unit of the Block class ``cls``
    that pint does not know (each alternative of ``a|b`` is checked): the line is that of
    the declaration in the class's source, else the class statement's."""
    import inspect

    try:
        file = inspect.getsourcefile(cls) or "?"
        src, first = inspect.getsourcelines(cls)
    except (OSError, TypeError):
        file, src, first = "?", [], None
    out = []
    decls = [("input port", p) for p in getattr(cls, "in_ports", ())] + \
        [("output port", p) for p in getattr(cls, "out_ports", ())] + \
        [("parameter", p) for p in getattr(cls, "params", ())]
    for what, d in decls:
        unit = getattr(d, "unit", "") or ""
        for alt in unit.split("|") if unit else ():
            try:
                _unit(alt)
            except ValueError:
                line = first
                for i, text in enumerate(src):  # the line that declares it
                    if (f'"{d.name}"' in text or f"'{d.name}'" in text) and unit in text:
                        line = first + i
                        break
                out.append((file, line, f"block type '{cls.type_name}': {what} '{d.name}' has "
                            f"the unit '{unit}', which pint does not know ('{alt.strip()}')"))
    return out
