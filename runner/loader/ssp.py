"""``legcosim run X.ssp``: an SSP 1.0 package (made by legcosim or another tool) as a diagram.

Read with fmpy's SSD reader (validated against the SSP schema fmpy ships). What becomes what:

* each FMU component -> an ``fmu`` block of the same name (the FMU file from the package);
* scalar connections -> diagram connections: the connectors ``q[1]..q[n]`` of a component are
  the ``fmu`` block's vector port ``q``; a vector input fed element by element from one port
  in order becomes a (sliced) connection, otherwise a ``mux`` block (``_mux_<block>_<port>``)
  is inserted; an input no connection drives gets a ``constant`` block with the FMU's start
  value;
* the parameter sets bound to the system or to a component (``.ssv`` files or inline) ->
  the blocks' FMU parameters; an ``ssv:Real`` with a unit other than the variable's is
  converted with pint;
* the default experiment's stop time -> ``t_end``; the step comes from ``--step``, from a
  package written by ``legcosim export-ssp`` (annotation ``org.legcosim.experiment``: such
  packages run at the diagram's step with ``substeps = 1``), or from the Open Simulation
  Platform's annotation (``com.opensimulationplatform``: ``<osp:FixedStepAlgorithm
  baseStepSize="..."/>``).

Refused, in one line naming the element: nested systems, signal dictionaries, connectors of
the system itself, components that are not FMUs, connections with a transformation, units
that do not convert, names that are not block names, a package without a step size.
``--set COMPONENT.PARAM=V`` sets an FMU parameter as in a diagram.
"""
from __future__ import annotations

import atexit
import json
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

from legcosim.runner.core.errors import DiagramError

__all__ = ["load_ssp"]

_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")
_NAME = re.compile(r"^[A-Za-z_][\w-]*$")
_TEMP: list[str] = []


def _cleanup():
    for d in _TEMP:
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def _split(name: str):
    m = _INDEXED.match(name)
    return (m.group(1), int(m.group(2))) if m else (name, None)


def _experiment(path: str) -> tuple[float | None, dict | None, str | None, float | None]:
    """(stopTime, legcosim annotation, a connection with a transformation, the OSP
    annotation's base step size) of the ssd."""
    from lxml import etree

    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"),
                                etree.XMLParser(resolve_entities=False, no_network=True))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    transformed = None
    for con in root.iter("{%s}Connection" % ns["ssd"]):
        if any(isinstance(ch.tag, str) and ch.tag.endswith("Transformation") for ch in con):
            transformed = (f"{con.get('startElement')}.{con.get('startConnector')} -> "
                           f"{con.get('endElement')}.{con.get('endConnector')}")
            break
    de = root.find("ssd:DefaultExperiment", ns)
    if de is None:
        return None, None, transformed, None
    stop = de.get("stopTime")
    info = osp = None
    for a in de.findall("ssd:Annotations/ssc:Annotation", ns):
        if a.get("type") == "org.legcosim.experiment":
            el = a.find("{urn:legcosim:ssp:1}experiment")
            if el is not None and el.get("data"):
                info = json.loads(el.get("data"))
        elif a.get("type") == "com.opensimulationplatform" and osp is None:
            # the Open Simulation Platform's <osp:FixedStepAlgorithm baseStepSize="..."/>
            # (under osp:Algorithm or osp:SimulationInformation)
            for el in a.iter("{%s}FixedStepAlgorithm" % _OSP):
                try:
                    osp = float(el.get("baseStepSize"))
                except (TypeError, ValueError):
                    raise DiagramError(f"the OSP annotation's baseStepSize "
                                       f"{el.get('baseStepSize')!r} is not a number",
                                       path) from None
                break
    return (float(stop) if stop is not None else None), info, transformed, osp


def _convert(value, unit: str | None, var, where: str, shown: str):
    if var.type in ("Real", "Float64"):
        x = float(value)
        vu = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
        if unit and vu and unit != vu:
            try:
                import pint

                ureg = pint.UnitRegistry()
                x = ureg.Quantity(x, unit.replace("^", "**")).to(vu.replace("^", "**")).magnitude
            except Exception:  # noqa: BLE001
                raise DiagramError(f"parameter '{where}' is given in {unit!r}, which does not "
                                   f"convert to the variable's unit {vu!r}", shown) from None
        return x
    if var.type in ("Integer", "Enumeration") or var.type.startswith(("Int", "UInt")):
        return int(value)
    if var.type == "Boolean":
        return value in (True, "true", "1", 1) if not isinstance(value, bool) else value
    return str(value)


