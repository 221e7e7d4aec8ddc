"""``legcosim export-fmu``: one Python block as an FMI 2.0 co-simulation FMU (pythonfmu), or
with ``fmi=3`` an FMI 3.0 one (pythonfmu3: :func:`model_description3`,
:mod:`legcosim.runner.fmu.export.slave3`; the same variables after the independent ``time``). The
binary links libpython where it can (:mod:`legcosim.runner.fmu.export.binary`).

The FMU is pythonfmu's generic binary plus a generated script in ``resources/`` that subclasses
:class:`legcosim.runner.fmu.export.slave.BlockSlave` with the block's class, its parameter values and
the variable table; the run-time behaviour (and what the FMU needs to run: a Python process
that can import legcosim) is described in :mod:`legcosim.runner.fmu.export.slave`. The model
description is written here, not by pythonfmu, so that it carries units, ModelStructure
dependencies (direct feedthrough of function blocks, the inputs the initial outputs read) and
InitialUnknowns, and passes ``fmpy validate``.

Variables:

* every input/output port: Real variables, ``name`` for width 1, ``name[1]..name[n]`` else
  (the ``fmu`` block gathers them back into one port);
* every float, int and bool parameter (Real / Integer / Boolean, causality parameter,
  variability fixed) and every vector parameter (``p[1]..p[n]``, its length fixed at export);
  string and choice parameters (they change a block's ports or equations: ``config``, ``leg``,
  ``mode``), matrices and parameters left at ``None`` (a default that follows another
  parameter) are fixed at export: ``--set`` them there. A required parameter not given at
  export is a variable without a default: the FMU refuses to initialise until it is set;
* ``dt`` (the sample period, 0 = the first communication step) and ``substeps``.

pythonfmu traps handled: the script and class are named after a hash of the whole export
(``lcs_<type>_<hash>``), because pythonfmu imports the script by file name and two FMUs whose
scripts share a name would share the first one's class in one process; the resources folder is
put first on ``sys.path`` by pythonfmu, so it holds nothing but that script (no module there can
shadow an installed one); outputs are ``initial="calculated"`` and listed in InitialUnknowns
with their dependencies (pythonfmu's own description omits them, which is why its outputs need
``initial="exact"``).
"""
from __future__ import annotations

import hashlib
import html
import json
import math
import re
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from legcosim.blocks.base import REQUIRED, Block, BlockError

__all__ = ["ExportError", "block_spec", "export_fmu", "model_description", "parse_pairs",
           "write_fmu", "DEFAULT_STEP"]

DEFAULT_STEP = 1e-4  # the thesis diagrams' base step (diagrams/params/thesis.yaml sim.step)


class ExportError(Exception):
    """A block that cannot be exported as asked (one line)."""


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return v


def _fmi_unit(unit: str) -> str | None:
    """The unit as an FMI unit name; ``None`` for none or for alternatives (``m|rad``)."""
    unit = (unit or "").strip()
    return unit if unit and "|" not in unit else None


def _probe_width(cls, name: str, values: dict, dt: float) -> int:
    """Length of a required vector parameter not given: the shortest that the block accepts."""
    for n in range(1, 17):
        try:
            cls(name="probe", dt=dt, **{**values, name: [1.0] * n})
            return n
        except BlockError as e:
            if e.param not in (name, None):
                raise
    raise ExportError(f"cannot tell the length of the required parameter '{name}': give it "
                      f"with --set {name}=[...]")


def block_spec(cls: type[Block], values: dict | None = None, widths: dict | None = None,
               dt: float = DEFAULT_STEP, description: str | None = None,
               sample_period: float = 0.0, substeps: int = 1) -> dict:
    """The SPEC of an FMU for block class ``cls`` with parameter ``values`` (the block's
    defaults for the others) and input widths ``widths`` (for ``*`` ports). ``dt`` is the
    DefaultExperiment step; ``sample_period`` and ``substeps`` are the start values of the
    FMU's ``dt`` and ``substeps`` parameters."""
    if cls.type_name == "fmu":
        raise ExportError("an 'fmu' block is an FMU already: use its file")
    values, specs = _checked_values(cls, values)
    blk, required = _probe_block(cls, specs, values, dt)
    ins, outs = _port_widths(cls, blk, widths)
    variables, fixed = _spec_variables(cls, blk, ins, outs, values, required, sample_period,
                                       substeps)
    return _spec(cls, blk, ins, outs, description, fixed, required, variables, dt)


