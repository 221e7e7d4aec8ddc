"""``legcosim export-ssp``: a diagram as an SSP 1.0 package (``.ssp`` with its ``.ssd``).

Every block becomes an FMU component: a Python block is exported by
:mod:`legcosim.runner.fmu.export.writer` with its parameter values of the diagram as the FMU's start
values (blocks of one type with equal values share one FMU file); an ``fmu`` block's file is
copied. Each vector port is a set of scalar connectors ``p[1]..p[n]``; connections become
scalar connections. The parameter values are also written as the parameter set
``resources/parameters.ssv`` bound at the system level (names ``block.param``), the default
experiment (start, stop) goes into the ``.ssd``, and the step, log step and substeps into a
``org.legcosim.experiment`` annotation.

Timing with a Jacobi master. ``fmpy.ssp.simulate_ssp`` steps every component with the
connector values of the previous communication step (every connection is delayed by one
step, and the connectors start at 0 instead of the initial outputs). The exported FMUs
therefore run with ``substeps = L + 1``, where L is the number of blocks on the longest chain
of direct-feedthrough dependencies in the diagram's schedule (the engine's ordering
edges): the master runs at step h/(L+1), each block recomputes its outputs from its latest
inputs on every communication step and advances (``outputs``/``update``) only on the last one
of each tick (:mod:`legcosim.runner.fmu.export.slave`). A block at depth d has its tick-k values
after d communication steps of the tick, so on the last one every block sees the inputs the
engine gives it, and the values fmpy records for the communication step starting at
t_k + (L - 1) h/(L+1) are the engine's values at t_k (the one-step slack also covers the
first tick, whose connectors start at 0). This needs one sample period for every block.
"""
from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from legcosim.blocks.base import Block

from legcosim.runner.fmu.export.writer import ExportError, _fmi_unit, block_spec, write_fmu

__all__ = ["export_ssp", "feedthrough_depth", "SSD_NS"]

SSD_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
ANNOTATION = "org.legcosim.experiment"
LCS_NS = "urn:legcosim:ssp:1"


def feedthrough_depth(system) -> int:
    """L: the number of blocks on the longest chain of the schedule's ordering edges (a
    source or stateful block without feedthrough inputs has depth 1)."""
    c = system.compile()
    driver = c["driver"]
    depth: dict[str, int] = {}
    for n in c["order"]:  # topological: drivers first
        blk = system.blocks[n]
        feed = blk.kind in ("function", "sink")
        d = 1
        for pi, port in enumerate(blk.in_ports):
            if feed or port.feedthrough:
                d = max(d, depth[driver[(n, pi)][1].block] + 1)
        depth[n] = d
    return max(depth.values()) if depth else 1


def _scalar_names(port: str, width: int) -> list[str]:
    return [port] if width == 1 else [f"{port}[{k + 1}]" for k in range(width)]


def _base_unit(unit: str) -> dict | None:
    """SI exponents and factor of ``unit`` (pint), for an ssc:BaseUnit; None if unknown."""
    try:
        import pint

        ureg = _base_unit.ureg = getattr(_base_unit, "ureg", None) or pint.UnitRegistry()
        q = ureg.Quantity(1.0, unit.replace("^", "**")).to_base_units()
    except Exception:  # noqa: BLE001 - not a unit pint knows
        return None
    names = {"kilogram": "kg", "meter": "m", "second": "s", "ampere": "A", "kelvin": "K",
             "mole": "mol", "candela": "cd", "radian": "rad"}
    out = {}
    for dim, exp in q.unit_items():
        if dim not in names or int(exp) != exp:
            return None
        out[names[dim]] = int(exp)
    if q.magnitude != 1.0:
        out["factor"] = repr(float(q.magnitude))
    return out


def _value_xml(v) -> tuple[str, str]:
    if isinstance(v, bool):
        return "Boolean", f'value="{str(v).lower()}"'
    if isinstance(v, int):
        return "Integer", f'value="{v}"'
    return "Real", f'value={quoteattr(repr(float(v)))}'


