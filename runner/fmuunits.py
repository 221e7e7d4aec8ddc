"""FMI unit definitions from the unit strings of the Python blocks (``N m/A``, ``ohm``):
the SI base-unit exponents of ``<BaseUnit>``, computed with pint."""
from __future__ import annotations

__all__ = ["UnitError", "base_unit"]


class UnitError(ValueError):
    """A unit pint does not know, or one outside the FMI base units."""


_BASE = {"gram": "kg", "meter": "m", "second": "s", "ampere": "A", "kelvin": "K",
         "mole": "mol", "candela": "cd", "radian": "rad"}


def base_unit(unit: str) -> dict:
    """The FMI ``<BaseUnit>`` attributes of ``unit`` (SI exponents and ``factor``); an
    UnitError for a unit pint does not know or one outside the FMI base units."""
    from .units import registry

    ureg = registry()
    try:
        q = ureg.Quantity(1.0, ureg.parse_units(unit)).to_root_units()
    except Exception as e:  # noqa: BLE001 - pint raises several kinds
        raise UnitError(f"unit {unit!r}: {e}") from None
    attrs, factor = {}, float(q.magnitude)
    for name, exp in dict(q._units).items():
        if name not in _BASE or exp != int(exp):
            raise UnitError(f"unit {unit!r}: {name}^{exp} has no FMI base unit")
        if name == "gram":
            factor /= 1000.0 ** exp
        attrs[_BASE[name]] = int(exp)
    order = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"]
    out = {k: str(attrs[k]) for k in order if attrs.get(k)}
    if abs(factor - 1.0) > 1e-12:
        out["factor"] = repr(factor)
    return out
