"""Build FMI 2.0 and 3.0 co-simulation FMUs from the C sources in ``fmus/``.

The FMU's variable table (``fmu.yaml`` or ``variables.json``: names, causalities, types,
units, ranges) is read and checked by :mod:`runner.fmu.make.table`, where its format is described.

From the table this module generates ``modelDescription.xml`` (FMI 2.0 or 3.0) and the C
header ``config.h``, compiles ``model.c`` with the shared glue in ``fmus/common`` using the
system C compiler (``$CC``, default ``gcc``) and zips a ``.fmu`` with ``modelDescription.xml``,
``binaries/<platform>/<modelIdentifier>.so`` and ``sources/``.

A library: no printing; a compiler failure raises :class:`FMUBuildError` with the compiler's
stderr.
"""
from __future__ import annotations

import importlib.resources
import json
import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .table import FMUBuildError, check_table, instantiation_token, read_table_file
from .units import unit_definitions

# The C sources ship as the package data ``legcosim.fmus`` (a real folder both in a checkout
# with an editable install and in site-packages after ``pip install .``).
FMUS_DIR = Path(str(importlib.resources.files("legcosim.fmus")))
COMMON_DIR = FMUS_DIR / "common"


def load_table(src_dir: str | os.PathLike) -> dict:
    """Read and check the folder's variable table; return the normalised table.

    The table is ``variables.json``, or, for a folder with an ``fmu.yaml``, the one generated
    from the Python block it names (:mod:`runner.fmu.make.gen`; its first variant). Each variable
    gets ``vr``, ``cname``, ``variability``, ``initial`` (or None) and ``start`` (or None when
    calculated) filled in.
    """
    src = Path(src_dir)
    if (src / "fmu.yaml").is_file():
        from .gen import generate_table

        return check_table(generate_table(src), src / "fmu.yaml", src.name)
    path = src / "variables.json"
    return check_table(read_table_file(path, json.loads), path, src.name)


def fmi_headers_dir() -> Path:
    """The FMI 2.0 / 3.0 standard headers, as fmpy (a dependency) ships them, unchanged
    (``fmpy/c-code``; their license is in each file's head)."""
    import importlib.resources

    return Path(str(importlib.resources.files("fmpy") / "c-code"))
# Where ``build-fmus`` writes by default: ``fmus/build`` of a source checkout (where the shipped
# FMU diagrams point); after a non-editable install, never inside site-packages but the user's
# cache folder, where ``built_fmu`` finds them for the shipped diagrams.
IN_CHECKOUT = (FMUS_DIR.parent / "pyproject.toml").is_file()


def user_fmu_dir() -> Path:
    """``$XDG_CACHE_HOME/legcosim/fmus`` (default ``~/.cache/legcosim/fmus``)."""
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(cache) / "legcosim" / "fmus"


def default_out_dir() -> Path:
    """The default output folder of ``build-fmus`` (see above)."""
    return FMUS_DIR / "build" if IN_CHECKOUT else user_fmu_dir()


DEFAULT_OUT_DIR = default_out_dir()


def built_fmu(path: str | os.PathLike) -> Path | None:
    """For a missing ``path`` that a shipped diagram names inside the installed package's
    ``fmus/build/``: the FMU of that name that ``build-fmus`` wrote to its default folder, if
    it exists (after a non-editable install the package's folder is never written)."""
    p = Path(path)
    if p.parent.resolve() != (FMUS_DIR / "build").resolve():
        return None
    q = default_out_dir() / p.name
    return q if q.is_file() else None


_C_TYPE = {"Float64": "TypeReal", "Integer": "TypeInteger", "Enumeration": "TypeInteger",
           "Boolean": "TypeBoolean"}
_C_CAUSALITY = {"independent": "CausalityIndependent", "parameter": "CausalityParameter",
                "input": "CausalityInput", "output": "CausalityOutput",
                "local": "CausalityLocal"}
_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
            3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
_GLUE = ("model.h", "instance.c")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # reproducible archives

