"""Ports and parameters of an FMU block: which variables become ports, gathered how, and how
parameter and start values from YAML are checked and converted to the variables' types.

Ports: every ``causality="input"`` / ``"output"`` variable of a numeric type becomes a port:
Real / Float64 (the fast path), Float32, Integer / Int8 ... UInt64, Boolean and Enumeration.
Wires carry float64: Float32 and integers up to 2**53 in magnitude are carried exactly,
booleans as 0.0 / 1.0, enumerations as their item values. A scalar variable gives a port of
width 1, except that scalar variables named ``q[1]``, ``q[2]``, ... ``q[n]`` (flat names,
indices 1..n, one type) are gathered into one port ``q`` of width n; an FMI 3.0 array
variable gives one port of width prod(dimensions) (row-major), its dimensions read from
``<Dimension start=...>`` or from the structural parameter it names (as set in YAML).
String, Binary and Clock variables cannot travel on a wire: :func:`offer` says why.
FMI 3.0 aliases (``<Alias>``) are not ports of their own; ``inputs`` / ``outputs`` may name
them (the port then reads or writes the aliased variable).

Parameters and start values (:func:`plan_parameters`): a variable may be set before
initialisation where FMI allows it -- variability not ``constant`` and ``initial`` ``exact``
or ``approx`` (FMI 2.0 section 3.2.3 / 4.2.4, FMI 3.0 state Instantiated); FMI 3.0 structural
parameters are set in Configuration Mode, and an input's start value (``u: 0.7``, as
fmpy's ``start_values`` sets it) in Initialization Mode, where FMI 2.0 and 3.0 allow setting
inputs: an input no wire drives keeps it for the whole run, a wire overrides it. Anything
else is refused with that rule.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from legcosim.blocks.base import BlockError

__all__ = ["feedthrough_inputs", "FLOAT_TYPES", "INT_RANGES", "Group", "unit", "offer", "port_groups", "select",
           "structural_values", "plan_parameters", "did_you_mean"]

FLOAT_TYPES = frozenset({"Real", "Float64"})
INT_RANGES = {
    "Integer": (-2**31, 2**31 - 1), "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
    "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1),
    "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
}
WIRE_TYPES = FLOAT_TYPES | {"Float32", "Boolean", "Enumeration"} | set(INT_RANGES)
EXACT_ON_WIRE = 2**53  # integers of larger magnitude are not all representable in float64

_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")
_NOT_ON_WIRE = {
    "String": "a String variable (wires carry numbers; String parameters can be set)",
    "Binary": "a Binary variable (wires carry numbers; Binary parameters can be set)",
    "Clock": "a Clock variable: clocks need event mode / scheduled execution, which the "
             "fmu block does not run",
}
RULE = {2: 'FMI 2.0 (section 3.2.3, state "instantiated") allows fmi2SetXXX before '
           'initialisation only for variables with variability != "constant" and '
           'initial = "exact" or "approx"',
        3: 'FMI 3.0 (state Instantiated) allows fmi3SetXXX before initialisation only for '
           'variables with variability != "constant" and initial = "exact" or "approx" '
           '(structural parameters in Configuration Mode)'}


@dataclass
class Group:
    """One port: ``name``, the model variables it is made of, their FMI type and the number
    of values (``width``); ``sizes[i]`` values belong to ``variables[i]``."""

    name: str
    variables: list
    type: str
    sizes: list = field(default_factory=list)

    @property
    def width(self) -> int:
        return sum(self.sizes)

    @property
    def is_float(self) -> bool:
        return self.type in FLOAT_TYPES

    @property
    def first(self):
        return self.variables[0]


def unit(v) -> str:
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return ""


def did_you_mean(name: str, candidates) -> str:
    """Up to three close FMU variable names (``legcosim.blocks.base.did_you_mean``)."""
    from legcosim.blocks.base import did_you_mean as _one

    return _one(name, candidates, n=3)


# ---- sizes of FMI 3.0 arrays --------------------------------------------------------------

def structural_values(md, parameters: dict) -> dict:
    """value reference -> the integer value of every structural parameter (YAML value, else
    its start value) that some ``<Dimension valueReference>`` names."""
    by_vr = {v.valueReference: v for v in md.modelVariables if v.alias is None}
    out: dict[int, int] = {}
    for v in md.modelVariables:
        for d in v.dimensions:
            if d.start is None and d.valueReference in by_vr:
                sp = by_vr[d.valueReference]
                x = parameters.get(sp.name, sp.start)
                if isinstance(x, str):  # a start value from the XML
                    try:
                        x = int(x)
                    except ValueError:
                        pass
                if isinstance(x, (bool, np.bool_)) or not isinstance(
                        x, (int, float, np.integer, np.floating)) or not math.isfinite(x) \
                        or x != int(x) or x < 0:
                    raise BlockError(f"structural parameter '{sp.name}' must be an integer "
                                     f">= 0, got {x!r}", sp.name)
                n = int(x)
                out[d.valueReference] = n
    return out


def size(v, structural: dict) -> int:
    """The number of values of variable ``v`` (1 for a scalar)."""
    n = 1
    for d in v.dimensions:
        k = d.start if d.start is not None else structural.get(d.valueReference)
        if k is None:
            raise BlockError(f"variable '{v.name}': its dimension refers to value reference "
                             f"{d.valueReference}, which is not a structural parameter", "path")
        if int(k) < 0:
            raise BlockError(f"variable '{v.name}': negative dimension {k}", "path")
        n *= int(k)
    return n


# ---- what each variable becomes -----------------------------------------------------------

def settable_reason(v, fmi_version: int) -> str | None:
    """None if FMI allows setting ``v`` before initialisation (from YAML), else why not."""
    if v.causality == "independent":
        return "it is the independent variable (time)"
    if v.causality == "input":  # its start value, set in Initialization Mode
        return None
    if v.variability == "constant":
        return f'it has variability="constant"; {RULE[fmi_version]}'
    if v.causality == "structuralParameter" or v.initial in ("exact", "approx"):
        return None
    return f'it has initial="{v.initial}"; {RULE[fmi_version]}'


def offer(v, fmi_version: int) -> tuple[str, str]:
    """``(role, note)``: what the fmu block makes of variable ``v`` -- ``"input"`` /
    ``"output"`` (a port), ``"parameter"`` (settable from YAML), ``"alias"`` or ``"-"`` (not
    offered; ``note`` says why)."""
    if v.alias is not None:
        return "alias", f"alias of '{v.alias.name}'"
    if v.causality in ("input", "output"):
        if v.type in WIRE_TYPES:
            note = "" if v.type in FLOAT_TYPES else _wire_note(v.type)
            role = v.causality
            if v.causality == "output" and settable_reason(v, fmi_version) is None:
                note = (note + "; " if note else "") + "its start value is settable"
            return role, note
        return "-", f"{v.causality} not offered: {_NOT_ON_WIRE.get(v.type, v.type)}"
    why = settable_reason(v, fmi_version)
    if why is None:
        if v.type == "Clock":
            return "-", _NOT_ON_WIRE["Clock"]
        if v.causality == "structuralParameter":
            return "parameter", "set in Configuration Mode"
        items = _items(v) if v.type == "Enumeration" else ()
        return "parameter", ("items " + ", ".join(f"{it.name} ({it.value})" for it in items)
                             if items else "")
    return "-", f"not settable: {why}"


def _wire_note(t: str) -> str:
    if t == "Boolean":
        return "on the wire as 0/1"
    if t == "Enumeration":
        return "on the wire as the item value"
    if t in ("Int64", "UInt64"):
        return "exact on the wire up to 2^53"
    return "exact on the wire"


def port_groups(md, causality: str, structural: dict) -> tuple[list[Group], dict, dict]:
    """``(groups, aliases, refused)`` for ``causality`` (``"input"``/``"output"``): the ports
    in model order with ``q[1..n]`` gathered, alias name -> Group of the aliased variable,
    and name -> reason for variables of that causality that cannot be ports."""
    vs, refused = [], {}
    for v in md.modelVariables:
        if v.causality != causality or v.alias is not None:
            continue
        if v.type in WIRE_TYPES:
            vs.append(v)
        else:
            refused[v.name] = _NOT_ON_WIRE.get(v.type, f"a {v.type} variable")
    groups = _gather(vs, structural)
    by_vr = {}
    for g in groups:
        if len(g.variables) == 1:
            by_vr[g.first.valueReference] = g
    aliases = {}
    for v in md.modelVariables:
        if v.alias is not None and v.alias.causality == causality:
            base = by_vr.get(v.alias.valueReference)
            if base is not None:
                aliases[v.name] = Group(v.name, base.variables, base.type, list(base.sizes))
            elif v.alias.name in refused:
                refused[v.name] = refused[v.alias.name]
    return groups, aliases, refused


def _gather(variables: list, structural: dict) -> list[Group]:
    """Groups in model order: ``q[1..n]`` scalars of one type gathered into ``q``."""
    keyed: dict[str, list] = {}
    order: list[str] = []
    for v in variables:
        m = _INDEXED.match(v.name) if not v.dimensions else None
        key = m.group(1) if m else v.name
        if key not in keyed:
            keyed[key] = []
            order.append(key)
        keyed[key].append(v)
    out = []
    for key in order:
        vs = keyed[key]
        m = [_INDEXED.match(v.name) for v in vs]
        if all(m) and len({v.type for v in vs}) == 1 and not any(v.dimensions for v in vs) \
                and sorted(int(x.group(2)) for x in m) == list(range(1, len(vs) + 1)):
            vs = sorted(vs, key=lambda v: int(_INDEXED.match(v.name).group(2)))
            out.append(Group(key, vs, vs[0].type, [1] * len(vs)))
        else:  # not a clean 1..n array: one port per variable, full names
            out.extend(Group(v.name, [v], v.type, [size(v, structural)]) for v in vs)
    return out


def select(groups: list[Group], wanted, what: str, aliases: dict | None = None,
           refused: dict | None = None) -> list[Group]:
    if wanted is None:
        return groups
    if isinstance(wanted, str) or not all(isinstance(w, str) for w in wanted):
        raise BlockError(f"'{what}' must be a list of port names", what)
    by_name = {g.name: g for g in groups}
    by_name.update(aliases or {})
    out = []
    for w in wanted:
        if w not in by_name:
            if refused and w in refused:
                raise BlockError(f"the FMU's {what[:-1]} '{w}' cannot be a port: it is "
                                 f"{refused[w]}", what)
            raise BlockError(f"the FMU has no {what[:-1]} '{w}'{did_you_mean(w, by_name)}; "
                             f"available: {', '.join(g.name for g in groups) or 'none'}", what)
        out.append(by_name[w])
    if len(set(wanted)) != len(wanted):
        raise BlockError(f"'{what}' lists a port twice", what)
    return out


# ---- direct feedthrough -------------------------------------------------------------------

def feedthrough_inputs(md, in_groups: list[Group], out_groups: list[Group],
                       assumed: bool = True) -> tuple[list[int], list[int], list[int]]:
    """``(direct, initial, assumed)``: the indices of the input groups that the selected
    outputs read at the same instant, those that their initial values read, and those of
    the direct ones that only outputs without declared dependencies read (``assumed=False``
    leaves these out of ``direct``).

    Direct: the ``ModelStructure/Outputs`` entry of an output lists the input in its
    ``dependencies``; an entry without the attribute (or an output with no entry) depends on
    every input (FMI 2.0 section 3.2.3 / FMI 3.0 section 2.4.8); states and other knowns
    listed there are no inputs. Initial: the ``InitialUnknowns`` entry *of an output* lists
    the input (entries of derivatives and states are not outputs; an entry without
    ``dependencies`` is not read as reading the inputs at t = 0, where the drivers of the
    other blocks may not have run: what the block sees of the output at t = 0 is then the
    FMU's value after initialization with the inputs' start values, as fmpy's simulate
    does)."""
    out_vrs = {x.valueReference for g in out_groups for x in g.variables}
    all_inputs = {v.valueReference for v in md.modelVariables if v.causality == "input"}
    direct: set = set()
    undeclared = False
    listed = set()
    for unk in md.outputs:
        vr = unk.variable.valueReference
        listed.add(vr)
        if vr not in out_vrs:
            continue
        if unk.dependencies is None:
            undeclared = True
        else:
            direct |= {d.valueReference for d in unk.dependencies if d.causality == "input"}
    if out_vrs - listed:  # an output ModelStructure does not list: it may read any input
        undeclared = True
    only_assumed = (all_inputs - direct) if undeclared else set()
    if assumed:
        direct |= only_assumed
    init: set = set()
    for unk in md.initialUnknowns:
        v = unk.variable
        if v.causality == "output" and v.valueReference in out_vrs:
            init |= {d.valueReference for d in unk.dependencies or ()
                     if d.causality == "input"}

    def which(vrs):
        return [i for i, g in enumerate(in_groups)
                if any(x.valueReference in vrs for x in g.variables)]

    return which(direct), which(init), which(only_assumed)


# ---- parameter values ---------------------------------------------------------------------

def _items(v) -> list:
    dt = v.declaredType
    return list(getattr(dt, "items", None) or ())


def _via_unit_definitions(md, value: float, given: str, declared: str) -> float | None:
    """``value`` in ``given`` expressed in the FMU's unit ``declared`` through the FMU's own
    ``UnitDefinitions`` (FMI: value in SI base units = factor * value + offset), for a unit
    name pint does not know; None if the FMU does not define it. ValueError for another
    dimension."""
    from legcosim.runner.core import units
    from .make.units import _BASE

    bu = next((u.baseUnit for u in getattr(md, "unitDefinitions", None) or ()
               if u.name == declared), None)
    if bu is None:
        return None
    q = units.registry().Quantity(value, units.unit_of(given)).to_root_units()
    si, have = float(q.magnitude), {}
    for name, e in dict(q._units).items():
        if name not in _BASE:
            raise ValueError(f"{given} has no SI base unit for {name}")
        if name == "gram":
            si /= 1000.0 ** e
        have[_BASE[name]] = int(e)
    want = {k: int(getattr(bu, k) or 0) for k in ("kg", "m", "s", "A", "K", "mol", "cd",
                                                   "rad")}
    if {k: e for k, e in have.items() if e} != {k: e for k, e in want.items() if e}:
        def show(d):
            return " ".join(f"{k}^{e}" for k, e in d.items() if e) or "1"
        raise ValueError(f"{given} is {show(have)}; {declared} is {show(want)} (the FMU's "
                         "UnitDefinitions)")
    return (si - float(bu.offset or 0.0)) / float(bu.factor if bu.factor is not None else 1.0)


def convert(v, vtype: str, x, key: str, where: str | None, md=None):
    """The YAML value ``x`` for variable ``v`` of FMI type ``vtype``, converted; BlockError
    if it does not fit. A value with a unit converts to the variable's unit with pint (in
    pint's syntax or Modelica's), or, for a unit name pint does not know, through the FMU's
    ``UnitDefinitions`` (of ``md``)."""
    def bad(why=""):
        return BlockError(f"parameter '{key}' ({vtype}) cannot be set to {x!r}{why}",
                          where or key)
    if vtype in FLOAT_TYPES or vtype == "Float32":
        # a bool is accepted as 1.0 / 0.0 (a params group shared by a block and an FMU
        # whose parameter is a Float64 code)
        if isinstance(x, (bool, int, float, np.floating, np.integer, np.bool_)):
            return float(x)
        from legcosim.runner.core import units

        q = units.parse(x) if isinstance(x, str) else None
        if q is not None:  # "50 ms": converted to the unit the FMU declares
            if not unit(v):
                raise bad(": the FMU declares no unit for it; give a plain number")
            try:
                return units.convert(q[0], q[1], unit(v))
            except ValueError as e:
                why = e
            if md is not None and str(why).startswith("unknown unit"):
                try:
                    y = _via_unit_definitions(md, q[0], q[1], unit(v))
                except ValueError as e:
                    raise bad(f": the FMU's unit is {unit(v)} ({e})") from None
                if y is not None:
                    return y
            raise bad(f": the FMU's unit is {unit(v)} ({why})") from None
        raise bad()
    if vtype in INT_RANGES:
        if isinstance(x, (bool, np.bool_)):
            raise bad()
        if isinstance(x, (float, np.floating)) and math.isfinite(x) and x == int(x):
            x = int(x)
        if not isinstance(x, (int, np.integer)):
            raise bad(" (an integer is needed)")
        lo, hi = INT_RANGES[vtype]
        if not lo <= int(x) <= hi:
            raise bad(f" (outside [{lo}, {hi}])")
        return int(x)
    if vtype == "Enumeration":
        items = _items(v)
        by_name = {it.name: int(it.value) for it in items}
        if isinstance(x, str):
            if x in by_name:
                return by_name[x]
            raise bad(f"; items: {', '.join(by_name)}{did_you_mean(x, by_name)}")
        if isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)):
            if not items or int(x) in by_name.values():
                return int(x)
        raise bad(f"; items: {', '.join(f'{n} ({k})' for n, k in by_name.items())}")
    if vtype == "Boolean":
        if isinstance(x, (bool, np.bool_)):
            return bool(x)
        if isinstance(x, (int, np.integer)) and x in (0, 1):
            return bool(x)
        raise bad(" (true/false or 0/1)")
    if vtype == "String":
        if isinstance(x, str):
            return x
        raise bad(" (a string is needed)")
    if vtype == "Binary":
        if isinstance(x, (bytes, bytearray)):
            return bytes(x)
        if isinstance(x, str):
            try:
                return bytes.fromhex(x)
            except ValueError:
                pass
        raise bad(" (bytes: YAML !!binary, or a string of hex digits)")
    raise BlockError(f"parameter '{key}' has unsupported type {vtype}", where or key)


def plan_parameters(md, parameters: dict, where: str | None, block_params=(),
                    fmi_version: int = 2, structural: dict | None = None
                    ) -> list[tuple[str, str, list[int], list, str]]:
    """[(phase, type, value references, values, param)] for ``parameters``; ``phase`` is
    ``"configuration"`` (FMI 3.0 structural parameters) or ``"instantiated"``. Errors name
    ``where`` (or the parameter itself when it was given directly). ``block_params`` are the
    block's own parameter names, offered as "did you mean" for a parameter given directly."""
    structural = structural or {}
    named = {v.name: v for v in md.modelVariables}
    settable = {n: v for n, v in named.items() if settable_reason(v, fmi_version) is None
                and v.type != "Clock"}
    groups = {g.name: g for g in _gather([v for v in settable.values() if v.alias is None],
                                         structural)}
    plan = []
    for key, value in parameters.items():
        if not isinstance(key, str):
            raise BlockError(f"parameter name {key!r} must be a string", where or key)
        is_list = isinstance(value, (list, tuple, np.ndarray))
        if key in settable and (not is_list or settable[key].dimensions):
            v = settable[key]
            base = v.alias if v.alias is not None else v
            g = Group(key, [base], base.type, [size(base, structural)])
        elif key in groups:
            g = groups[key]
        elif key in named:
            v = named[key]
            raise BlockError(f"'{key}' cannot be set: {settable_reason(v, fmi_version)}"
                             if settable_reason(v, fmi_version) else
                             f"'{key}' cannot be set ({v.type})", where or key)
        else:
            names = list(groups) + list(settable)
            if where is None:  # given directly: it may be a mistyped block parameter
                names += list(block_params)
            params = [n for n, g in groups.items()
                      if g.first.causality in ("parameter", "structuralParameter")]
            raise BlockError(f"the FMU has no parameter '{key}'{did_you_mean(key, names)}; "
                             f"FMU parameters: {', '.join(params) or 'none'}", where or key)
        n = g.width
        if n == 1 and np.ndim(value) == 0:
            vals = [value]
        elif g.type in ("String", "Binary") and not is_list:
            vals = [value]
        else:
            vals = list(np.asarray(value, dtype=object).reshape(-1)) if is_list else [value]
            if len(vals) != n:
                what = f"{n} values" if n != 1 else "one value"
                raise BlockError(f"parameter '{key}' takes {what} "
                                 f"({' x '.join(str(d) for d in _shape(g, structural))}), got "
                                 f"{len(vals)}", where or key)
        conv = [convert(g.first, g.type, x, key, where, md) for x in vals]
        phase = "configuration" if (fmi_version == 3 and g.first.causality
                                    == "structuralParameter") else "instantiated"
        if g.first.causality == "input":  # FMI 2.0 / 3.0: inputs in Initialization Mode
            phase = "initialization"
        plan.append((phase, g.type, [v.valueReference for v in g.variables], conv,
                     where or key))
    return plan


def _shape(g: Group, structural: dict) -> list[int]:
    v = g.first
    if len(g.variables) > 1 or not v.dimensions:
        return [g.width]
    return [d.start if d.start is not None else structural.get(d.valueReference, "?")
            for d in v.dimensions]
