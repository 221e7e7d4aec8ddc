"""The variable table of an FMU built from the C sources in ``fmus/`` (:mod:`runner.fmu.make.build`).

One folder per FMU holds ``model.c`` (the equations, see ``fmus/common/model.h``) and the
FMU's variable table: ``fmu.yaml``, from which :mod:`runner.fmu.make.gen` generates the table out of
the ``Param``/``Port`` declarations of the Python block the FMU reimplements (the project's
FMUs), or a hand-written ``variables.json`` (FMUs without a Python twin, e.g. the test FMUs)::

    {
      "modelName": "lag",                      # optional, default: the folder name
      "modelIdentifier": "lag",                # optional, default: the folder name
      "description": "first-order lag",
      "defaultExperiment": {"startTime": 0, "stopTime": 1, "stepSize": 1e-3},
      "variables": [
        {"name": "tau", "causality": "parameter", "start": 0.1, "unit": "s",
         "min": 0, "description": "time constant"},
        {"name": "u", "causality": "input", "start": 0.0},
        {"name": "y", "causality": "output", "description": "lag output"}
      ]
    }

Causalities: ``parameter`` (fixed), ``input``, ``output``, ``local``. Variables are Float64
(FMI 2.0 ``Real``) unless a parameter, input or output says ``"type"`` (inputs and outputs:
``Integer`` or ``Boolean``, always ``discrete``): ``"Integer"`` (FMI 3.0 ``Int32``),
``"Boolean"`` (start ``true``/``false``) or ``"Enumeration"`` with ``"items"`` (a list of
names: item k has the value k, the code the C model reads; or a map of names to codes), and
``start`` may be an item name. The C glue stores every value as a double. Value reference 0 is the independent
variable ``time``; the listed variables get 1, 2, ... in order.

Units: ``unit`` is one unit (``N m/A``, ``ohm``), written as an FMI unit definition with
its SI base-unit exponents (``<BaseUnit kg="1" m="2" s="-2"/>`` for ``N m``, computed with
pint); a unit pint does not know, or a list of alternatives (``m|rad``), is an error: FMI gives
a variable one unit. An output or local without ``start`` is ``initial="calculated"`` (set by
``model_initialize``); with ``start`` it is ``exact``.
``min``/``max`` are written to the model description and enforced by the C glue on every
set. ``initialDependencies`` (calculated outputs only: a list of input and parameter names)
declares what the output's *initial* value depends on (ModelStructure/InitialUnknowns
``dependencies``): an output whose initial value reads an input (a motor starting on its
reference) lists that input, and the ``fmu`` block then treats the input as a feedthrough
input at t = 0. Without the key the InitialUnknown has no ``dependencies`` attribute.
``dependencies`` (outputs only) declares what the output depends on in step mode
(ModelStructure/Outputs): a list of input and local (state) names; without the key it is
``[]`` (``dependencies=""``: no direct feedthrough), and ``null`` omits the attribute, which
FMI reads as "depends on every input" (an FMU of another tool that declares nothing). A
table with ``"feedthrough": true`` has a model.c that also provides
``model_outputs(m)``, called by the glue before every get in step mode, so that outputs
follow the inputs set since the last step. ``derivative`` (locals only) names the state
(a local with a start value) whose time derivative the variable is: it is listed in
ModelStructure/Derivatives (FMI 3.0: ContinuousStateDerivative) and, being calculated, in
the InitialUnknowns, where ``initialDependencies`` (inputs, parameters and states) says
what it reads, like a Modelica tool's export of a continuous model does. The top-level key
``"initialUnknowns": "omit"`` writes no InitialUnknowns at all: a defect (FMI requires
them) that some tools' FMUs have; only the test FMU that reproduces it uses it.
Names ``q[1]``, ``q[2]`` are grouped by the ``fmu`` block into one vector port ``q``; their C
names are ``VR_q_1`` etc.

``"states": ["q[1]", ...]`` (optional: Float64 outputs) makes the FMU offer Model Exchange
as well: those outputs are its continuous states, in that order, and the table gets one
local ``der(<state>)`` variable per state after the listed ones (value references following
theirs; ``C`` names ``VR_der_q_1``...); the model then implements ``model_get_states``,
``model_set_states`` and ``model_derivatives`` (``fmus/common/model.h``).

This module reads and checks the table (:func:`check_table`; :func:`runner.fmu.make.build.load_table` reads a folder's) and derives the
FMU's instantiation token from it; :mod:`runner.fmu.make.build` writes the model description and
the C header from the checked table and builds the FMU. A library: no printing; a bad table
raises :class:`FMUBuildError`.
"""
from __future__ import annotations

import hashlib
import json
import re
import uuid
from pathlib import Path

from .units import UnitError, base_unit