__all__ = ["FMUBuildError", "build_all", "build_fmu", "built_fmu", "check_table",
           "default_out_dir", "fmu_names", "fmu_sources", "load_table", "model_description"]


# ---- generated files ----------------------------------------------------------------------

def _fmt(x: float) -> str:
    return repr(float(x))


def _attr(name: str, value) -> str:
    return f" {name}={quoteattr(str(value))}"


def _type_name(table: dict, var: dict) -> str:
    return f"{table['modelName']}.{var['name']}"


def model_description(table: dict, fmi_version: int, token: str,
                      source_files: list[str] | None = None) -> str:
    """The ``modelDescription.xml`` text for FMI 2.0 (``fmi_version=2``) or 3.0 (``3``)."""
    v2 = fmi_version == 2
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', _md_root(table, v2, token)]
    # (a ModelExchange element goes before CoSimulation: the schemas' order)
    lines += _md_model_exchange(table, v2, source_files)
    lines += _md_co_simulation(table, v2, source_files)
    lines += unit_definitions({v["unit"] for v in table["variables"]} - {""})
    lines += _md_type_definitions(table, v2)
    lines += _md_log_categories_and_experiment(table)
    lines += _md_model_variables(table, v2)
    lines += _md_model_structure(table, v2)
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def _md_root(table: dict, v2: bool, token: str) -> str:
    """The opening ``<fmiModelDescription ...>`` tag of the model description."""
    head = ("<fmiModelDescription" + _attr("fmiVersion", "2.0" if v2 else "3.0")
            + _attr("modelName", table["modelName"])
            + _attr("guid" if v2 else "instantiationToken", token)
            + (_attr("description", table["description"]) if table["description"] else "")
            + _attr("generationTool", "legcosim build-fmus")
            + _attr("variableNamingConvention", "flat"))
    if v2:
        head += _attr("numberOfEventIndicators", 0)
    return head + ">"


def _md_co_simulation(table: dict, v2: bool, source_files: list[str] | None) -> list[str]:
    """The ``<CoSimulation>`` element's lines (FMI 2.0: with the source files, if given)."""
    lines = []
    st = "FMUstate" if v2 else "FMUState"
    cs = ("  <CoSimulation" + _attr("modelIdentifier", table["modelIdentifier"])
          + _attr("canHandleVariableCommunicationStepSize", "true")
          + _attr(f"canGetAndSet{st}", "true") + _attr(f"canSerialize{st}", "true"))
    if v2:
        cs += _attr("canNotUseMemoryManagementFunctions", "true")
        if source_files:
            lines.append(cs + ">")
            lines.append("    <SourceFiles>")
            lines += [f"      <File{_attr('name', f)}/>" for f in source_files]
            lines.append("    </SourceFiles>")
            lines.append("  </CoSimulation>")
        else:
            lines.append(cs + "/>")
    else:
        cs += (_attr("hasEventMode", "false") + _attr("providesIntermediateUpdate", "false")
               + _attr("canReturnEarlyAfterIntermediateUpdate", "false"))
        lines.append(cs + "/>")
    return lines


def _md_model_exchange(table: dict, v2: bool, source_files: list[str] | None) -> list[str]:
    """The ``<ModelExchange>`` element's lines for a table with states, else none."""
    if not table.get("states"):  # Model Exchange as well (fmus/common/exchange.c)
        return []
    st = "FMUstate" if v2 else "FMUState"
    me = ("  <ModelExchange" + _attr("modelIdentifier", table["modelIdentifier"])
          + _attr(f"canGetAndSet{st}", "true") + _attr(f"canSerialize{st}", "true")
          + (_attr("canNotUseMemoryManagementFunctions", "true")
             + _attr("completedIntegratorStepNotNeeded", "true") if v2 else
             _attr("needsCompletedIntegratorStep", "false")))
    if v2 and source_files:
        me_lines = [me + ">", "    <SourceFiles>"]
        me_lines += [f"      <File{_attr('name', f)}/>" for f in source_files]
        me_lines += ["    </SourceFiles>", "  </ModelExchange>"]
    else:
        me_lines = [me + "/>"]
    return me_lines