def _checked_values(cls: type[Block], values: dict | None) -> tuple[dict, dict]:
    """Check the parameter names of ``values``; (a copy of ``values``, name -> Param)."""
    values = dict(values or {})
    specs = {p.name: p for p in cls.param_specs()}
    for key in values:
        if key not in specs:
            from difflib import get_close_matches
            close = get_close_matches(key, list(specs), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ExportError(f"block type '{cls.type_name}' has no parameter '{key}'{hint}; "
                              f"known: {', '.join(specs) or 'none'}")
        if key in ("dt", "substeps"):
            raise ExportError(f"parameter '{key}' clashes with the FMU's own '{key}'")
    return values, specs


def _probe_block(cls: type[Block], specs: dict, values: dict, dt: float):
    """A block of ``cls``, stand-ins for the required parameters not given; (it, their names)."""
    required = [p.name for p in specs.values() if p.default is REQUIRED and p.name not in values]
    probe = dict(values)
    for name in required:
        p = specs[name]
        if p.kind != "vector" and p.kind not in ("float", "int", "bool"):
            raise ExportError(f"the required parameter '{name}' must be given: --set {name}=...")
        if p.kind == "vector":
            probe[name] = [1.0] * _probe_width(cls, name, probe, dt)
        else:
            probe[name] = {"float": 1.0, "int": 1, "bool": False}[p.kind]
    try:
        blk = cls(name="export", dt=dt, **probe)
    except BlockError as e:
        raise ExportError(f"{cls.type_name}: {e}") from None
    return blk, required


def _port_widths(cls: type[Block], blk: Block, widths: dict | None) -> tuple[list, list]:
    """The widths of the block's inputs and outputs, with the ``widths`` given for inputs."""
    widths = dict(widths or {})
    in_names = [p.name for p in blk.in_ports]
    for k in widths:
        if k not in in_names:
            raise ExportError(f"--width {k}: block type '{cls.type_name}' has no input '{k}'; "
                              f"inputs: {', '.join(in_names) or 'none'}")
    given = [widths.get(p.name) for p in blk.in_ports]
    try:
        ins, outs = blk.widths(given)
        if any(w is None for w in ins) or any(w is None for w in outs):
            ins, outs = blk.widths([w if w is not None else 1 for w in ins])
    except BlockError as e:
        raise ExportError(f"{cls.type_name}: {e}") from None
    for p, w in zip(blk.in_ports, ins):
        if w is None:
            raise ExportError(f"the width of input '{p.name}' is not fixed by the block: give "
                              f"it with --width {p.name}=N")
    return ins, outs


def _spec_variables(cls: type[Block], blk: Block, ins: list, outs: list, values: dict,
                    required: list, sample_period: float, substeps: int) -> tuple[list, dict]:
    """The FMU's variables (inputs, outputs, parameters, dt, substeps); the fixed values."""
    variables: list[dict] = []

    def add(name, causality, vtype, target, start=None, unit=None, doc=""):
        variables.append(dict(name=name, causality=causality, type=vtype, target=target,
                              start=start, unit=unit, description=doc))

    for i, (p, w) in enumerate(zip(blk.in_ports, ins)):
        for k in range(int(w)):
            add(p.name if w == 1 else f"{p.name}[{k + 1}]", "input", "Real", ["in", i, k],
                0.0, _fmi_unit(p.unit), p.doc + (f" [{p.unit}]" if "|" in p.unit else ""))
    for i, (p, w) in enumerate(zip(blk.out_ports, outs)):
        for k in range(int(w)):
            add(p.name if w == 1 else f"{p.name}[{k + 1}]", "output", "Real", ["out", i, k],
                None, _fmi_unit(p.unit), p.doc + (f" [{p.unit}]" if "|" in p.unit else ""))
    fixed = {}
    for p in cls.param_specs():
        v = getattr(blk, p.name)
        req = p.name in required
        doc = p.doc + (f" [{p.unit}]" if "|" in p.unit else "") + \
            (" (required: set it before initialisation)" if req else "")
        if p.kind in ("float", "int", "bool") and v is not None:
            vtype = {"float": "Real", "int": "Integer", "bool": "Boolean"}[p.kind]
            start = {"Real": 0.0, "Integer": 0, "Boolean": False}[vtype] if req else _jsonable(v)
            add(p.name, "parameter", vtype, ["param", p.name, None], start,
                _fmi_unit(p.unit), doc)
        elif p.kind == "vector" and v is not None:
            arr = np.asarray(v, float).reshape(-1)
            for k, x in enumerate(arr):
                add(f"{p.name}[{k + 1}]", "parameter", "Real", ["param", p.name, k, arr.size],
                    0.0 if req else float(x), _fmi_unit(p.unit), doc)
        elif p.name in values:
            fixed[p.name] = _jsonable(values[p.name])
    add("dt", "parameter", "Real", ["dt"], float(sample_period), "s",
        "sample period of the block; 0: the first communication step times substeps")
    add("substeps", "parameter", "Integer", ["substeps"], int(substeps), None,
        "communication steps per sample period (outputs and update run on the last one; "
        "> 1 for masters that delay every connection by one step)")
    return variables, fixed


def _spec(cls: type[Block], blk: Block, ins: list, outs: list, description: str | None,
          fixed: dict, required: list, variables: list, dt: float) -> dict:
    """The SPEC dict from its parts, with its model identifier (a digest of the rest)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        lv = version("legcosim")
    except PackageNotFoundError:
        lv = "unknown"
    doc = cls.describe()["summary"]
    spec = {
        "type": cls.type_name, "module": cls.__module__, "class": cls.__qualname__,
        "kind": blk.kind, "legcosim_version": lv,
        "description": description or doc or cls.type_name,
        "inputs": [[p.name, int(w)] for p, w in zip(blk.in_ports, ins)],
        "outputs": [[p.name, int(w)] for p, w in zip(blk.out_ports, outs)],
        "feedthrough": [i for i, p in enumerate(blk.in_ports) if p.feedthrough],
        "fixed": fixed, "required": required, "variables": variables,
        "default_step": float(dt),
    }
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:10]
    base = re.sub(r"[^A-Za-z0-9_]", "_", cls.type_name) or "block"
    spec["model_identifier"] = f"lcs_{base}_{digest}"
    return spec


def _num(x) -> str:
    return repr(float(x))


def _md_middle(units: list[str], spec: dict) -> list[str]:
    """The lines of a model description (FMI 2.0 and 3.0 alike) between the interface
    element and the variables: the units, the log categories, the default experiment."""
    q = quoteattr
    lines = []
    if units:
        lines.append("  <UnitDefinitions>")
        lines += [f"    <Unit name={q(u)}/>" for u in units]
        lines.append("  </UnitDefinitions>")
    return lines + ["  <LogCategories>", '    <Category name="logStatusWarning"/>',
                    '    <Category name="logStatusError"/>', '    <Category name="logAll"/>',
                    "  </LogCategories>",
                    f'  <DefaultExperiment startTime="0.0" '
                    f'stepSize={q(_num(spec["default_step"]))}/>']


def model_description(spec: dict) -> str:
    """modelDescription.xml (FMI 2.0, co-simulation) for ``spec``."""
    from datetime import datetime, timezone

    guid = hashlib.md5(spec["model_identifier"].encode()).hexdigest()
    guid = f"{{{guid[:8]}-{guid[8:12]}-{guid[12:16]}-{guid[16:20]}-{guid[20:]}}}"
    units = sorted({v["unit"] for v in spec["variables"] if v["unit"]})
    q = quoteattr
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName={q(spec["type"])} '
             f'guid={q(guid)} description={q(spec["description"])} '
             f'generationTool={q("legcosim " + spec["legcosim_version"] + " export-fmu (pythonfmu)")} '
             f'generationDateAndTime={q(datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))} '
             'variableNamingConvention="structured" numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier={q(spec["model_identifier"])} '
             'needsExecutionTool="true" canHandleVariableCommunicationStepSize="false" '
             'canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" '
             'canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" '
             'canSerializeFMUstate="false"/>']
    lines += _md_middle(units, spec) + ["  <ModelVariables>"]
    index: dict[str, int] = {}
    for vr, v in enumerate(spec["variables"]):
        index[v["name"]] = vr + 1
        attrs = f'name={q(v["name"])} valueReference="{vr}"'
        if v["description"]:
            attrs += f' description={q(v["description"])}'
        c = v["causality"]
        if c == "input":
            attrs += ' causality="input" variability="continuous"'
        elif c == "output":
            attrs += ' causality="output" variability="continuous" initial="calculated"'
        else:
            attrs += ' causality="parameter" variability="fixed" initial="exact"'
        t = v["type"]
        inner = ""
        if v["start"] is not None:
            s = v["start"]
            inner = f' start="{str(bool(s)).lower()}"' if t == "Boolean" else \
                f' start="{int(s)}"' if t == "Integer" else f' start={q(_num(s))}'
        if t == "Real" and v["unit"]:
            inner = f' unit={q(v["unit"])}' + inner
        lines.append(f"    <ScalarVariable {attrs}>")
        lines.append(f"      <{t}{inner}/>")
        lines.append("    </ScalarVariable>")
    lines.append("  </ModelVariables>")
    ins = [v for v in spec["variables"] if v["causality"] == "input"]
    outs = [v for v in spec["variables"] if v["causality"] == "output"]
    pars = [v for v in spec["variables"] if v["causality"] == "parameter"]
    direct = spec["kind"] in ("function", "sink")
    run_deps = [index[v["name"]] for v in ins] if direct else []
    init_in = [index[v["name"]] for v in ins
               if direct or v["target"][1] in spec["feedthrough"]]
    init_deps = sorted(init_in + [index[v["name"]] for v in pars])
    lines.append("  <ModelStructure>")
    if outs:
        lines.append("    <Outputs>")
        for v in outs:
            lines.append(f'      <Unknown index="{index[v["name"]]}" dependencies='
                         f'"{" ".join(map(str, run_deps))}"/>')
        lines.append("    </Outputs>")
        lines.append("    <InitialUnknowns>")
        for v in outs:
            lines.append(f'      <Unknown index="{index[v["name"]]}" dependencies='
                         f'"{" ".join(map(str, init_deps))}"/>')
        lines.append("    </InitialUnknowns>")
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def model_description3(spec: dict) -> str:
    """modelDescription.xml (FMI 3.0, co-simulation) for ``spec``: the variables of the FMI
    2.0 description after the independent variable ``time`` (value reference 0), Float64 /
    Int32 / Boolean, the same ModelStructure."""
    from datetime import datetime, timezone

    token = hashlib.md5(("fmi3:" + spec["model_identifier"]).encode()).hexdigest()
    token = f"{{{token[:8]}-{token[8:12]}-{token[12:16]}-{token[16:20]}-{token[20:]}}}"
    units = sorted({v["unit"] for v in spec["variables"] if v["unit"]})
    q = quoteattr
    tool = "legcosim " + spec["legcosim_version"] + " export-fmu (pythonfmu3)"
    when = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="3.0" modelName={q(spec["type"])} '
             f'instantiationToken={q(token)} description={q(spec["description"])} '
             f'generationTool={q(tool)} generationDateAndTime={q(when)} '
             'variableNamingConvention="structured">',
             f'  <CoSimulation modelIdentifier={q(spec["model_identifier"])} '
             'needsExecutionTool="true" canHandleVariableCommunicationStepSize="false" '
             'canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false" '
             'canSerializeFMUState="false" hasEventMode="false" '
             'providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>']
    lines += _md_middle(units, spec) + [
        "  <ModelVariables>",
        '    <Float64 name="time" valueReference="0" causality="independent" '
        'variability="continuous"/>']
    vr_of: dict[str, int] = {}
    element = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    for i, v in enumerate(spec["variables"]):
        vr = i + 1
        vr_of[v["name"]] = vr
        t = v["type"]
        attrs = f'name={q(v["name"])} valueReference="{vr}"'
        if v["description"]:
            attrs += f' description={q(v["description"])}'
        c = v["causality"]
        cont = "continuous" if t == "Real" else "discrete"
        if c == "input":
            attrs += f' causality="input" variability="{cont}"'
        elif c == "output":
            attrs += f' causality="output" variability="{cont}" initial="calculated"'
        else:
            attrs += ' causality="parameter" variability="fixed" initial="exact"'
        if v["start"] is not None:
            x = v["start"]
            attrs += f' start="{str(bool(x)).lower()}"' if t == "Boolean" else \
                f' start="{int(x)}"' if t == "Integer" else f' start={q(_num(x))}'
        if t == "Real" and v["unit"]:
            attrs += f' unit={q(v["unit"])}'
        lines.append(f"    <{element[t]} {attrs}/>")
    lines.append("  </ModelVariables>")
    ins = [v for v in spec["variables"] if v["causality"] == "input"]
    outs = [v for v in spec["variables"] if v["causality"] == "output"]
    pars = [v for v in spec["variables"] if v["causality"] == "parameter"]
    direct = spec["kind"] in ("function", "sink")
    run_deps = [vr_of[v["name"]] for v in ins] if direct else []
    init_deps = sorted([vr_of[v["name"]] for v in ins
                        if direct or v["target"][1] in spec["feedthrough"]]
                       + [vr_of[v["name"]] for v in pars])
    lines.append("  <ModelStructure>")
    lines += [f'    <Output valueReference="{vr_of[v["name"]]}" dependencies='
              f'"{" ".join(map(str, run_deps))}"/>' for v in outs]
    lines += [f'    <InitialUnknown valueReference="{vr_of[v["name"]]}" dependencies='
              f'"{" ".join(map(str, init_deps))}"/>' for v in outs]
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


_SCRIPT = '''\
"""{description} -- legcosim block '{type}' exported by `legcosim export-fmu`.

Runs the block class {module}.{klass} of the installed legcosim (see
legcosim.runner.fmu.export.slave for what the FMU needs at run time).
"""
import json

try:
    import legcosim  # noqa: F401
except ImportError:  # a process without the exporting Python's environment (fmusim, C)
    import site

    for _d in {sites}:
        site.addsitedir(_d)

# pythonfmu{v3} finds the model class by the text "class NAME(Fmi{fmi}Slave):" in this file
from legcosim.runner.{slave_module} import {slave} as Fmi{fmi}Slave


class {ident}(Fmi{fmi}Slave):
    SPEC = json.loads({spec})

    def __init__(self, **kwargs):  # pythonfmu 0.7 crashes on a second instance without it
        super().__init__(**kwargs)
'''


def _documentation(spec: dict, cls: type[Block]) -> str:
    rows = "".join(f"<tr><td>{html.escape(v['name'])}</td><td>{v['causality']}</td>"
                   f"<td>{v['type']}</td><td>{html.escape(v['unit'] or '')}</td>"
                   f"<td>{html.escape(str(v['start']) if v['start'] is not None else '')}</td>"
                   f"<td>{html.escape(v['description'] or '')}</td></tr>"
                   for v in spec["variables"])
    fixed = "".join(f"<li>{html.escape(k)} = {html.escape(json.dumps(v))}</li>"
                    for k, v in spec["fixed"].items())
    return (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>"
            f"{html.escape(spec['type'])}</title></head><body>"
            f"<h1>legcosim block {html.escape(spec['type'])} ({spec['kind']})</h1>"
            f"<pre>{html.escape((cls.__doc__ or '').strip())}</pre>"
            f"<h2>Variables</h2><table border=\"1\"><tr><th>name</th><th>causality</th>"
            f"<th>type</th><th>unit</th><th>start</th><th>description</th></tr>{rows}</table>"
            f"<h2>Fixed at export</h2><ul>{fixed or '<li>none</li>'}</ul>"
            f"<p>Runs in a Python process that can import legcosim {spec['legcosim_version']} "
            f"and pythonfmu.</p></body></html>\n")


def _binary(fmi: int = 2) -> tuple[str, Path]:
    """(platform folder, pythonfmu's or, for FMI 3.0, pythonfmu3's generic binary)."""
    if fmi == 3:
        import fmpy
        import pythonfmu3 as pkg
        plat, ext = fmpy.platform_tuple, fmpy.sharedLibraryExtension.lstrip(".")
    else:
        import pythonfmu as pkg
        from pythonfmu.osutil import get_lib_extension, get_platform
        plat, ext = get_platform(), get_lib_extension()
    src = Path(pkg.__file__).parent / "resources" / "binaries" / plat
    libs = sorted(src.glob(f"*.{ext}")) if src.is_dir() else []
    if not libs:
        raise ExportError(f"{pkg.__name__} has no binary for this platform ({plat})")
    return plat, libs[0]


def write_fmu(spec: dict, cls: type[Block], path: str | Path,
              source: str | Path | None = None) -> Path:
    """Write the FMU of ``spec`` (FMI ``spec["fmi"]``, default 2) at ``path``; ``source`` is
    the user's file that defines the block type (``spec["source"]``), packed into
    ``resources/legcosim_blocks/``."""
    from .binary import native, site_dirs

    fmi = int(spec.get("fmi", 2))
    path = Path(path)
    ident = spec["model_identifier"]
    script = _SCRIPT.format(description=spec["description"].replace('"""', "'''"),
                            type=spec["type"], module=spec["module"], klass=spec["class"],
                            ident=ident, spec=repr(json.dumps(spec, sort_keys=True)),
                            sites=repr(site_dirs()), fmi=fmi, v3="3" if fmi == 3 else "",
                            slave_module="fmu.export.slave3" if fmi == 3 else "fmu.export.slave",
                            slave="BlockSlave3" if fmi == 3 else "BlockSlave")
    plat, lib = _binary(fmi)
    binaries, how = native(plat, lib, ident, fmi)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml",
                   model_description3(spec) if fmi == 3 else model_description(spec))
        z.writestr(f"resources/{ident}.py", script)
        z.writestr("resources/slavemodule.txt", ident)
        if source is not None:  # the user's own block type: its file, run by the FMU
            z.write(source, f"resources/legcosim_blocks/{spec['source']}")
        z.writestr("documentation/index.html", _documentation(spec, cls))
        for name, data in binaries:
            z.writestr(name, data)
    tmp.replace(path)
    return path


