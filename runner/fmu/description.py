"""The FMU's modelDescription.xml: read, validated and checked once per file version.

Validation and model descriptions are cached per file version: a diagram with eleven instances
of one motor FMU reads and validates it once (the key changes when the file is rebuilt).
Besides fmpy's schema and rules (``validate: true``), value references that FMI forbids to
share are checked whatever ``validate`` says: in FMI 3.0 every variable has its own (aliases
are ``<Alias>`` elements of one variable), and in FMI 2.0 an alias set may have at most one
start value and may not join an input and an output.
"""
from __future__ import annotations

import contextlib
import contextvars
import zipfile
from pathlib import Path

from legcosim.blocks.base import BlockError

from .archive import archive_names, check_binary, file_key
from .errors import one_line
from .interface import interface

__all__ = ["load", "model_description", "validation", "md_error", "structure_problems",
           "simulation_problems", "strict_fmus", "STRICT"]

# `legcosim run/validate --strict`: every fmu block built meanwhile is strict
STRICT: contextvars.ContextVar = contextvars.ContextVar("legcosim_fmu_strict", default=False)


@contextlib.contextmanager
def strict_fmus(on: bool = True):
    """While inside, every ``fmu`` block built is ``strict`` (``--strict``)."""
    token = STRICT.set(bool(on) or STRICT.get())
    try:
        yield
    finally:
        STRICT.reset(token)

_MD_CACHE: dict = {}
_VALID_CACHE: dict = {}
_STRUCT_CACHE: dict = {}
_SIM_CACHE: dict = {}
_WARNED: set = set()


def simulation_problems(path: Path) -> list:
    """The problems of the model description that ``fmpy.simulate_fmu`` itself refuses: its
    reader's validation (the schema and the variables' rules), without the checks of the
    model structure and of the variable names that only ``fmpy validate`` makes."""
    key = file_key(path)
    if key not in _SIM_CACHE:
        from fmpy import read_model_description
        from fmpy.model_description import ValidationError
        try:
            read_model_description(str(path), validate=True)
            _SIM_CACHE[key] = []
        except ValidationError as e:
            _SIM_CACHE[key] = list(e.problems) or [str(e)]
        except Exception as e:  # noqa: BLE001 - any other reader failure
            _SIM_CACHE[key] = [f"{type(e).__name__}: {e}"]
    return _SIM_CACHE[key]


def _tolerated(path: Path, problems: list) -> None:
    """One warning line per FMU file (version) for defects fmpy's simulation tolerates."""
    import warnings

    from .errors import FMUWarning

    key = file_key(path)
    if key in _WARNED:
        return
    _WARNED.add(key)
    shown = "; ".join(one_line(p, 300) for p in problems[:3])
    more = f"; ... and {len(problems) - 3} more" if len(problems) > 3 else ""
    warnings.warn(FMUWarning(f"FMU '{path}': modelDescription.xml: {shown}{more} (a defect "
                             "fmpy's simulation tolerates: running it; 'strict: true' "
                             "refuses it)"), stacklevel=3)


def validation(path: Path) -> list:
    key = file_key(path)
    if key not in _VALID_CACHE:
        from fmpy.validation import validate_fmu
        _VALID_CACHE[key] = list(validate_fmu(str(path)))
    return _VALID_CACHE[key]


def model_description(path: Path):
    """The parsed model description (shared, read-only)."""
    key = file_key(path)
    if key not in _MD_CACHE:
        from fmpy import read_model_description
        _MD_CACHE[key] = read_model_description(str(path), validate=False)
    return _MD_CACHE[key]


def md_error(path: Path, e: Exception) -> BlockError:
    """A one-line BlockError for a model description fmpy cannot read."""
    if type(e).__name__ == "XMLSyntaxError":
        what = f"is not well-formed XML: {e}"
    else:
        problems = []
        try:
            problems = validation(path)  # the schema usually names the element and line
        except Exception:  # noqa: BLE001 - fall back to the reader's error
            pass
        if problems and problems != [str(e)]:
            what = "is not valid: " + "; ".join(problems[:3])
        elif isinstance(e, (KeyError, IndexError)):
            what = f"refers to a variable that does not exist ({type(e).__name__}: {e})"
        else:
            what = f"cannot be read ({type(e).__name__}: {e})"
    return BlockError(one_line(f"FMU '{path}': modelDescription.xml {what}", 600), "path")


def _element_problems(path: Path) -> list[str]:
    """Variables fmpy's reader would drop or mix up without validation: every element of
    ModelVariables needs a name (fmpy silently skips a nameless FMI 3.0 variable), an
    integer valueReference, and names are unique."""
    from lxml import etree
    with zipfile.ZipFile(path) as zf:
        data = zf.read("modelDescription.xml")
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    mv = etree.fromstring(data, parser).find("ModelVariables")
    out: list[str] = []
    seen: dict = {}
    for el in mv if mv is not None else ():
        if not isinstance(el.tag, str):  # a comment
            continue
        name, line = el.get("name"), el.sourceline
        if not name:
            out.append(f"a {el.tag} element (line {line}) has no name")
            continue
        vr = el.get("valueReference")
        if vr is None or not vr.strip().isdigit():
            out.append(f"variable '{name}' (line {line}) has no valid valueReference")
        if name in seen:
            out.append(f"the variable name '{name}' is used twice (lines {seen[name]} and "
                       f"{line})")
        seen.setdefault(name, line)
    return out