def _md_type_definitions(table: dict, v2: bool) -> list[str]:
    """The ``<TypeDefinitions>`` lines of the table's Enumerations (none without any)."""
    lines = []
    enums = [v for v in table["variables"] if v["type"] == "Enumeration"]
    if enums:
        lines.append("  <TypeDefinitions>")
        for var in enums:
            items = [f"      <Item{_attr('name', it)}{_attr('value', k)}/>"
                     for it, k in var["items"].items()]
            if v2:
                lines.append(f"    <SimpleType{_attr('name', _type_name(table, var))}>")
                lines.append("      <Enumeration>")
                lines += ["  " + it for it in items]
                lines.append("      </Enumeration>")
                lines.append("    </SimpleType>")
            else:
                lines.append(f"    <EnumerationType{_attr('name', _type_name(table, var))}>")
                lines += items
                lines.append("    </EnumerationType>")
        lines.append("  </TypeDefinitions>")
    return lines


def _md_log_categories_and_experiment(table: dict) -> list[str]:
    """The ``<LogCategories>`` lines and the ``<DefaultExperiment>`` (if the table has one)."""
    lines = []
    lines.append("  <LogCategories>")
    lines.append('    <Category name="logEvents" description="Initialisation and step events"/>')
    lines.append('    <Category name="logStatusError" description="Errors"/>')
    lines.append("  </LogCategories>")
    de = table["defaultExperiment"]
    if de:
        lines.append("  <DefaultExperiment"
                     + "".join(_attr(k, _fmt(de[k])) for k in
                               ("startTime", "stopTime", "tolerance", "stepSize") if k in de)
                     + "/>")
    return lines


def _md_model_variables(table: dict, v2: bool) -> list[str]:
    """The ``<ModelVariables>`` lines: ``time``, then one element per variable."""
    lines = []
    lines.append("  <ModelVariables>")
    time_doc = "Simulation time"
    if v2:
        lines.append(f'    <ScalarVariable name="time" valueReference="0" causality="independent"'
                     f' variability="continuous"{_attr("description", time_doc)}><Real/>'
                     f'</ScalarVariable>')
    else:
        lines.append(f'    <Float64 name="time" valueReference="0" causality="independent"'
                     f' variability="continuous"{_attr("description", time_doc)}/>')
    for var in table["variables"]:
        lines.append(_md_variable(table, var, v2))
    lines.append("  </ModelVariables>")
    return lines


def _md_variable(table: dict, var: dict, v2: bool) -> str:
    """The line of one variable in ``<ModelVariables>``."""
    common = (_attr("name", var["name"]) + _attr("valueReference", var["vr"])
              + (_attr("description", var["description"]) if var["description"] else "")
              + _attr("causality", var["causality"])
              + _attr("variability", var["variability"])
              + (_attr("initial", var["initial"]) if var["initial"] else ""))
    vt = var["type"]
    typed = ""
    if vt == "Enumeration":
        typed += _attr("declaredType", _type_name(table, var))
    if var["start"] is not None:
        x = var["start"]
        typed += _attr("start", _fmt(x) if vt == "Float64" else
                       ("true" if x else "false") if vt == "Boolean" else int(x))
    if var["unit"]:
        typed += _attr("unit", var["unit"])
    if var.get("derivative"):  # FMI 2.0: the state's index, FMI 3.0: its value reference
        state = next(x for x in table["variables"] if x["name"] == var["derivative"])
        typed += _attr("derivative", state["vr"] + 1 if v2 else state["vr"])
    if vt in ("Float64", "Integer"):
        fmt = _fmt if vt == "Float64" else int
        if var["min"] is not None:
            typed += _attr("min", fmt(var["min"]))
        if var["max"] is not None:
            typed += _attr("max", fmt(var["max"]))
    if v2:
        # FMI 2.0 orders ScalarVariable attributes freely; type attributes go on <Real>
        el = {"Float64": "Real"}.get(vt, vt)
        return f"    <ScalarVariable{common}><{el}{typed}/></ScalarVariable>"
    el = {"Integer": "Int32"}.get(vt, vt)
    return f"    <{el}{common}{typed}/>"