def export_ssp(path: str, out: str | Path, overrides=(), t_end: float | None = None,
               substeps: int | None = None) -> dict:
    """Export the diagram ``path`` as the SSP package ``out``. Returns a summary dict
    (``step``, ``substeps``, ``master_step``, ``t_end``, ``components``, ``fmus``)."""
    from legcosim.runner.loader import diagram

    loaded = diagram.load(path, overrides=overrides, t_end=t_end)
    system = loaded.system
    c = system.compile()
    h = system.step
    for n, p in c["period"].items():
        if p != 1:
            raise ExportError(f"block '{n}' has a sample time of {p} steps: export-ssp needs "
                              "every block at the diagram's step")
    L = feedthrough_depth(system)
    n_sub = L + 1 if substeps is None else int(substeps)
    if n_sub < L + 1:
        raise ExportError(f"substeps {n_sub} < {L + 1} (longest feedthrough chain + 1): a "
                          "Jacobi master would not settle")
    out = Path(out)
    work = Path(tempfile.mkdtemp(prefix="legcosim_ssp_"))
    try:
        comps = []      # (name, source, [(connector, kind, unit)])
        params = []     # (name, value)
        files: dict[str, str] = {}
        for name in c["order"]:
            blk: Block = system.blocks[name]
            meta = ("type", "from", "sample_time", "description")
            values = {k: v for k, v in (loaded.params.get(name) or {}).items()
                      if k not in meta}
            own = {p.name for p in blk.param_specs()}
            if blk.type_name != "fmu":
                values = {k: v for k, v in values.items() if k in own}
            if blk.type_name == "fmu":
                src = Path(blk.path)
                key = f"{name}.fmu"
                shutil.copy(src, work / key)
                files[key] = key
                plan = dict(values.get("parameters") or {})
                plan.update({k: v for k, v in values.items()
                             if k not in {p.name for p in blk.param_specs()}})
                for k, v in plan.items():
                    vs = np.asarray(v).reshape(-1) if isinstance(v, (list, tuple)) else [v]
                    if len(vs) == 1 and not isinstance(v, (list, tuple)):
                        params.append((f"{name}.{k}", v))
                    else:
                        params += [(f"{name}.{k}[{i + 1}]", x) for i, x in enumerate(vs)]
            else:
                widths = {p.name: w for p, w in zip(blk.in_ports, blk.in_widths)}
                spec = block_spec(type(blk), values, widths, dt=h / n_sub,
                                  sample_period=h, substeps=n_sub)
                key = f"{spec['model_identifier']}.fmu"
                if key not in files:
                    write_fmu(spec, type(blk), work / key)
                    files[key] = key
                for v in spec["variables"]:
                    if v["causality"] == "parameter" and v["target"][0] == "param" and \
                            v["target"][1] in values:
                        params.append((f"{name}.{v['name']}",
                                       {"Real": float, "Integer": int,
                                        "Boolean": bool}[v["type"]](v["start"])))
                params += [(f"{name}.dt", float(h)), (f"{name}.substeps", n_sub)]
            conns = []
            for p, w in zip(blk.in_ports, blk.in_widths):
                conns += [(s, "input", _fmi_unit(p.unit)) for s in _scalar_names(p.name, w)]
            for p, w in zip(blk.out_ports, blk.out_widths):
                conns += [(s, "output", _fmi_unit(p.unit)) for s in _scalar_names(p.name, w)]
            comps.append((name, f"resources/{key}", conns))
        # scalar connections
        links = []
        for s, d in system.connections:
            sb, db = system.blocks[s.block], system.blocks[d.block]
            si = [p.name for p in sb.out_ports].index(s.port)
            di = [p.name for p in db.in_ports].index(d.port)
            sw, dw = sb.out_widths[si], db.in_widths[di]
            idx = list(range(sw))
            if isinstance(s.sel, int):
                idx = [idx[s.sel]]
            elif isinstance(s.sel, slice):
                idx = idx[s.sel]
            src_names = _scalar_names(s.port, sw)
            dst_names = _scalar_names(d.port, dw)
            if len(idx) != dw:  # compile() checked this; a guard
                raise ExportError(f"connection {s} -> {d}: widths {len(idx)} and {dw}")
            links += [(s.block, src_names[i], d.block, dst_names[j]) for j, i in enumerate(idx)]
        ssd = _ssd(Path(path).stem, comps, links, loaded.t_end, h, n_sub, system.log_step, L)
        (work / "SystemStructure.ssd").write_text(ssd, encoding="utf-8")
        (work / "parameters.ssv").write_text(_ssv(params), encoding="utf-8")
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".part")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(work / "SystemStructure.ssd", "SystemStructure.ssd")
            z.write(work / "parameters.ssv", "resources/parameters.ssv")
            for key in files:
                z.write(work / key, f"resources/{key}")
        tmp.replace(out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"step": h, "substeps": n_sub, "master_step": h / n_sub, "t_end": loaded.t_end,
            "components": len(comps), "fmus": len(files), "depth": L}