def load_ssp(path: str, overrides=(), t_end: float | None = None,
             step: float | None = None):
    """The SSP package ``path`` as a loaded diagram (:class:`runner.loader.diagram.Loaded`):
    the package checked and read (:func:`_open`, :func:`_components`, its step:
    :func:`_step_of`), extracted (:func:`_extract`), its parameters bound
    (:func:`_bind_parameters`), its connections as wires (:func:`_wires`), written as a YAML
    diagram and loaded as one."""
    import hashlib

    import yaml

    from . import assemble

    shown = path
    sysm = _open(path, shown).system
    comps = _components(sysm, shown)
    stop, info, transformed, osp_step = _experiment(path)
    if transformed:
        raise DiagramError(f"connection {transformed} has a linear or mapping "
                           "transformation, which legcosim cannot represent", shown)
    step = _step_of(step, info, osp_step, shown)
    work, blocks, mds = _extract(path, comps, shown)
    _bind_parameters(sysm, comps, blocks, mds, shown)
    if info is not None:  # a legcosim package: run at the diagram's step
        for c in comps:
            if any(v.name == "substeps" for v in mds[c.name].modelVariables):
                blocks[c.name]["substeps"] = 1
    lines = _wires(sysm, comps, blocks, mds, shown)
    log = []
    for c in comps:
        seen = []
        for v in mds[c.name].modelVariables:
            if v.causality == "output":
                port = _split(v.name)[0]
                if port not in seen:
                    seen.append(port)
        log += [f"{c.name}.{p}" for p in seen]
    sim = {"step": step}
    if stop is not None:
        sim["t_end"] = stop
    if info is not None and info.get("log_step"):
        sim["log_step"] = info["log_step"]
    doc = {"description": f"generated from {os.path.basename(path)}", "simulation": sim,
           "blocks": blocks, "connections": lines, "log": log}
    ypath = Path(work) / "system.yaml"
    ypath.write_text(yaml.safe_dump(doc, sort_keys=False))
    try:
        loaded = assemble.load_yaml(str(ypath), overrides=overrides, t_end=t_end, step=step)
    except DiagramError as e:
        if e.file == "<command line>":
            raise
        raise DiagramError(e.message, shown) from None  # the package, not the generated file
    loaded.path = shown
    with open(path, "rb") as f:
        loaded.sha256 = hashlib.sha256(f.read()).hexdigest()
    return loaded


def _open(path: str, shown: str):
    """The package's SystemStructure.ssd, read and validated by fmpy (a zip archive whose
    entries all stay inside the extraction folder)."""
    from fmpy.ssp.ssd import read_ssd

    if not os.path.isfile(path):
        raise DiagramError("no such file", shown)
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (zipfile.BadZipFile, OSError) as e:
        raise DiagramError(f"not an SSP package (not a zip archive: {e})", shown) from None
    if "SystemStructure.ssd" not in names:
        raise DiagramError("not an SSP package: no SystemStructure.ssd", shown)
    for n in names:
        if n.startswith("/") or ".." in n.split("/") or "\\" in n:
            raise DiagramError(f"refused: the zip entry {n!r} would land outside the "
                               "extraction folder", shown)
    try:
        return read_ssd(path, validate=True)
    except Exception as e:  # noqa: BLE001 - schema or XML errors: fmpy's message
        first = " ".join(str(e).split("\n")[:2])
        raise DiagramError(f"SystemStructure.ssd is not valid SSP 1.0: {first}", shown) from None


def _components(sysm, shown: str) -> list:
    """The system's FMU components (a closed, flat system of FMUs with block names)."""
    from fmpy.ssp.ssd import Component, System

    if sysm.connectors:
        raise DiagramError(f"system '{sysm.name}' has connectors of its own "
                           f"({sysm.connectors[0].name}); legcosim runs closed systems only",
                           shown)
    if sysm.signalDictionaries:
        raise DiagramError("signal dictionaries are not supported", shown)
    comps = []
    for el in sysm.elements:
        if isinstance(el, System):
            raise DiagramError(f"nested system '{el.name}' is not supported (flatten it)", shown)
        if not isinstance(el, Component):
            raise DiagramError(f"element '{el.name}' ({type(el).__name__}) is not supported",
                               shown)
        if el.type not in (None, "application/x-fmu-sharedlibrary"):
            raise DiagramError(f"component '{el.name}' of type {el.type!r} is not an FMU", shown)
        if not _NAME.match(el.name or ""):
            raise DiagramError(f"component name {el.name!r} is not a block name (letters, "
                               "digits, _ and -)", shown)
        comps.append(el)
    return comps


def _step_of(step, info, osp_step, shown: str) -> float:
    """The step: ``--step``, legcosim's own annotation, or the OSP annotation's
    ``baseStepSize``."""
    if step is not None:
        return step
    if info is not None:
        return float(info["step"])
    if osp_step is not None:
        if not (osp_step > 0 and osp_step < float("inf")):
            raise DiagramError(f"the OSP annotation's baseStepSize {osp_step!r} is not a "
                               "positive step size", shown)
        return osp_step
    raise DiagramError("the package gives no step size (SSP 1.0 has none; nor does "
                       "an OSP FixedStepAlgorithm annotation): run it with --step S", shown)