def _md_model_structure(table: dict, v2: bool) -> list[str]:
    """The ``<ModelStructure>`` lines: outputs, derivatives, initial unknowns."""
    lines = []
    outputs = [v for v in table["variables"] if v["causality"] == "output"]
    derivatives = [v for v in table["variables"] if v["derivative"]]
    # FMI 2.0 / 3.0: calculated outputs, and states and derivatives that are not "exact"
    initial_unknowns = [v for v in table["variables"] if v["initial"] == "calculated"
                        and (v["causality"] == "output" or v["derivative"])]
    if table.get("initialUnknowns") == "omit":  # the defect of the test FMU reproducing it
        initial_unknowns = []
    lines.append("  <ModelStructure>")
    vr_of = {v["name"]: v["vr"] for v in table["variables"]}

    def refs(names, offset):
        return " ".join(map(str, sorted(vr_of[d] + offset for d in names)))

    def deps(v, offset):
        if v.get("initialDependencies") is None:
            return ""
        return _attr("dependencies", refs(v["initialDependencies"], offset))

    def out_deps(v, offset):
        d = v.get("dependencies", [])
        return "" if d is None else _attr("dependencies", refs(d, offset))

    if v2:  # indices are 1-based positions in ModelVariables; time is position 1
        lines.append("    <Outputs>")
        lines += [f'      <Unknown index="{v["vr"] + 1}"{out_deps(v, 1)}/>' for v in outputs]
        lines.append("    </Outputs>")
        if derivatives:
            lines.append("    <Derivatives>")
            lines += [f'      <Unknown index="{v["vr"] + 1}"/>' for v in derivatives]
            lines.append("    </Derivatives>")
        if initial_unknowns:
            lines.append("    <InitialUnknowns>")
            lines += [f'      <Unknown index="{v["vr"] + 1}"{deps(v, 1)}/>'
                      for v in initial_unknowns]
            lines.append("    </InitialUnknowns>")
    else:
        lines += [f'    <Output valueReference="{v["vr"]}"{out_deps(v, 0)}/>' for v in outputs]
        lines += [f'    <ContinuousStateDerivative valueReference="{v["vr"]}"/>'
                  for v in derivatives]
        lines += [f'    <InitialUnknown valueReference="{v["vr"]}"{deps(v, 0)}/>'
                  for v in initial_unknowns]
    lines.append("  </ModelStructure>")
    return lines