def _user_types(source: str) -> dict:
    """The block types the user's file ``source`` defines (it runs, as a diagram's
    ``python:`` does)."""
    from legcosim.blocks import add_types

    from legcosim.runner.core.errors import DiagramError
    from legcosim.runner.loader.includes import load_python

    try:
        classes = load_python(source, source, None)
        reg: dict = {}
        add_types(reg, classes, f"python '{Path(source).name}'")
    except (DiagramError, BlockError) as e:
        raise ExportError(str(e)) from None
    return reg


def export_fmu(block_type: str, out: str | Path, values: dict | None = None,
               widths: dict | None = None, fmi: int = 2, dt: float = DEFAULT_STEP,
               registry: dict | None = None) -> Path:
    """Export block type ``block_type`` (a YAML type name) as an FMI ``fmi`` (2 or 3) FMU at
    ``out``."""
    if fmi not in (2, 3):
        raise ExportError(f"FMI {fmi}: export-fmu writes FMI 2.0 (pythonfmu) or FMI 3.0 "
                          "(pythonfmu3) FMUs; use --fmi 2 or 3")
    if not (isinstance(dt, float) and math.isfinite(dt) and dt > 0):
        raise ExportError(f"--dt must be a positive number of seconds, got {dt!r}")
    source = None
    if registry is None:
        from legcosim.runner.loader.diagram import types
        registry = types()
    if ":" in block_type and block_type.split(":", 1)[0].endswith(".py"):
        # a block type of the user's own: FILE.py:TYPE (the file travels in the FMU)
        source, block_type = block_type.rsplit(":", 1)
        registry = dict(registry, **_user_types(source))
    if block_type not in registry:
        from difflib import get_close_matches
        close = get_close_matches(block_type, list(registry), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ExportError(f"unknown block type '{block_type}'{hint} (`legcosim blocks` lists "
                          "them)")
    cls = registry[block_type]
    spec = block_spec(cls, values, widths, dt)
    if source is not None and cls.__module__.startswith("legcosim_user_"):
        spec = dict(spec, source=Path(source).name)
        spec["model_identifier"] = "lcs_" + re.sub(r"\W", "_", spec["type"]) + "_" + \
            hashlib.sha256((spec["model_identifier"] + Path(source).read_text()).encode()
                           ).hexdigest()[:10]
    if fmi == 3:  # a model identifier (and script name) of its own beside the FMI 2.0 one
        spec = dict(spec, fmi=3, model_identifier=spec["model_identifier"] + "_fmi3")
    return write_fmu(spec, cls, out, source if spec.get("source") else None)


# ---- command-line values ------------------------------------------------------------------

def parse_pairs(items, what: str, conv=lambda v: v) -> dict:
    """``NAME=VALUE`` strings (values read as YAML) -> a dict; ExportError on a bad item."""
    import yaml

    out = {}
    for item in items or ():
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ExportError(f"{what} {item!r}: expected NAME=VALUE")
        try:
            out[key] = conv(yaml.safe_load(text))
        except (yaml.YAMLError, ValueError, TypeError):
            raise ExportError(f"{what} {item!r}: cannot read the value {text!r}") from None
    return out
