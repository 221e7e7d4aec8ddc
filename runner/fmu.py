"""The ``fmu`` block: an FMI 2.0 or 3.0 co-simulation FMU as a legcosim block.

Ports come from ``modelDescription.xml``: every ``causality="input"`` / ``"output"`` variable
of type Real (FMI 2.0) or Float64 (FMI 3.0) becomes a port of width 1 with the variable's
unit, except that scalar variables named ``q[1]``, ``q[2]``, ... ``q[n]`` (flat names, indices
1..n) are gathered into one port ``q`` of width n. ``inputs`` / ``outputs`` restrict and order
the ports.

Timing (co-simulation with zero-order hold): ``setup`` instantiates and initialises the FMU at
t = 0 and reads the initial outputs; ``outputs(t)`` returns the outputs read after the last
step, so the block is ``stateful`` (it breaks algebraic loops); ``update(t, *u)`` sets the
inputs, calls ``doStep(t, dt)`` and reads the outputs at t + dt. An FMU status worse than
warning raises :class:`FMUError` naming the FMI function, with the FMU's log messages.

Initial outputs that read inputs ("start on the reference"): an input that some output's
``ModelStructure/InitialUnknowns`` entry lists in its ``dependencies`` is an input the initial
outputs depend on. Its port is then declared ``feedthrough=True`` (the scheduler orders the
block after that input's driver), ``setup`` stops *in* initialization mode, and the first
``outputs(t, *u)`` call sets those inputs (FMI allows setting inputs in Initialization Mode),
calls ``exitInitializationMode`` and reads the initial outputs. The other inputs are not set
then (at t = 0 they may not be computed yet); they are set before every ``doStep``. FMUs
without such dependencies (no ``dependencies`` attribute, or one naming no input) are
initialised completely in ``setup``, as before.

Parameters (``parameters:`` or direct keywords) are set before initialisation, by name, with
the variable's type; a Python bool given to a Float64 parameter is passed as 1.0 / 0.0 (the
FMUs built by ``runner.fmubuild`` are Float64-only and encode a block's bool parameter as a
0/1 code, so a params group with ``dob: true`` serves the block and its FMU alike).

Per-step cost: ``update`` makes three foreign calls (set inputs, doStep, get outputs) through
unprototyped ctypes function pointers with prebuilt arguments; ``bench/fmu_muscle.py``
measures it against the bare calls.

Faults (a faulty FMU stops a run cleanly; nothing is lost). Problems of the *file* are found
when the block is built (the diagram is refused at load, pointing at ``path:``): an archive that
is not a zip, a zip entry that would land outside the extraction folder (an absolute path, a
drive letter, a backslash or a ``..`` component: checked here, before anything is extracted,
because ``fmpy.extract`` lets ``..`` through and relies on :mod:`zipfile` silently rewriting
it), an archive that would unpack to more than ``MAX_UNPACKED_BYTES``, a modelDescription.xml
that is not well-formed or not valid (fmpy's schema and rules; and, whatever ``validate``
says, value references that FMI forbids to share: any duplicate in FMI 3.0, and in FMI 2.0 an
alias set with two start values or with an input and an output), and a missing binary for
this platform. Problems of the *run* raise :class:`FMUError` (a :class:`BlockError`) from
``setup``, ``outputs`` or ``update``, which the master reports with the block and the time:
a binary that does not load (the working directory, which fmpy changes while loading, is
restored), a status worse than warning, and a non-finite output (NaN or Inf). A non-finite
output read after ``doStep(t, dt)`` is raised by the next ``outputs(t + dt)`` call, so the run
fails at the time the value belongs to, with the traces up to the step before. Messages are
one line; the FMU's last log messages are appended. After Error the FMU is not terminated
but freed; after Fatal no FMI function is called any more (FMI 2.0 / 3.0: the instance is
irreparably corrupted), so the instance is left allocated. The extraction folder is removed
by ``close`` (and by a ``setup`` that fails).

FMU log messages are collected (``self.log``: ``(status, category, message)`` tuples), never
printed. FMI 2.0 loggers are variadic; fmpy's native logger proxy formats them, and this
module registers one dispatcher for all its instances, routing each message by the
``componentEnvironment`` it gives the instance. The proxy keeps a single process-wide
pointer to the last logger registered with ``fmpy.logging.addLoggerProxy``; the dispatcher
lives as long as the process and is re-registered at every ``setup``/``reset``. (Code that
registers its own logger there and lets it be garbage-collected leaves that pointer dangling
-- an fmpy limitation; keep such loggers alive.)
"""
from __future__ import annotations

import collections
import ctypes
import difflib
import itertools
import logging
import math
import operator
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from legcosim.blocks.base import REQUIRED, Block, BlockError, Param, Port

__all__ = ["FMUBlock", "FMUError", "MAX_UNPACKED_BYTES"]

# an FMU that would unpack to more than this is refused (a zip bomb, or not an FMU)
MAX_UNPACKED_BYTES = 4 * 2**30