def _ssd(name, comps, links, t_end, h, n_sub, log_step, depth) -> str:
    q = quoteattr
    units = sorted({u for _n, _s, cs in comps for _c, _k, u in cs if u})
    known = {}
    for u in units:
        b = _base_unit(u)
        if b is not None:
            known[u] = b
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS["ssd"]}" '
         f'xmlns:ssc="{SSD_NS["ssc"]}" xmlns:ssv="{SSD_NS["ssv"]}" version="1.0" '
         f'name={q(name)} generationTool="legcosim export-ssp">',
         f'  <ssd:System name={q(name)}>', "    <ssd:Elements>"]
    for cname, source, conns in comps:
        L.append(f'      <ssd:Component name={q(cname)} '
                 f'type="application/x-fmu-sharedlibrary" source={q(source)}>')
        L.append("        <ssd:Connectors>")
        for cn, kind, u in conns:
            unit = f" unit={q(u)}" if u in known else ""
            L.append(f'          <ssd:Connector name={q(cn)} kind="{kind}">'
                     f"<ssc:Real{unit}/></ssd:Connector>")
        L.append("        </ssd:Connectors>")
        L.append("      </ssd:Component>")
    L.append("    </ssd:Elements>")
    if links:
        L.append("    <ssd:Connections>")
        for sb, sc, db, dc in links:
            L.append(f"      <ssd:Connection startElement={q(sb)} startConnector={q(sc)} "
                     f"endElement={q(db)} endConnector={q(dc)}/>")
        L.append("    </ssd:Connections>")
    L += ["  </ssd:System>"]
    # ParameterBindings belong to the system element, before Elements in the schema order:
    # inserted there below
    if known:
        L.append("  <ssd:Units>")
        for u, b in known.items():
            attrs = " ".join(f'{k}="{v}"' for k, v in b.items())
            L.append(f"    <ssc:Unit name={q(u)}><ssc:BaseUnit {attrs}/></ssc:Unit>")
        L.append("  </ssd:Units>")
    info = {"step": h, "substeps": n_sub, "master_step": h / n_sub, "log_step": log_step,
            "depth": depth, "sample_row_offset": n_sub - 2}
    L += [f'  <ssd:DefaultExperiment startTime="0.0" stopTime={q(repr(float(t_end)))}>',
          "    <ssd:Annotations>",
          f'      <ssc:Annotation type="{ANNOTATION}">',
          f'        <lcs:experiment xmlns:lcs="{LCS_NS}" data={q(json.dumps(info))}/>',
          "      </ssc:Annotation>",
          "    </ssd:Annotations>",
          "  </ssd:DefaultExperiment>",
          "</ssd:SystemStructureDescription>"]
    text = "\n".join(L) + "\n"
    binding = ('    <ssd:ParameterBindings>\n'
               '      <ssd:ParameterBinding source="resources/parameters.ssv"/>\n'
               '    </ssd:ParameterBindings>\n')
    # schema order inside a system: Connectors?, ElementGeometry?, ParameterBindings?,
    # Elements?, Connections?, ...
    return text.replace("    <ssd:Elements>\n", binding + "    <ssd:Elements>\n", 1)


def _ssv(params) -> str:
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<ssv:ParameterSet xmlns:ssv="{SSD_NS["ssv"]}" xmlns:ssc="{SSD_NS["ssc"]}" '
         'version="1.0" name="parameters">', "  <ssv:Parameters>"]
    for name, v in params:
        t, attr = _value_xml(v)
        L.append(f"    <ssv:Parameter name={quoteattr(name)}><ssv:{t} {attr}/></ssv:Parameter>")
    L += ["  </ssv:Parameters>", "</ssv:ParameterSet>"]
    return "\n".join(L) + "\n"