def build_description(table: dict, source_files: list[str]) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<fmiBuildDescription fmiVersion="3.0">',
             f"  <BuildConfiguration{_attr('modelIdentifier', table['modelIdentifier'])}>",
             '    <SourceFileSet language="C99">']
    lines += [f"      <SourceFile{_attr('name', f)}/>" for f in source_files]
    lines += ['      <PreprocessorDefinition name="_DEFAULT_SOURCE"/>', "    </SourceFileSet>", "    <Library name=\"m\"/>", "  </BuildConfiguration>",
              "</fmiBuildDescription>"]
    return "\n".join(lines) + "\n"


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def config_header(table: dict, token: str) -> str:
    """``config.h``: value references, start values and limits for the C glue."""
    n = len(table["variables"]) + 1
    out = ["/* Generated by runner/fmu/make/build.py from variables.json -- do not edit. */",
           "#ifndef LEGCOSIM_CONFIG_H", "#define LEGCOSIM_CONFIG_H", "",
           f"#define MODEL_IDENTIFIER_STRING {_c_string(table['modelIdentifier'])}",
           f"#define INSTANTIATION_TOKEN {_c_string(token)}",
           f"#define NUMBER_OF_VARIABLES {n}",
           f"#define MODEL_FEEDTHROUGH {1 if table.get('feedthrough') else 0}", "",
           *([f"#define MODEL_EXCHANGE 1", f"#define NUMBER_OF_STATES {len(table['states'])}",
              "#define FIRST_DERIVATIVE_VR "
              f"{next(v['vr'] for v in table['variables'] if v['name'] == 'der(' + table['states'][0] + ')')}", ""]
             if table.get("states") else []),
           "#define VR_time 0"]
    out += [f"#define VR_{v['cname']} {v['vr']}  /* {v['name']} ({v['causality']}) */"
            for v in table["variables"]]
    out += ["", "#define MODEL_VARIABLES { \\",
            '    {"time", CausalityIndependent, 0.0, -HUGE_VAL, HUGE_VAL, TypeReal}, \\']
    for v in table["variables"]:
        start = _fmt(v["start"]) if v["start"] is not None else "0.0"
        vmin = _fmt(v["min"]) if v["min"] is not None else "-HUGE_VAL"
        vmax = _fmt(v["max"]) if v["max"] is not None else "HUGE_VAL"
        out.append(f"    {{{_c_string(v['name'])}, {_C_CAUSALITY[v['causality']]}, {start}, "
                   f"{vmin}, {vmax}, {_C_TYPE[v['type']]}}}, \\")
    out += ["}", "", "#endif", ""]
    return "\n".join(out)


# ---- building -----------------------------------------------------------------------------

def _version(fmi_version) -> int:
    v = str(fmi_version).strip()
    if v in ("2", "2.0"):
        return 2
    if v in ("3", "3.0"):
        return 3
    raise FMUBuildError(f"fmi_version must be 2 or 3, got {fmi_version!r}")


def _platform_dir(version: int) -> str:
    import fmpy
    return fmpy.platform if version == 2 else fmpy.platform_tuple