_pylog = logging.getLogger("legcosim.fmu")
_concatenate = np.concatenate
_sum = sum

_FLOAT_TYPES = {"Real", "Float64"}
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


class FMUError(BlockError):
    """An FMU call failed. ``function`` is the FMI function, ``status`` its return code and
    ``messages`` the FMU's log messages (``(status, category, message)``)."""

    def __init__(self, message: str, function: str | None = None, status: int | None = None,
                 messages: tuple = (), param: str | None = None):
        super().__init__(message, param)
        self.function = function
        self.status = status
        self.messages = tuple(messages)


# ---- FMI 2.0 logging: one native callback for all instances ------------------------------

_LOGS: dict[int, collections.deque] = {}
_ENV_IDS = itertools.count(1)


def _decode(b) -> str:
    if b is None:
        return ""
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)


def _fmi2_log(env, instance_name, status, category, message):  # pragma: no cover - C callback
    try:
        rec = (int(status), _decode(category), _decode(message))
        q = _LOGS.get(env or 0)
        if q is not None:
            q.append(rec)
        else:
            _pylog.log(logging.ERROR if rec[0] >= 3 else logging.INFO, "%s: [%s] %s",
                       _decode(instance_name), _STATUS[rec[0]] if rec[0] < 6 else rec[0], rec[2])
    except Exception:  # never raise into C
        pass


_fmi2_callbacks_types = None


def _fmi2_callbacks(env_id: int):
    """A fresh fmi2CallbackFunctions struct routing log messages to ``_LOGS[env_id]``."""
    global _fmi2_callbacks_types
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    if _fmi2_callbacks_types is None:  # keep the C thunks alive for the process lifetime
        _fmi2_callbacks_types = (fmi2CallbackLoggerTYPE(_fmi2_log),
                                 fmi2CallbackAllocateMemoryTYPE(calloc),
                                 fmi2CallbackFreeMemoryTYPE(free))
    cb = fmi2CallbackFunctions()
    cb.logger, cb.allocateMemory, cb.freeMemory = _fmi2_callbacks_types
    cb.componentEnvironment = env_id
    try:
        from fmpy.logging import addLoggerProxy
        # formats the variadic message natively and (re)points the proxy at our dispatcher
        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # no proxy on this platform: messages arrive unformatted
        pass
    return cb


# ---- helpers ------------------------------------------------------------------------------

# Validation and model descriptions, cached per file version: a diagram with eleven instances
# of one motor FMU reads and validates it once. The key changes when the file is rebuilt.
_MD_CACHE: dict = {}
_VALID_CACHE: dict = {}


def _file_key(path: Path) -> tuple:
    st = path.stat()
    return (str(path.resolve()), st.st_mtime_ns, st.st_size)


def _validation(path: Path) -> list:
    key = _file_key(path)
    if key not in _VALID_CACHE:
        from fmpy.validation import validate_fmu
        _VALID_CACHE[key] = list(validate_fmu(str(path)))
    return _VALID_CACHE[key]


def _model_description(path: Path):
    """The parsed model description (shared, read-only)."""
    key = _file_key(path)
    if key not in _MD_CACHE:
        from fmpy import read_model_description
        _MD_CACHE[key] = read_model_description(str(path), validate=False)
    return _MD_CACHE[key]


def _one_line(text, limit: int = 400) -> str:
    t = " ".join(str(text).split())
    return t if len(t) <= limit else t[:limit - 3] + "..."


_ARCHIVE_CACHE: dict = {}
_DRIVE = re.compile(r"^[A-Za-z]:")


def _unsafe_entry(name: str) -> str | None:
    """Why extracting the zip entry ``name`` could write outside the target folder."""
    if "\x00" in name:
        return "contains a NUL character"
    if "\\" in name:
        return "contains a backslash (a path separator on Windows)"
    if name.startswith("/"):
        return "is an absolute path"
    if _DRIVE.match(name) or ":" in name:
        return "contains a drive letter or a colon"
    if ".." in name.split("/"):
        return "climbs out of the folder with '..'"
    return None


def _archive(path: Path) -> frozenset:
    """The entry names of the FMU archive ``path``, after checking that it is a zip whose
    entries all stay inside the folder it is extracted to; raise BlockError otherwise."""
    key = _file_key(path)
    if key in _ARCHIVE_CACHE:
        return _ARCHIVE_CACHE[key]
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError) as e:
        raise BlockError(f"FMU '{path}' is not an FMU: cannot open it as a zip archive "
                         f"({_one_line(e)})", "path") from None
    total = 0
    for info in infos:
        why = _unsafe_entry(info.orig_filename)
        if why is not None:
            raise BlockError(f"FMU '{path}' is refused: its zip entry "
                             f"{info.orig_filename!r} {why} and could be written outside the "
                             "extraction folder", "path")
        total += info.file_size
    if total > MAX_UNPACKED_BYTES:
        raise BlockError(f"FMU '{path}' is refused: it would unpack to {total / 2**30:.1f} GiB "
                         f"(more than {MAX_UNPACKED_BYTES / 2**30:g} GiB)", "path")
    names = frozenset(i.filename for i in infos)
    _ARCHIVE_CACHE[key] = names
    return names


