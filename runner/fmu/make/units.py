"""FMI unit definitions from the unit strings of the Python blocks (``N m/A``, ``ohm``):
the SI base-unit exponents of ``<BaseUnit>``, computed with pint."""
from __future__ import annotations

__all__ = ["UnitError", "base_unit", "unit_definitions"]


class UnitError(ValueError):
    """A unit pint does not know, or one outside the FMI base units."""


_BASE = {"gram": "kg", "meter": "m", "second": "s", "ampere": "A", "kelvin": "K",
         "mole": "mol", "candela": "cd", "radian": "rad"}


def base_unit(unit: str) -> dict:
    """The FMI ``<BaseUnit>`` attributes of ``unit`` (SI exponents and ``factor``); an
    UnitError for a unit pint does not know or one outside the FMI base units."""
    from legcosim.runner.core.units import registry, unit_of

    if "|" in unit:  # pint would read "m|rad" as m*rad
        raise UnitError(f"unit {unit!r} lists alternatives")
    ureg = registry()
    try:
        q = ureg.Quantity(1.0, unit_of(unit)).to_root_units()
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


def unit_definitions(units) -> list[str]:
    """The ``<UnitDefinitions>`` lines of a model description for ``units`` (sorted); none
    for no units. An UnitError for a unit :func:`base_unit` refuses."""
    from xml.sax.saxutils import quoteattr

    if not units:
        return []
    lines = ["  <UnitDefinitions>"]
    for u in sorted(units):
        base = "".join(f" {k}={quoteattr(x)}" for k, x in base_unit(u).items())
        lines.append(f"    <Unit name={quoteattr(u)}><BaseUnit{base}/></Unit>")
    return lines + ["  </UnitDefinitions>"]