CAUSALITIES = ("parameter", "input", "output", "local")
_KEYS = {"name", "causality", "start", "unit", "description", "min", "max", "variability",
         "initial", "initialDependencies", "type", "items", "dependencies", "derivative"}
_TABLE_KEYS = {"modelName", "modelIdentifier", "description", "defaultExperiment",
               "variables", "feedthrough", "initialUnknowns", "states"}
TYPES = ("Float64", "Integer", "Boolean", "Enumeration")


class FMUBuildError(RuntimeError):
    """The FMU table is invalid or the C compiler failed (``stderr`` holds its output)."""

    def __init__(self, message: str, stderr: str = ""):
        super().__init__(message + (f"\n{stderr}" if stderr else ""))
        self.stderr = stderr



def _num(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FMUBuildError(f"{what} must be a number, got {v!r}")
    return float(v)


def read_table_file(path: Path, parse):
    """``parse(text)`` of the file ``path`` (``variables.json``, ``fmu.yaml``); a missing file
    or one ``parse`` refuses is an FMUBuildError naming the file."""
    try:
        text = path.read_text()
    except (FileNotFoundError, NotADirectoryError):
        raise FMUBuildError(f"{path} not found") from None
    from legcosim.runner.core.errors import DiagramError

    try:
        return parse(text)
    except DiagramError as e:  # the YAML reader's FILE:LINE: message
        raise FMUBuildError(str(e)) from None
    except ValueError as e:  # json.JSONDecodeError
        raise FMUBuildError(f"{path}: invalid {path.suffix[1:].upper()}: {e}") from None


def check_table(raw: dict, path, default_name: str) -> dict:
    """Check the variable table ``raw`` (read from ``path``: for messages) and normalise it
    (see :func:`load_table`); ``default_name`` is the model's name when the table has none."""
    table = _table_head(raw, path, default_name)
    names, cnames = {"time"}, {"time"}
    for i, var in enumerate(raw.get("variables", []), start=1):
        table["variables"].append(_variable(var, i, path, names, cnames))
    _check_references(table, raw, path)
    return table


def _table_head(raw: dict, path, default_name: str) -> dict:
    """The checked top-level keys of ``raw``: the table without its variables (yet)."""
    ident = raw.get("modelIdentifier", default_name)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", ident):
        raise FMUBuildError(f"{path}: modelIdentifier {ident!r} is not a C identifier")
    table = {
        "modelName": raw.get("modelName", default_name),
        "modelIdentifier": ident,
        "description": raw.get("description", ""),
        "defaultExperiment": dict(raw.get("defaultExperiment", {})),
        "variables": [],
        "feedthrough": bool(raw.get("feedthrough", False)),
        "initialUnknowns": raw.get("initialUnknowns", "write"),
    }
    unknown = set(raw) - _TABLE_KEYS
    if unknown:
        raise FMUBuildError(f"{path}: unknown keys {sorted(unknown)}")
    if table["initialUnknowns"] not in ("write", "omit"):
        raise FMUBuildError(f"{path}: initialUnknowns must be \"write\" or \"omit\"")
    for k, v in table["defaultExperiment"].items():
        if k not in ("startTime", "stopTime", "stepSize", "tolerance"):
            raise FMUBuildError(f"{path}: unknown defaultExperiment key {k!r}")
        _num(v, f"{path}: defaultExperiment.{k}")
    return table


def _variable(var: dict, i: int, path, names: set, cnames: set) -> dict:
    """The checked, normalised variable ``i`` (value reference) of the table at ``path``."""
    where = f"{path}: variable {i}"
    name, cname = _variable_names(var, where, names, cnames)
    at = f"{where} ({name})"
    caus, variability, initial = _causality(var, at)
    start = var.get("start")
    if caus in ("parameter", "input") and start is None:
        raise FMUBuildError(f"{at}: a {caus} needs a start value")
    var, vtype, items, start, variability = _value_type(var, at, caus, variability, initial,
                                                        start)
    start, vmin, vmax, unit = _range_and_unit(var, at, vtype, start)
    deps, derivative, out_deps = _dependencies(var, at, caus, initial)
    return {
        "name": name, "cname": cname, "vr": i, "causality": caus,
        "variability": variability, "initial": initial, "start": start,
        "min": vmin, "max": vmax, "unit": unit, "type": vtype, "items": items,
        "description": var.get("description", ""), "initialDependencies": deps,
        "dependencies": list(out_deps) if out_deps is not None else None,
        "derivative": derivative,
    }


def _variable_names(var: dict, where: str, names: set, cnames: set) -> tuple[str, str]:
    """Check the variable's keys and name; its name and C name (added to ``names``, ``cnames``)."""
    unknown = set(var) - _KEYS
    if unknown:
        raise FMUBuildError(f"{where}: unknown keys {sorted(unknown)}")
    name = var.get("name")
    if not isinstance(name, str) or not name or any(c in name for c in "\r\n\t"):
        raise FMUBuildError(f"{where}: missing or illegal name {name!r}")
    if name in names:
        raise FMUBuildError(f"{where}: duplicate (or reserved) name {name!r}")
    names.add(name)
    cname = re.sub(r"\W+", "_", name).strip("_")
    if not cname or cname[0].isdigit() or cname in cnames:
        raise FMUBuildError(f"{where}: name {name!r} gives no unique C name ({cname!r})")
    cnames.add(cname)
    return name, cname


def _causality(var: dict, at: str) -> tuple[str, str, str | None]:
    """The variable's checked causality, variability and initial."""
    caus = var.get("causality")
    if caus not in CAUSALITIES:
        raise FMUBuildError(f"{at}: causality must be one of {CAUSALITIES}")
    if caus == "parameter":
        variability, initial = "fixed", "exact"
        if var.get("variability", "fixed") != "fixed":
            raise FMUBuildError(f"{at}: only fixed parameters are supported")
    else:
        variability = var.get("variability", "continuous")
        if variability not in ("continuous", "discrete"):
            raise FMUBuildError(f"{at}: variability must be continuous or discrete")
        initial = None if caus == "input" else ("exact" if "start" in var else "calculated")
    if "initial" in var and var["initial"] != initial:
        raise FMUBuildError(f"{at}: initial={var['initial']!r} is not supported "
                            f"for this causality/start (it is {initial!r})")
    return caus, variability, initial


def _value_type(var: dict, at: str, caus: str, variability: str, initial, start):
    """Check type and items; (var with their min/max, type, items, start, variability)."""
    vtype, items = var.get("type", "Float64"), None
    if vtype not in TYPES:
        raise FMUBuildError(f"{at}: type must be one of {TYPES}")
    if vtype != "Float64":
        if caus == "local" or (caus != "parameter" and vtype == "Enumeration"):
            raise FMUBuildError(f"{at}: only parameters, inputs and outputs "
                                "may be Integer or Boolean (and only parameters "
                                "Enumeration)")
        if caus in ("input", "output"):  # FMI: an Integer or Boolean is never continuous
            if var.get("variability", "discrete") != "discrete":
                raise FMUBuildError(f"{at}: a {vtype} {caus} is discrete")
            variability = "discrete"
        if vtype in ("Boolean", "Enumeration") and ("min" in var or "max" in var):
            raise FMUBuildError(f"{at}: a {vtype} has no min/max")
    if vtype == "Enumeration":
        items = var.get("items")
        if isinstance(items, list):  # item k has the value k
            items = {x: k for k, x in enumerate(items)} if len(set(items)) == len(items) \
                and all(isinstance(x, str) for x in items) else None
        if not isinstance(items, dict) or not items \
                or not all(isinstance(x, str) and re.fullmatch(r"[A-Za-z_]\w*", x)
                           for x in items) \
                or not all(type(k) is int for k in items.values()) \
                or len(set(items.values())) != len(items):
            raise FMUBuildError(f"{at}: an Enumeration needs 'items', a list "
                                "of distinct names (or a map of names to distinct integer "
                                "values)")
        if isinstance(start, str):
            if start not in items:
                raise FMUBuildError(f"{at}: start {start!r} is not an item")
            start = items[start]
        var = dict(var, min=min(items.values()), max=max(items.values()))
    elif "items" in var:
        raise FMUBuildError(f"{at}: 'items' is only for an Enumeration")
    if vtype == "Boolean":
        if not isinstance(start, bool) and not (start is None and initial == "calculated"):
            raise FMUBuildError(f"{at}: a Boolean start is true or false")
        start = None if start is None else float(start)
        var = dict(var, min=0, max=1)
    return var, vtype, items, start, variability


def _range_and_unit(var: dict, at: str, vtype: str, start):
    """Check the variable's start, min, max and unit; (start, min, max, unit)."""
    if start is not None:
        start = _num(start, f"{at}: start")
        if vtype in ("Integer", "Enumeration") and start != int(start):
            raise FMUBuildError(f"{at}: start must be an integer")
    vmin = _num(var["min"], f"{at}: min") if "min" in var else None
    vmax = _num(var["max"], f"{at}: max") if "max" in var else None
    if start is not None and ((vmin is not None and start < vmin)
                              or (vmax is not None and start > vmax)):
        raise FMUBuildError(f"{at}: start {start} outside [min, max]")
    unit = var.get("unit", "")
    if not isinstance(unit, str):
        raise FMUBuildError(f"{at}: unit must be a string")
    if unit:  # one FMI unit definition with its SI base units, checked by pint
        try:
            base_unit(unit)
        except UnitError as e:
            raise FMUBuildError(f"{at}: {e} (FMI: one unit per variable, "
                                "with SI base units)") from None
    return start, vmin, vmax, unit


def _dependencies(var: dict, at: str, caus: str, initial):
    """Check derivative and dependencies; (initialDependencies, derivative, dependencies)."""
    deps = var.get("initialDependencies")
    derivative = var.get("derivative")
    if derivative is not None and (caus != "local" or not isinstance(derivative, str)):
        raise FMUBuildError(f"{at}: derivative (the name of a state) is only "
                            "allowed on a local")
    out_deps = var.get("dependencies", [])
    if "dependencies" in var:
        if caus != "output":
            raise FMUBuildError(f"{at}: dependencies is only allowed on an "
                                "output")
        if out_deps is not None and (
                not isinstance(out_deps, list) or len(set(out_deps)) != len(out_deps)
                or not all(isinstance(d, str) for d in out_deps)):
            raise FMUBuildError(f"{at}: dependencies must be null or a list "
                                "of distinct variable names")
    if deps is not None:
        if caus not in ("output", "local") or initial != "calculated" or (
                caus == "local" and derivative is None):
            raise FMUBuildError(f"{at}: initialDependencies is only allowed on "
                                "a calculated output or derivative (one without a start "
                                "value)")
        if not isinstance(deps, list) or not all(isinstance(d, str) for d in deps) \
                or len(set(deps)) != len(deps):
            raise FMUBuildError(f"{at}: initialDependencies must be a list of "
                                "distinct variable names")
        deps = list(deps)
    return deps, derivative, out_deps


def _check_references(table: dict, raw: dict, path) -> None:
    """Check outputs, states (sets ``table["states"]``) and the variables' references to others."""
    if not any(v["causality"] == "output" for v in table["variables"]):
        raise FMUBuildError(f"{path}: the FMU has no outputs")
    by_name = {v["name"]: v for v in table["variables"]}
    table["states"] = _states(raw.get("states") or [], by_name, path, table["variables"])
    states = {v["derivative"] for v in table["variables"] if v["derivative"]}
    for v in table["variables"]:
        st = v["derivative"]
        if st is not None and (st not in by_name or st == v["name"] or not (
                (by_name[st]["causality"] == "local" and by_name[st]["start"] is not None)
                or st in table["states"])):
            raise FMUBuildError(f"{path}: variable {v['name']!r}: derivative {st!r} is not "
                                "another local with a start value, nor one of the states")
        for d in v["initialDependencies"] or ():
            if d not in by_name or not (by_name[d]["causality"] in ("input", "parameter")
                                        or d in states):
                raise FMUBuildError(f"{path}: variable {v['name']!r}: initialDependencies "
                                    f"entry {d!r} is not an input, parameter or state of the "
                                    "FMU")
        for d in v["dependencies"] or ():
            if d not in by_name or not (by_name[d]["causality"] == "input" or d in states):
                raise FMUBuildError(f"{path}: variable {v['name']!r}: dependencies entry "
                                    f"{d!r} is not an input or state of the FMU")


def _states(states, by_name: dict, path, variables: list) -> list[str]:
    """Check the continuous states (Float64 outputs, each once) and append their
    ``der(...)`` variables to ``variables``."""
    if not isinstance(states, list) or len(set(map(str, states))) != len(states):
        raise FMUBuildError(f"{path}: states must be a list of distinct output names")
    for name in states:
        v = by_name.get(name)
        if v is None or v["causality"] != "output" or v["type"] != "Float64":
            raise FMUBuildError(f"{path}: state {name!r} is not a Float64 output of the FMU")
    vr = len(variables) + 1
    for k, name in enumerate(states):
        v = by_name[name]
        variables.append({
            "name": f"der({name})", "cname": "der_" + v["cname"], "vr": vr + k,
            "causality": "local", "variability": "continuous", "initial": "calculated",
            "start": None, "min": None, "max": None, "unit": "", "type": "Float64",
            "items": None, "description": f"the derivative of {name}",
            "initialDependencies": None, "dependencies": None, "derivative": name})
    return list(states)


def instantiation_token(table: dict, model_source: str = "") -> str:
    """A deterministic GUID / instantiationToken derived from the table and the model code."""
    # the keys added later are left out at their defaults: the tokens of the FMUs built
    # before them stay what they were
    defaults = {"feedthrough": False, "initialUnknowns": "write"}
    t = {k: x for k, x in table.items() if k not in defaults or x != defaults[k]}
    t["variables"] = [{k: x for k, x in v.items()
                       if not (k == "dependencies" and x == []
                               or k == "derivative" and x is None)}
                      for v in table["variables"]]
    blob = json.dumps(t, sort_keys=True) + "\0" + model_source
    digest = hashlib.sha256(blob.encode()).hexdigest()
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "legcosim:" + digest)) + "}"