def _library_entry(fmi_version: int, model_identifier: str) -> str:
    """The archive name of the shared library fmpy loads on this platform."""
    import fmpy
    plat = fmpy.platform if fmi_version == 2 else fmpy.platform_tuple
    return f"binaries/{plat}/{model_identifier}{fmpy.sharedLibraryExtension}"


def _check_binary(path: Path, names: frozenset, fmi_version: int, ident: str) -> None:
    entry = _library_entry(fmi_version, ident)
    if entry in names:
        return
    plats = sorted({n.split("/")[1] for n in names
                    if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]})
    has = f"binaries for {', '.join(plats)}" if plats else "no binaries"
    src = any(n.startswith("sources/") and n.endswith(".c") for n in names)
    raise BlockError(f"FMU '{path}' has no binary for this platform ({entry} is missing; the "
                     f"FMU has {has}{'; it ships C sources: rebuild it here' if src else ''})",
                     "path")


def _md_error(path: Path, e: Exception) -> BlockError:
    """A one-line BlockError for a model description fmpy cannot read."""
    if type(e).__name__ == "XMLSyntaxError":
        what = f"is not well-formed XML: {e}"
    else:
        problems = []
        try:
            problems = _validation(path)  # the schema usually names the element and line
        except Exception:  # noqa: BLE001 - fall back to the reader's error
            pass
        if problems and problems != [str(e)]:
            what = "is not valid: " + "; ".join(problems[:3])
        elif isinstance(e, (KeyError, IndexError)):
            what = f"refers to a variable that does not exist ({type(e).__name__}: {e})"
        else:
            what = f"cannot be read ({type(e).__name__}: {e})"
    return BlockError(_one_line(f"FMU '{path}': modelDescription.xml {what}", 600), "path")


_STRUCT_CACHE: dict = {}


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


def _structure_problems(path: Path, md) -> list[str]:
    key = _file_key(path)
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


def _unit(v) -> str:
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return ""


def _group(variables: list) -> list[tuple[str, list]]:
    """Ordered (port name, [variables]) with ``q[1..n]`` gathered into ``q``."""
    groups: dict[str, list] = {}
    order: list[str] = []
    for v in variables:
        m = _INDEXED.match(v.name)
        key = m.group(1) if m else v.name
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append(v)
    out = []
    for key in order:
        vs = groups[key]
        m = [_INDEXED.match(v.name) for v in vs]
        if all(m) and sorted(int(x.group(2)) for x in m) == list(range(1, len(vs) + 1)):
            vs = sorted(vs, key=lambda v: int(_INDEXED.match(v.name).group(2)))
            out.append((key, vs))
        else:  # not a clean 1..n array: one port per variable, full names
            out.extend((v.name, [v]) for v in vs)
    return out


def _did_you_mean(name: str, candidates) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=3)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def _select(groups: list[tuple[str, list]], wanted, what: str) -> list[tuple[str, list]]:
    if wanted is None:
        return groups
    if isinstance(wanted, str) or not all(isinstance(w, str) for w in wanted):
        raise BlockError(f"'{what}' must be a list of port names", what)
    by_name = dict(groups)
    out = []
    for w in wanted:
        if w not in by_name:
            raise BlockError(f"the FMU has no {what[:-1]} '{w}'{_did_you_mean(w, by_name)}; "
                             f"available: {', '.join(by_name) or 'none'}", what)
        out.append((w, by_name[w]))
    if len({w for w in wanted}) != len(wanted):
        raise BlockError(f"'{what}' lists a port twice", what)
    return out


# ---- the block ----------------------------------------------------------------------------

