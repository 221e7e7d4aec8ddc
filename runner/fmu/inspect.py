"""What the ``fmu`` block makes of an FMU, variable by variable (``legcosim inspect FMU``).

What ``fmpy info`` shows (the interfaces, platforms, generation tool and date, numbers of
continuous states and event indicators, the default experiment); the FMU's variables with
type, causality, variability, initial, start, unit and description, and for each the port
or parameter it becomes in the ``fmu`` block, or why it does not. A library function: it
returns data and never prints.
"""
from __future__ import annotations

from pathlib import Path

from legcosim.blocks.base import BlockError

from .archive import archive_names
from .description import load, md_error, model_description, validation
from .ports import offer, port_groups, structural_values

__all__ = ["inspect_fmu"]


def _major(md) -> int:
    return 2 if md.fmiVersion.startswith("2.") else 3


def inspect_fmu(path, parameters: dict | None = None) -> dict:
    """``{"path", "fmi_version", "model_name", "description", "guid", "generation_tool",
    "generation_date", "fmi_types", "platforms", "continuous_states", "event_indicators",
    "default_experiment", "refused", "tolerated", "variables"}`` for the FMU file ``path``.
    What ``fmpy info`` shows, as fmpy reads it: ``fmi_types`` "Model Exchange" and/or
    "Co-Simulation", ``platforms`` those with a binary ("c-code": with sources),
    ``default_experiment`` ``{"start", "stop", "tolerance", "step"}`` (each the attribute's
    text or None; None without the element). The block's view: ``refused`` is the one-line
    reason the block refuses the FMU (None if it runs it); ``tolerated`` the defects fmpy's
    validation finds that the block runs with a warning (as fmpy's simulation does;
    ``strict: true`` refuses them); ``variables`` is a list of dicts with ``name, type,
    causality, variability, initial, start, unit, description, becomes``. ``parameters`` (as
    in YAML) size arrays whose dimensions are structural parameters. Raises BlockError for a
    file that is not a readable FMU."""
    path = Path(path)
    if not path.is_file():
        raise BlockError(f"FMU file '{path}' not found", "path")
    archive_names(path)
    try:
        md = model_description(path)
    except Exception as e:  # noqa: BLE001 - any reader failure is a bad file
        raise md_error(path, e) from None
    import warnings

    from .errors import FMUWarning

    refused = None
    try:
        with warnings.catch_warnings():  # the defects are listed in "tolerated"
            warnings.simplefilter("ignore", FMUWarning)
            load(path, validate=True)
    except BlockError as e:
        refused = str(e)
    tolerated = []
    if refused is None:
        try:
            tolerated = list(validation(path))
        except Exception:  # noqa: BLE001 - load validated it already
            pass
    version = _major(md)
    try:
        structural = structural_values(md, parameters or {})
    except BlockError as e:
        structural, refused = {}, refused or str(e)
    ports: dict[str, str] = {}
    for causality in ("input", "output"):
        try:
            groups, aliases, _refused = port_groups(md, causality, structural)
        except BlockError as e:
            refused = refused or str(e)
            continue
        for g in groups:
            for v in g.variables:
                ports[v.name] = f"{causality} port '{g.name}' (width {g.width})"
        for name, g in aliases.items():
            ports[name] = (f"{causality} port '{name}' (width {g.width}) when listed in "
                           f"'{causality}s' (an alias of '{g.first.name}')")
    rows = []
    for v in md.modelVariables:
        role, note = offer(v, version)
        if v.name in ports:
            becomes = ports[v.name]
        elif role == "parameter":
            becomes = "parameter" if v.causality in ("parameter", "structuralParameter") \
                else "start value (settable from YAML)"
        elif role == "alias":
            becomes = note
            note = ""
        else:
            becomes = "-"
        if note and role in ("input", "output", "parameter"):
            becomes += f"; {note}"
        elif role == "-":
            becomes = note
        shape = ""
        if v.dimensions:
            shape = "[" + ", ".join(str(d.start) if d.start is not None else
                                    f"{_name_of(md, d.valueReference)}"
                                    for d in v.dimensions) + "]"
        rows.append(dict(name=v.name, type=v.type + shape, causality=v.causality,
                         variability=v.variability or "", initial=v.initial or "",
                         start="" if v.start is None else str(v.start),
                         unit=v.unit or (getattr(v.declaredType, "unit", None) or ""),
                         description=v.description or "", becomes=becomes))
    from fmpy import supported_platforms

    ex = md.defaultExperiment
    return dict(path=str(path), fmi_version=md.fmiVersion, model_name=md.modelName,
                description=md.description or "", guid=md.guid,
                generation_tool=md.generationTool, generation_date=md.generationDateAndTime,
                fmi_types=[t for t, i in (("Model Exchange", md.modelExchange),
                                          ("Co-Simulation", md.coSimulation)) if i is not None],
                platforms=list(supported_platforms(str(path))),
                continuous_states=md.numberOfContinuousStates,
                event_indicators=md.numberOfEventIndicators,
                default_experiment=None if ex is None else dict(
                    start=ex.startTime, stop=ex.stopTime, tolerance=ex.tolerance,
                    step=ex.stepSize),
                refused=refused, tolerated=tolerated, variables=rows)


def _name_of(md, vr) -> str:
    for v in md.modelVariables:
        if v.valueReference == vr and v.alias is None:
            return v.name
    return str(vr)