def _extract(path: str, comps, shown: str):
    """The package extracted into a temporary folder (removed at exit), each component's
    FMU as ``NAME.fmu`` there: ``(folder, blocks, model descriptions)``."""
    from fmpy import read_model_description

    work = tempfile.mkdtemp(prefix="legcosim_ssp_")
    _TEMP.append(work)
    with zipfile.ZipFile(path) as z:
        z.extractall(work)
    blocks: dict = {}
    mds = {}
    for c in comps:
        src = Path(work) / c.source
        if not src.is_file():
            raise DiagramError(f"component '{c.name}': {c.source} is not in the package", shown)
        local = Path(work) / f"{c.name}.fmu"
        if src != local:
            shutil.copy(src, local)
        mds[c.name] = read_model_description(str(local), validate=False)
        blocks[c.name] = {"type": "fmu", "path": local.name}
    return work, blocks, mds


def _bind_parameters(sysm, comps, blocks: dict, mds: dict, shown: str) -> None:
    """The parameter bindings (system-level ones, names ``component.variable``, and the
    components' own) as the blocks' parameter values, in the variables' units."""
    def bind(element, prefix_default):
        for b in element.parameterBindings:
            if b.parameterMapping and any(m.mappingEntries for m in b.parameterMapping):
                raise DiagramError("parameter mappings (.ssm) are not supported", shown)
            prefix = b.prefix or prefix_default
            for ps in b.parameterValues:
                for p in ps.parameters:
                    yield prefix + p.name, p

    params = list(bind(sysm, ""))
    for c in comps:
        params += [(f"{c.name}.{n}", p) for n, p in bind(c, "")]
    for full, p in params:
        comp, _, var = full.partition(".")
        if comp not in blocks:
            raise DiagramError(f"parameter '{full}': no component '{comp}'", shown)
        vars_ = {v.name: v for v in mds[comp].modelVariables}
        if var not in vars_:
            raise DiagramError(f"parameter '{full}': component '{comp}' has no variable "
                               f"'{var}'", shown)
        blocks[comp][var] = _convert(p.value, getattr(p, "unit", None), vars_[var], full,
                                     shown)


def _driven(sysm, shown: str) -> dict:
    """The connections grouped by destination port: ``(component, port) -> {element index
    (None for a scalar): (source component, source connector)}``."""
    drive: dict[tuple[str, str], dict[int | None, tuple[str, str]]] = {}
    for con in sysm.connections:
        if con.startElement is None or con.endElement is None:
            raise DiagramError(f"connection {con.startConnector} -> {con.endConnector} "
                               "leaves the system", shown)
        if getattr(con, "linearTransformation", None) is not None:
            raise DiagramError(f"connection {con.startElement}.{con.startConnector} -> "
                               f"{con.endElement}.{con.endConnector} has a linear "
                               "transformation, which legcosim cannot represent", shown)
        port, idx = _split(con.endConnector)
        drive.setdefault((con.endElement, port), {})[idx] = (con.startElement,
                                                            con.startConnector)
    return drive


def _src_text(comp, conn) -> str:
    port, idx = _split(conn)
    return f"{comp}.{port}" + ("" if idx is None else f"[{idx - 1}]")


def _wires(sysm, comps, blocks: dict, mds: dict, shown: str) -> list[str]:
    """The connections as the diagram's ``src.port -> dst.port`` lines: a vector input
    driven element by element from one port's consecutive elements as one slice, otherwise
    through a ``mux`` block; an undriven input (or element) from a ``constant`` block at
    its start value (both added to ``blocks``)."""
    drive = _driven(sysm, shown)
    lines: list[str] = []
    for c in comps:
        ins = [v for v in mds[c.name].modelVariables if v.causality == "input"]
        ports: dict[str, list] = {}
        for v in ins:
            port, idx = _split(v.name)
            ports.setdefault(port, []).append((idx, v))
        for port, elems in ports.items():
            d = drive.get((c.name, port), {})
            if len(elems) == 1 and elems[0][0] is None:
                if None in d:
                    lines.append(f"{_src_text(*d[None])} -> {c.name}.{port}")
                else:
                    k = f"_const_{c.name}_{port}"
                    blocks[k] = {"type": "constant", "value": float(elems[0][1].start or 0.0)}
                    lines.append(f"{k}.y -> {c.name}.{port}")
                continue
            n = len(elems)
            got = [d.get(i) for i in range(1, n + 1)]
            srcs = {(s[0], _split(s[1])[0]) for s in got if s is not None}
            idxs = [_split(s[1])[1] for s in got if s is not None]
            if None not in got and len(srcs) == 1 and None not in idxs and \
                    idxs == list(range(idxs[0], idxs[0] + n)):
                (sc, sp), = srcs
                lines.append(f"{sc}.{sp}[{idxs[0] - 1}:{idxs[0] - 1 + n}] -> {c.name}.{port}")
                continue
            m = f"_mux_{c.name}_{port}"
            blocks[m] = {"type": "mux", "n": n}
            for i, s in enumerate(got):
                if s is None:
                    k = f"_const_{c.name}_{port}_{i + 1}"
                    start = dict((j, v) for j, v in elems)[i + 1].start
                    blocks[k] = {"type": "constant", "value": float(start or 0.0)}
                    lines.append(f"{k}.y -> {m}.u{i + 1}")
                else:
                    lines.append(f"{_src_text(*s)} -> {m}.u{i + 1}")
            lines.append(f"{m}.y -> {c.name}.{port}")
    return lines