class FMUBlock(Block):
    """A co-simulation FMU (FMI 2.0 or 3.0) stepped with the block's sample period.

    Equations: those of the FMU. The block itself implements the zero-order-hold master
    protocol: y(t_k) are the outputs read after ``doStep(t_{k-1}, dt)`` (after initialisation
    for k = 0), and the inputs u(t_k) are held over [t_k, t_k + dt].
    """

    type_name = "fmu"
    kind = "stateful"
    params = (
        Param("path", REQUIRED, doc="the .fmu file", kind="path"),
        Param("parameters", None, doc="mapping name -> value, set before initialisation "
              "(a list value sets a q[1..n] group)", kind="any"),
        Param("inputs", None, doc="input port names to use, in order (default: all)",
              kind="any"),
        Param("outputs", None, doc="output port names to use, in order (default: all)",
              kind="any"),
        Param("validate", True, doc="validate the FMU with fmpy first", kind="bool"),
        Param("logging", False, doc="switch on the FMU's debug logging (messages are "
              "collected in .log)", kind="bool"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values: Any):
        # keyword arguments that are not block parameters are FMU parameters
        own = {p.name for p in self.param_specs()}
        direct = {k: values.pop(k) for k in list(values) if k not in own}
        super().__init__(name, dt, **values)
        # the parameters 'inputs'/'outputs' must not shadow the methods of the same names
        self.input_names = self.__dict__.pop("inputs")
        self.output_names = self.__dict__.pop("outputs")
        path = Path(self.path)
        if not path.is_file():
            raise BlockError(f"FMU file '{self.path}' not found (this checkout's FMUs are "
                             "built by `legcosim build-fmus` or `make fmus`)", "path")
        names = _archive(path)  # before anything reads (or later extracts) the archive
        try:
            md = _model_description(path)
        except Exception as e:  # noqa: BLE001 - any reader failure is a bad file
            raise _md_error(path, e) from None
        if self.validate:
            try:
                problems = _validation(path)
            except Exception as e:  # noqa: BLE001
                problems = [f"{type(e).__name__}: {e}"]
            if problems:
                shown = "; ".join(_one_line(p, 300) for p in problems[:5])
                more = f"; ... and {len(problems) - 5} more" if len(problems) > 5 else ""
                raise BlockError(f"FMU '{self.path}' is not valid: {shown}{more}", "path")
        problems = _structure_problems(path, md)
        if problems:
            raise BlockError(f"FMU '{self.path}': modelDescription.xml is not valid: "
                             f"{'; '.join(problems[:3])}", "path")
        if md.coSimulation is None:
            raise BlockError(f"FMU '{self.path}' does not support co-simulation", "path")
        if md.fmiVersion == "2.0":
            self.fmi_version = 2
        elif md.fmiVersion.startswith("3."):
            self.fmi_version = 3
        else:
            raise BlockError(f"FMU '{self.path}': FMI {md.fmiVersion} is not supported "
                             "(only 2.0 and 3.0)", "path")
        _check_binary(path, names, self.fmi_version, md.coSimulation.modelIdentifier)
        self.model_description = md
        self._path = path

        def ports(causality, what):
            vs = [v for v in md.modelVariables if v.causality == causality
                  and v.type in _FLOAT_TYPES]
            groups = _select(_group(vs), getattr(self, what[:-1] + "_names"), what)
            for pname, group in groups:
                for v in group:
                    if v.dimensions:
                        raise BlockError(f"{what[:-1]} '{v.name}' is an array variable; "
                                         "array variables are not supported", what)
            return groups

        self._in_groups = ports("input", "inputs")
        self._out_groups = ports("output", "outputs")
        # inputs that the initial outputs read (InitialUnknowns dependencies)
        init_deps = set()
        for unk in md.initialUnknowns:
            for dv in unk.dependencies or ():
                if dv.causality == "input":
                    init_deps.add(dv.valueReference)
        self._init_in = [i for i, (_n, g) in enumerate(self._in_groups)
                         if any(x.valueReference in init_deps for x in g)]
        self.in_ports = tuple(Port(n, len(g), _unit(g[0]), g[0].description or "",
                                   feedthrough=i in self._init_in)
                              for i, (n, g) in enumerate(self._in_groups))
        self.out_ports = tuple(Port(n, len(g), _unit(g[0]), g[0].description or "")
                               for n, g in self._out_groups)
        if self.parameters is not None and not isinstance(self.parameters, dict):
            raise BlockError("'parameters' must be a mapping name -> value", "parameters")
        both = set(direct) & set(self.parameters or {})
        if both:
            k = sorted(both)[0]
            raise BlockError(f"FMU parameter '{k}' is given twice (directly and in "
                             "'parameters')", k)
        self._param_plan = self._plan_parameters(md, self.parameters or {}, "parameters")
        self._param_plan += self._plan_parameters(md, direct, None)

        self._slave = None
        self._unzipdir: str | None = None
        self._env_id = 0
        self._failed = False    # an FMI call returned Error/Fatal: no terminate, no stepping
        self._fatal = False     # Fatal: no FMI call at all any more (not even freeInstance)
        self._initialized = False
        self._pending = False   # outputs() has work first: finish initialization, or raise
        self._in_init = False   # in initialization mode until the first outputs() call
        self._bad: FMUError | None = None  # a non-finite output, raised by the next outputs()
        self._abandoned = None  # the instance left alone after a Fatal status
        self.log: collections.deque = collections.deque(maxlen=200)
        self._y: tuple = ()

    # -- parameters -------------------------------------------------------------------------
    @staticmethod
    def _plan_parameters(md, parameters: dict, where: str | None
                         ) -> list[tuple[str, list[int], list, str]]:
        """[(type, value references, values, param)] for ``parameters``; errors name ``where``
        (or the parameter itself when it was given directly)."""
        settable = [v for v in md.modelVariables
                    if v.causality in ("parameter", "structuralParameter")]
        by_name = {v.name: v for v in settable}
        groups = dict(_group(settable))
        others = {v.name: v for v in md.modelVariables}
        plan = []
        for key, value in parameters.items():
            if not isinstance(key, str):
                raise BlockError(f"parameter name {key!r} must be a string", where or key)
            if key in by_name and not isinstance(value, (list, tuple, np.ndarray)):
                vs, vals = [by_name[key]], [value]
            elif key in groups:
                vs = groups[key]
                vals = list(np.asarray(value).reshape(-1)) if not (
                    len(vs) == 1 and np.ndim(value) == 0) else [value]
                if len(vals) != len(vs):
                    raise BlockError(f"parameter '{key}' has {len(vs)} elements, got "
                                     f"{len(vals)} values", where or key)
            elif key in others:
                raise BlockError(f"'{key}' is not a parameter of the FMU (causality "
                                 f"{others[key].causality})", where or key)
            else:
                names = list(groups) + list(by_name)
                if where is None:  # given directly: it may be a mistyped block parameter
                    names += [p.name for p in FMUBlock.params]
                raise BlockError(f"the FMU has no parameter '{key}'"
                                 f"{_did_you_mean(key, names)}; FMU parameters: "
                                 f"{', '.join(groups) or 'none'}", where or key)
            types = {v.type for v in vs}
            if len(types) != 1:
                raise BlockError(f"parameter '{key}' mixes types {sorted(types)}", where or key)
            vtype = types.pop()
            conv = []
            for v, x in zip(vs, vals):
                if vtype in _FLOAT_TYPES or vtype == "Float32":
                    # a bool is accepted as 1.0 / 0.0: FMUs built from variables.json are
                    # Float64-only and encode a Python block's bool parameter as a 0/1 code
                    ok = isinstance(x, (int, float, np.floating, np.integer, np.bool_))
                    conv.append(float(x) if ok else None)
                elif vtype in ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                               "Int64", "UInt64", "Enumeration"):
                    ok = isinstance(x, (int, np.integer)) and not isinstance(x, bool)
                    conv.append(int(x) if ok else None)
                elif vtype == "Boolean":
                    ok = isinstance(x, (bool, np.bool_))
                    conv.append(bool(x) if ok else None)
                elif vtype == "String":
                    ok = isinstance(x, str)
                    conv.append(x if ok else None)
                else:
                    raise BlockError(f"parameter '{key}' has unsupported type {vtype}",
                                     where or key)
                if not ok:
                    raise BlockError(f"parameter '{key}' ({vtype}) cannot be set to {x!r}",
                                     where or key)
            plan.append((vtype, [v.valueReference for v in vs], conv, where or key))
        return plan

    # -- FMU life cycle ---------------------------------------------------------------------
    def _messages(self, n: int = 4) -> str:
        recent = list(self.log)[-n:]
        if not recent:
            return ""
        return "; FMU log: " + " | ".join(
            f"[{_STATUS[s] if 0 <= s < 6 else s}] {_one_line(msg, 300)}"
            for s, _c, msg in recent)

    def _fail(self, function: str, status: int | None, param: str | None = None,
              detail: str = "") -> FMUError:
        if status is None or status >= 3:
            self._failed = True
        if status is not None and status >= 4:
            self._fatal = True
        label = _STATUS[status] if status is not None and 0 <= status < 6 else status
        msg = (f"FMU block '{self.name}' ({self._path.name}): {function} "
               f"returned {label}{detail}{self._messages()}")
        return FMUError(msg, function, status, tuple(self.log), param)

    def _call(self, function: str, fn, *args, param: str | None = None):
        """Call a high-level fmpy method; turn FMI failures into FMUError."""
        from fmpy.fmi1 import FMICallException
        try:
            return fn(*args)
        except FMICallException as e:
            raise self._fail(e.function, e.status, param) from None
        except FMUError:
            raise
        except Exception as e:
            raise self._fail(function, None, param, f" ({e})") from None

    def _error(self, what: str, function: str = "setup") -> FMUError:
        return FMUError(f"FMU block '{self.name}' ({self._path.name}): {_one_line(what, 600)}",
                        function)

    def _extract(self) -> str:
        """Extract the FMU into a fresh temporary folder (after checking the archive again:
        the file may have changed since the block was built) and return the folder."""
        try:
            names = _archive(self._path)
            _check_binary(self._path, names, self.fmi_version,
                          self.model_description.coSimulation.modelIdentifier)
        except BlockError as e:
            raise self._error(str(e)) from None
        except OSError as e:  # the file went away
            raise self._error(f"cannot read the FMU: {e}") from None
        folder = tempfile.mkdtemp(prefix="legcosim_fmu_")
        try:
            with zipfile.ZipFile(self._path) as zf:
                zf.extractall(folder)
        except Exception as e:  # noqa: BLE001 - a corrupt member, a full disk, ...
            shutil.rmtree(folder, ignore_errors=True)
            raise self._error(f"cannot extract the FMU: {type(e).__name__}: {e}") from None
        except BaseException:  # Ctrl-C / SIGTERM while extracting: no folder left behind
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return folder

    def setup(self) -> None:
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave
        if self._slave is not None or self._unzipdir:  # set up before: start afresh
            self.close()
        self._failed = self._fatal = False
        self._bad = None
        self.log.clear()
        md = self.model_description
        self._unzipdir = self._extract()
        kw = dict(guid=md.guid, unzipDirectory=self._unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=self.name or md.coSimulation.modelIdentifier)
        slave = None
        try:
            cwd = os.getcwd()
        except OSError:  # already gone (someone else's failed load): nothing to restore
            cwd = None
        try:
            # fmpy changes the working directory to the binary's folder while loading it and
            # does not change it back when loading fails: restore it in any case
            try:
                slave = (FMU2Slave if self.fmi_version == 2 else FMU3Slave)(**kw)
            except Exception as e:  # noqa: BLE001 - missing or unloadable binary
                lib = _library_entry(self.fmi_version, md.coSimulation.modelIdentifier)
                text = str(e).replace(self._unzipdir + os.sep, "")
                text = text.replace(f"Failed to load shared library {lib}. ", "").replace(
                    f"{lib}: ", "").replace(f"Cannot find shared library {lib}.", "missing")
                raise self._error(f"cannot load the binary {lib}: {text}") from None
            finally:
                if cwd is not None:
                    os.chdir(cwd)
            if self.fmi_version == 2:
                self._env_id = next(_ENV_IDS)
                _LOGS[self._env_id] = self.log
                self._callbacks = _fmi2_callbacks(self._env_id)
                self._call("fmi2Instantiate", lambda: slave.instantiate(
                    callbacks=self._callbacks, loggingOn=self.logging))
            else:
                log = self.log

                def log_message(env, status, category, message, _log=log):
                    try:
                        _log.append((int(status), _decode(category), _decode(message)))
                    except Exception:  # never raise into C
                        pass

                self._call("fmi3InstantiateCoSimulation",
                           lambda: slave.instantiate(loggingOn=self.logging,
                                                     logMessage=log_message))
        except BaseException:  # no instance: unload the library, remove the files
            if slave is not None:
                try:
                    slave.freeLibrary()
                except Exception:  # noqa: BLE001
                    pass
            self._cleanup_files()
            raise
        self._slave = slave
        self._bind()
        try:
            self._initialize()
        except BaseException:
            self.close()
            raise

    def _bind(self) -> None:
        """Cache the raw ctypes functions and the value-reference/value buffers."""
        s = self._slave
        v = self.fmi_version
        comp = s.component
        self._comp = comp.value if isinstance(comp, ctypes.c_void_p) else comp
        in_vr = [x.valueReference for _n, g in self._in_groups for x in g]
        out_vr = [x.valueReference for _n, g in self._out_groups for x in g]
        self._nin, self._nout = len(in_vr), len(out_vr)
        self._in_vr = (ctypes.c_uint * max(1, self._nin))(*in_vr)
        self._in_buf = (ctypes.c_double * max(1, self._nin))()
        self._out_vr = (ctypes.c_uint * max(1, self._nout))(*out_vr)
        self._out_buf = (ctypes.c_double * max(1, self._nout))()
        self._out_np = np.ctypeslib.as_array(self._out_buf)
        # the outputs as Python floats without a copy: sum() over it is the cheapest
        # per-step test for a NaN/Inf output (~0.1 us)
        self._out_mv = memoryview(self._out_buf).cast("B").cast("d")
        self._in_np = np.ctypeslib.as_array(self._in_buf)
        self._in_scalar = all(len(g) == 1 for _n, g in self._in_groups)
        self._out_scalar = all(len(g) == 1 for _n, g in self._out_groups)
        self._in_slices, self._out_slices = [], []
        for groups, slices in ((self._in_groups, self._in_slices),
                               (self._out_groups, self._out_slices)):
            k = 0
            for _n, g in groups:
                slices.append((k, k + len(g)))
                k += len(g)
        # all-vector ports: one concatenate into the input buffer, and the outputs as views
        # of one fresh copy of the output buffer (one C call each instead of a loop)
        self._in_vector = bool(self._in_groups) and all(len(g) > 1 for _n, g in self._in_groups)
        self._out_vector = bool(self._out_groups) and all(
            len(g) > 1 for _n, g in self._out_groups)
        if self._out_vector:
            get = operator.itemgetter(*(slice(a, b) for a, b in self._out_slices))
            self._out_views = get if len(self._out_slices) > 1 else (lambda y: (get(y),))
        # The hot calls (set, doStep, get) go through *unprototyped* function pointers whose
        # arguments are all prebuilt ctypes objects of exactly the C parameter types
        # (c_void_p, byref(array), c_size_t, c_double, c_int/c_bool): ctypes then passes
        # them without any per-call conversion or type check, which is ~30 % cheaper per
        # step than prototypes (and much cheaper than fmpy's POINTER argtypes). Only the
        # communication point needs a fresh c_double per step.
        P, D, Z = ctypes.c_void_p, ctypes.c_double, ctypes.c_size_t
        dll = s.dll
        funcptr = dll._FuncPtr

        def raw(name):
            f = funcptr(ctypes.cast(getattr(dll, name), P).value)
            f.restype = ctypes.c_int
            f.argtypes = None
            return f

        cp = P(self._comp)
        self._cp = cp
        self._dt_c = D(self.dt)
        nin, nout = Z(self._nin), Z(self._nout)
        set_tail = (nin,) if v == 3 else ()
        get_tail = (nout,) if v == 3 else ()
        self._set_args = (cp, ctypes.byref(self._in_vr), nin, ctypes.byref(self._in_buf)) \
            + set_tail
        self._get_args = (cp, ctypes.byref(self._out_vr), nout, ctypes.byref(self._out_buf)) \
            + get_tail
        if v == 2:
            self._names = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
            self._f_set, self._f_step, self._f_get = (raw(n) for n in self._names)
            self._step_tail = (ctypes.c_int(1),)  # noSetFMUStatePriorToCurrentPoint
            self._term = None
        else:
            self._names = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")
            self._f_set, self._f_step, self._f_get = (raw(n) for n in self._names)
            self._term = ctypes.c_bool(False)
            # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            self._step_flags = (ctypes.c_bool(False), self._term, ctypes.c_bool(False),
                                ctypes.c_double(0.0))  # kept alive with the block
            self._step_tail = (ctypes.c_bool(True),) + tuple(ctypes.byref(x)
                                                             for x in self._step_flags)

    def _apply_parameters(self) -> None:
        s = self._slave
        v2 = self.fmi_version == 2
        setters = {
            "Real": s.setReal if v2 else None, "Float64": None if v2 else s.setFloat64,
            "Float32": None if v2 else s.setFloat32,
            "Integer": s.setInteger if v2 else None, "Enumeration": s.setInteger if v2 else s.setInt64,
            "Boolean": s.setBoolean, "String": s.setString,
        }
        if not v2:
            for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"):
                setters[t] = getattr(s, "set" + t)
        for vtype, vrs, vals, param in self._param_plan:
            fn = setters.get(vtype)
            if fn is None:
                raise BlockError(f"parameters of type {vtype} cannot be set in an FMI "
                                 f"{self.fmi_version}.0 FMU", param)
            self._call("set" + vtype, fn, vrs, vals, param=param)

    def _initialize(self) -> None:
        s = self._slave
        self._initialized = False
        self._pending = self._in_init = False
        self._bad = None
        if self.fmi_version == 2:
            self._call("fmi2SetupExperiment", lambda: s.setupExperiment(startTime=0.0))
            self._apply_parameters()
            self._call("fmi2EnterInitializationMode", s.enterInitializationMode)
        else:
            self._apply_parameters()
            self._call("fmi3EnterInitializationMode",
                       lambda: s.enterInitializationMode(startTime=0.0))
        if self._init_in:  # the initial outputs read inputs: finish at the first outputs()
            # reading the outputs in initialization mode runs the model's initialisation now,
            # so that bad parameter values fail in setup, not at the first step
            self._read_outputs()
            self._pending = self._in_init = True
            return
        self._exit_initialization()

    def _exit_initialization(self) -> None:
        s = self._slave
        if self.fmi_version == 2:
            self._call("fmi2ExitInitializationMode", s.exitInitializationMode)
        else:
            self._call("fmi3ExitInitializationMode", s.exitInitializationMode)
        self._initialized = True
        self._pending = self._in_init = False
        self._read_outputs()
        bad = self._nonfinite(0.0, "the initial outputs")
        if bad is not None:
            raise bad

    def _before_outputs(self, t, u) -> None:
        """The work that ``outputs``/``update`` must do first (``self._pending``): raise the
        non-finite output found by the last step, or finish the initialization."""
        bad = self._bad
        if bad is not None:  # raised again by every later call, until reset()
            raise FMUError(str(bad), bad.function, bad.status, bad.messages)
        self._finish_initialization(t, u)

    def _finish_initialization(self, t, u) -> None:
        """Set the inputs the initial outputs depend on (in initialization mode), leave
        initialization mode and read the initial outputs."""
        if self._slave is None or self._failed or not self._in_init:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "exitInitializationMode")
        a_b = self._in_slices
        buf = self._in_np
        for i in self._init_in:
            a, b = a_b[i]
            buf[a:b] = u[i]
        for i in self._init_in:
            a, b = a_b[i]
            n = b - a
            vr = (ctypes.c_uint * n)(*self._in_vr[a:b])
            val = (ctypes.c_double * n)(*self._in_buf[a:b])
            nn = ctypes.c_size_t(n)
            tail = (nn,) if self.fmi_version == 3 else ()
            st = self._f_set(self._cp, ctypes.byref(vr), nn, ctypes.byref(val), *tail)
            if st > 1:
                raise self._fail(self._names[0], st, detail=f" for the initial input "
                                 f"{self.in_ports[i].name}={u[i]!r} at t={t!r}")
        self._exit_initialization()

    def _read_outputs(self) -> None:
        st = self._f_get(*self._get_args)
        if st > 1:
            raise self._fail(self._names[2], st)
        self._convert_outputs()

    def _convert_outputs(self) -> None:
        if self._out_scalar:
            self._y = tuple(self._out_buf[:self._nout])
        elif self._out_vector:
            self._y = self._out_views(self._out_np.copy())
        else:
            buf = self._out_np
            self._y = tuple(float(buf[a]) if b - a == 1 else buf[a:b].copy()
                            for a, b in self._out_slices)

    def _nonfinite(self, t_out: float, when: str) -> FMUError | None:
        """An FMUError naming the non-finite values in the output buffer (None if all are
        finite: the caller's quick test is a sum, which may overflow)."""
        bad, k = [], 0
        for _n, g in self._out_groups:
            for v in g:
                x = self._out_buf[k]
                if not math.isfinite(x):
                    bad.append(f"{v.name}={x!r}")
                k += 1
        if not bad:
            return None
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        return FMUError(f"FMU block '{self.name}' ({self._path.name}): non-finite output "
                        f"{', '.join(bad[:4])}{more} at t={t_out:.12g} ({when})"
                        f"{self._messages()}", self._names[2], 0, tuple(self.log))

    # -- stepping ---------------------------------------------------------------------------
    def outputs(self, t, *u):
        if self._pending:
            self._before_outputs(t, u)
        return self._y

    def update(self, t, *u):
        if self._pending:  # update without a preceding outputs() call
            self._before_outputs(t, u)
        if self._slave is None or self._failed:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "doStep")
        if self._nin:
            if self._in_scalar:
                self._in_buf[:] = u
            elif self._in_vector:
                _concatenate(u, out=self._in_np)
            else:
                buf = self._in_np
                for (a, b), x in zip(self._in_slices, u):
                    buf[a:b] = x
            st = self._f_set(*self._set_args)
            if st > 1:
                raise self._fail(self._names[0], st,
                                 detail=f" for inputs {self._input_text(u)} at t={t!r}")
        st = self._f_step(self._cp, ctypes.c_double(t), self._dt_c, *self._step_tail)
        if st > 1:
            raise self._fail(self._names[1], st, detail=f" at t={t!r}, dt={self.dt!r}")
        if self._term is not None and self._term.value:
            raise self._fail("fmi3DoStep", 3, detail=f" at t={t!r} (the FMU requested "
                             "termination)")
        st = self._f_get(*self._get_args)
        if st > 1:
            raise self._fail(self._names[2], st, detail=f" after the step from t={t!r}")
        self._convert_outputs()
        x = _sum(self._out_mv)
        if x - x != 0.0:  # NaN or Inf among the outputs (or a finite sum that overflowed)
            bad = self._nonfinite(t + self.dt, f"read after {self._names[1]}(t={t!r}, "
                                  f"dt={self.dt!r})")
            if bad is not None:  # raised by the next outputs(), at the time it belongs to
                self._bad = bad
                self._pending = True

    def _input_text(self, u) -> str:
        return ", ".join(f"{p.name}={x!r}" for p, x in zip(self.in_ports, u))

    # -- reset / close ----------------------------------------------------------------------
    def reset(self) -> None:
        if self._slave is not None and not self._failed:
            s = self._slave
            try:
                if self.fmi_version == 2:
                    _fmi2_callbacks(0)  # re-claim fmpy's logger proxy for the dispatcher
                self._call("fmi2Reset" if self.fmi_version == 2 else "fmi3Reset", s.reset)
                self.log.clear()
                self._initialize()
                return
            except FMUError:
                pass  # fall back to a fresh instance
        self.setup()

    def _cleanup_files(self) -> None:
        if self._env_id:
            _LOGS.pop(self._env_id, None)
            self._env_id = 0
        if self._unzipdir:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None

    def close(self) -> None:
        """Terminate (unless the FMU is in its error state) and free the instance, once.

        After Fatal no FMI function may be called for the FMU (FMI 2.0 / 3.0): the instance
        and its library are then left as they are (only the files are removed)."""
        slave, self._slave = self._slave, None
        self._pending = self._in_init = False
        try:
            if slave is not None and self._fatal:
                self._abandoned = slave  # keep the object; never call into it again
                _pylog.info("FMU block '%s': Fatal status; the instance is not freed",
                            self.name)
            elif slave is not None:
                try:
                    if self._initialized and not self._failed:
                        slave.terminate()
                except Exception:
                    pass
                finally:
                    self._initialized = False
                    try:
                        slave.freeInstance()
                    except Exception:
                        pass
        finally:
            self._cleanup_files()

    def __del__(self):  # a last resort; the runner calls close()
        try:
            self.close()
        except Exception:
            pass