def compile_library(sources: list[Path], include_dirs: list[Path], output: Path) -> None:
    """Compile C ``sources`` into the shared library ``output``; raise FMUBuildError."""
    cc = os.environ.get("CC", "gcc")
    # -ffp-contract=off: no fused multiply-add, so C repeats the Python blocks' IEEE-754
    # operations exactly (the plant/motor FMUs must match them to rounding)
    cmd = [cc, "-std=c99", "-D_DEFAULT_SOURCE", "-O2", "-ffp-contract=off", "-fPIC", "-shared",
           "-fvisibility=hidden", "-Wall"]
    for d in include_dirs:
        cmd += ["-I", str(d)]
    cmd += [str(s) for s in sources] + ["-o", str(output), "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise FMUBuildError(f"cannot run the C compiler {cc!r}: {e}") from None
    if res.returncode != 0:
        raise FMUBuildError(f"compiling {output.name} failed (exit {res.returncode}): "
                            + " ".join(cmd), res.stderr)


def fmu_names(src_dir: str | os.PathLike) -> list[str]:
    """The FMUs a source folder builds: the variants of its ``fmu.yaml``, else the folder."""
    src = Path(src_dir)
    if (src / "fmu.yaml").is_file():
        from .gen import variant_names
        return variant_names(src)
    return [src.name]


def build_fmu(src_dir: str | os.PathLike, out_dir: str | os.PathLike,
              fmi_version: int | str = 2, name: str | None = None) -> Path:
    """Build ``<out_dir>/<name>_fmi<2|3>.fmu`` from ``src_dir`` (``model.c`` +
    ``variables.json`` or ``fmu.yaml``, any private headers, and the headers of a ``common/``
    folder beside it) and the shared glue; return the path of the .fmu.
    ``name`` is one of :func:`fmu_names` (default: the first)."""
    import fmpy

    version = _version(fmi_version)
    src = Path(src_dir).resolve()
    model_c = src / "model.c"
    if not model_c.is_file():
        raise FMUBuildError(f"{model_c} not found")
    if (src / "fmu.yaml").is_file():
        from .gen import generate_table
        table = check_table(generate_table(src, name), src / "fmu.yaml", src.name)
    elif name not in (None, src.name):
        raise FMUBuildError(f"{src}: builds only the FMU {src.name!r}, not {name!r}")
    else:
        table = load_table(src)
    ident = table["modelIdentifier"]
    # headers the FMUs of one source root share: its common/ folder (tests/fmu_src/common;
    # the root fmus/ has the glue there, copied below)
    shared = src.parent / "common"
    shared = sorted(shared.glob("*.h")) if shared.resolve() != COMMON_DIR.resolve() else []
    token = instantiation_token(table, "".join(f.read_text() for f in [model_c, *shared]))
    wrapper = f"fmi{version}Functions.c"
    c_sources = ["model.c", "instance.c", wrapper]
    if table.get("states"):  # Model Exchange as well
        c_sources += ["exchange.c", f"fmi{version}ModelExchange.c"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fmu_path = out / f"{table['modelName']}_fmi{version}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"fmubuild_{ident}_") as tmp:
        tmpd = Path(tmp)
        gen = tmpd / "sources"
        gen.mkdir()
        (gen / "config.h").write_text(config_header(table, token))
        for f in sorted(src.iterdir()):  # model.c and any private headers / sources
            if f.is_file() and f.suffix in (".c", ".h"):
                shutil.copy2(f, gen / f.name)
        for f in shared:
            shutil.copy2(f, gen / f.name)
        for f in _GLUE + tuple(c_sources[2:]):
            shutil.copy2(COMMON_DIR / f, gen / f)
        for f in _HEADERS[version]:  # (copied into the FMU's sources with the glue)
            shutil.copy2(fmi_headers_dir() / f, gen / f)
        lib = tmpd / (ident + fmpy.sharedLibraryExtension)
        compile_library([gen / s for s in c_sources], [gen], lib)
        md = model_description(table, version, token, c_sources if version == 2 else None)
        entries = [("modelDescription.xml", md.encode())]
        entries.append((f"binaries/{_platform_dir(version)}/{lib.name}", lib.read_bytes()))
        if version == 3:
            entries.append(("sources/buildDescription.xml",
                            build_description(table, c_sources).encode()))
        for f in sorted(gen.iterdir()):
            entries.append((f"sources/{f.name}", f.read_bytes()))
        _write_fmu(entries, tmpd / fmu_path.name, fmu_path)
    return fmu_path


def _write_fmu(entries: list[tuple[str, bytes]], tmp_fmu: Path, fmu_path: Path) -> None:
    """Zip ``entries`` (name, data) reproducibly into ``tmp_fmu``, then move it to
    ``fmu_path`` (replaced atomically-ish: never half-written)."""
    with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries:
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    shutil.move(str(tmp_fmu), fmu_path)


def fmu_sources(root: str | os.PathLike | None = None) -> list[Path]:
    """The FMU source folders (those with a ``variables.json`` or ``fmu.yaml``) under
    ``root`` (``fmus/``)."""
    base = Path(root) if root is not None else FMUS_DIR
    return sorted(d for d in base.iterdir()
                  if d.is_dir() and d.name not in ("common", "build")
                  and ((d / "variables.json").is_file() or (d / "fmu.yaml").is_file()))


def build_all(out_dir: str | os.PathLike | None = None,
              src_root: str | os.PathLike | None = None,
              versions: tuple[int, ...] = (2, 3)) -> list[Path]:
    """Build every FMU under ``src_root`` (default: the shipped ``legcosim.fmus`` sources) for
    FMI 2.0 and 3.0 into ``out_dir`` (default ``DEFAULT_OUT_DIR``); return the .fmu paths."""
    out = Path(out_dir) if out_dir is not None else default_out_dir()
    return [build_fmu(d, out, v, n) for d in fmu_sources(src_root) for n in fmu_names(d)
            for v in versions]