def structure_problems(path: Path, md) -> list[str]:
    key = file_key(path)
    if key not in _STRUCT_CACHE:
        try:
            problems = _element_problems(path)
        except Exception as e:  # noqa: BLE001 - fmpy read it, so this should not happen
            problems = [f"{type(e).__name__}: {e}"]
        _STRUCT_CACHE[key] = problems + _value_reference_problems(md)
    return _STRUCT_CACHE[key]


_BASE_TYPE = {"Integer": "Integer", "Enumeration": "Integer"}


def _value_reference_problems(md) -> list[str]:
    """Value references that may not be shared (checked whatever ``validate`` says).

    FMI 3.0: every variable has its own value reference (aliases are <Alias> elements).
    FMI 2.0: variables of one base type that share a value reference are aliases of one
    value; at most one of them may have a start value (FMI 2.0, ScalarVariable), and for a
    co-simulation block an input must not be the same storage as an output.
    """
    sets: dict = {}
    v3 = not md.fmiVersion.startswith("2.")
    for v in md.modelVariables:
        if getattr(v, "alias", None) is not None:  # an FMI 3.0 <Alias>: the same variable
            continue
        base = "any" if v3 else _BASE_TYPE.get(v.type, v.type)
        sets.setdefault((base, v.valueReference), []).append(v)
    out = []
    for (_base, vr), vs in sets.items():
        if len(vs) < 2:
            continue
        names = " and ".join(f"'{v.name}' ({v.causality})" for v in vs[:3])
        if v3:
            out.append(f"variables {names} share value reference {vr} (FMI 3.0 value "
                       "references must be unique)")
        elif sum(v.start is not None for v in vs) > 1:
            out.append(f"variables {names} share value reference {vr} and more than one of "
                       "them has a start value")
        elif {"input", "output"} <= {v.causality for v in vs}:
            out.append(f"variables {names} share value reference {vr}: an input cannot be "
                       "the same value as an output")
    return out


def load(path: Path, validate: bool = True, fmi_type: str | None = None,
         strict: bool = False):
    """``(model description, FMI major version)`` of the FMU file ``path`` after every check
    that needs no instance: a safe archive, a readable and (if ``validate``) valid model
    description (a defect that ``fmpy.simulate_fmu`` tolerates, such as an incomplete
    ``ModelStructure/InitialUnknowns``, is one :class:`.errors.FMUWarning` per file unless
    ``strict``), unique value references, the interface ``fmi_type`` asks for (co-simulation,
    or model exchange: :func:`.interface.interface`), no Clock variables (they need Event
    Mode), FMI 2.0 or 3.0 and a binary for this platform. Raises a one-line BlockError naming
    ``path`` otherwise."""
    names = archive_names(path)  # before anything reads (or later extracts) the archive
    try:
        md = model_description(path)
    except Exception as e:  # noqa: BLE001 - any reader failure is a bad file
        raise md_error(path, e) from None
    if validate:
        try:
            problems = validation(path)
        except Exception as e:  # noqa: BLE001
            problems = [f"{type(e).__name__}: {e}"]
        fatal = simulation_problems(path) if problems and not strict else problems
        if problems and not fatal:
            _tolerated(path, problems)
        elif problems:
            shown = "; ".join(one_line(p, 300) for p in problems[:5])
            more = f"; ... and {len(problems) - 5} more" if len(problems) > 5 else ""
            raise BlockError(f"FMU '{path}' is not valid: {shown}{more}", "path")
    problems = structure_problems(path, md)
    if problems:
        raise BlockError(f"FMU '{path}': modelDescription.xml is not valid: "
                         f"{'; '.join(problems[:3])}", "path")
    iface = interface(md, path, fmi_type)
    clocks = [v.name for v in md.modelVariables if v.type == "Clock" and v.alias is None]
    if clocks:
        shown = ", ".join(f"'{c}'" for c in clocks[:3]) + (" ..." if len(clocks) > 3 else "")
        raise BlockError(f"FMU '{path}' has Clock variables ({shown}): clocks need Event Mode "
                         "(FMI 3.0: an FMU with clocks must be instantiated with eventModeUsed "
                         "= true), which the fmu block does not run", "path")
    if md.fmiVersion == "2.0":
        version = 2
    elif md.fmiVersion.startswith("3."):
        version = 3
    else:
        raise BlockError(f"FMU '{path}': FMI {md.fmiVersion} is not supported "
                         "(only 2.0 and 3.0)", "path")
    check_binary(path, names, version, getattr(md, iface).modelIdentifier)
    return md, version
