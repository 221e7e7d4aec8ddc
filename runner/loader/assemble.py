"""A YAML diagram, read, merged, resolved and checked: :func:`load_yaml` and its stages.

:func:`runner.loader.diagram.load` is the entry (a YAML diagram or an SSP package); the SSP
reader (:mod:`runner.loader.ssp`) turns its package into a YAML diagram and calls
:func:`load_yaml` too. The form of a diagram file is described in :mod:`runner.loader.diagram`.
"""
from __future__ import annotations

import functools
import hashlib
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from legcosim.blocks import add_types, registry as block_registry
from legcosim.blocks.base import Block, BlockError
from legcosim.runner.core import units
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.core.expr import ExprError
from legcosim.runner.engine.master import System, WiringError

from . import includes
from .merge import Merged, Where, read
from .schema import BLOCK_META  # the keys of a block that are no parameters
from .values import Resolver, convert_list, parse_set, plain, seconds, unit_error
from .yamlio import LMap

MAX_TICKS = 10 ** 12  # steps per run (or per sample period): integer time stays exact
MAX_ERRORS = 20  # problems reported at once


def _mean(word, options) -> str:
    from legcosim.blocks.base import did_you_mean  # the one "did you mean" of legcosim

    return did_you_mean(word, options)


def types() -> dict[str, type[Block]]:
    """Every installed block type (entry-point group ``legcosim.blocks``)."""
    try:
        return block_registry()
    except BlockError as e:
        raise DiagramError(str(e), "<installed blocks>") from None


@dataclass
class Loaded:
    """A loaded diagram: the system plus what ``run.json`` records about it."""

    system: System
    path: str
    sha256: str
    params: dict[str, dict[str, Any]]  # resolved block parameters
    t_end: float
    step: float
    files: list[str] = field(default_factory=list)
    block_where: dict[str, Where] = field(default_factory=dict)  # where each block is defined
    conn_where: list[Where] = field(default_factory=list)  # one per system.connections entry

    @functools.cached_property
    def units(self) -> dict[str, Any]:
        """"block.port" -> its unit, or a list of one unit per element
        (:func:`runner.loader.portunits.port_units`; worked out when asked: a search's runs
        never are)."""
        from .portunits import port_units

        return port_units(self.system)


def load_yaml(path: str, overrides: list[str] | tuple = (), t_end: float | None = None,
              step: float | None = None) -> Loaded:
    """Load, merge, resolve and check a YAML diagram; raise DiagramError on any problem.

    The stages, each a function of its own: read and merge the files (:func:`_read`), apply
    ``--set`` (:func:`_apply_overrides`), the time base (:func:`_timing`), the diagram's own
    block types (:func:`_block_types`), the blocks (:func:`_build_block`, one at a time, the
    problems of independent blocks reported together), the connections
    (:func:`_connections`) and the wiring check (:func:`_wire`)."""
    path, shown, real, m = _read(path)
    with open(real, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    if not m.blocks:
        raise DiagramError("the diagram defines no blocks", shown, 1)
    block_over = _apply_overrides(m, overrides)
    res = Resolver(m.params)
    h, te, ls = _timing(m, res, shown, t_end, step)
    system = System(step=h, t_end=te, log_step=ls)
    system.label = os.path.basename(str(path))
    a = _Assembly(m=m, res=res, reg=_block_types(m), block_over=block_over, h=h,
                  root=os.path.dirname(real))
    for name, (spec, w) in m.blocks.items():
        try:
            a.where_block[name] = w
            _build_block(a, system, name, spec, w)
        except DiagramError as e:  # report it, go on with the other blocks
            a.errors.append(e)
            a.failed.add(name)
            if len(a.errors) >= MAX_ERRORS:
                raise DiagramErrors(a.errors) from None
    for b, (st, sw) in m.sample_times.items():
        if b not in m.blocks:
            a.errors.append(DiagramError(f"sample_times: unknown block '{b}'{_mean(b, m.blocks)}",
                                         sw.file, sw.line))
    wiring = _connections(m, a.failed, a.errors)
    import warnings

    from legcosim.runner.core.errors import FMUNote

    with warnings.catch_warnings():
        if a.failed:  # their connections were set aside: "not connected" notes would mislead
            warnings.simplefilter("ignore", FMUNote)
        system, conn_where = _wire(system, wiring, m, shown, a.where_block, a.where_param,
                                   a.errors)
    # a logged signal of a block already reported would only echo it
    echo = re.compile(r"log: unknown block '(.+?)'")
    errors = [e for e in a.errors
              if not ((x := echo.match(e.message)) and x.group(1) in a.failed)]
    if errors:
        raise DiagramErrors(errors) if len(errors) > 1 else errors[0]
    return Loaded(system=system, path=path, sha256=sha, params=a.resolved, t_end=te, step=h,
                  files=m.files, block_where=a.where_block,
                  conn_where=conn_where)


def _read(path: str):
    """The diagram file and every file it includes, merged: ``(path, shown, real, merged)``."""
    path, shown = includes.resolve_diagram(path)
    includes.check_regular(path, shown)
    real = os.path.realpath(path)
    m = Merged()
    m.budget.take(real, shown, None)
    read(path, shown, m, [])
    return path, shown, real, m


def _apply_overrides(m: Merged, overrides) -> dict[str, dict[str, Any]]:
    """``--set`` items: a named value (``name.sub=v``) is set in ``m.params`` here; a block
    parameter (``blk.param=v``) is returned, ``{block: {param: (value, origin)}}``, for the
    block to take over its own value."""
    block_over: dict[str, dict[str, Any]] = {}
    for item in overrides:
        key, value = parse_set(item)
        origin = f"--set {item.strip()}"
        head, _, rest = key.partition(".")
        if head in m.blocks and rest:
            block_over.setdefault(head, {})[rest] = (value, origin)
            continue
        node = m.params
        parts = key.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                raise DiagramError(f"no block or parameter group '{head}'"
                                   f"{_mean(head, list(m.blocks) + list(m.params))}", origin)
            node = node[part]
        if parts[-1] not in node:
            raise DiagramError(f"no block or parameter '{key}'"
                               f"{_mean(head, list(m.blocks) + list(m.params))}", origin)
        node[parts[-1]] = value
        if isinstance(node, LMap):  # errors about this value name the --set, not the file
            node.lines[parts[-1]] = None
            if not hasattr(node, "srcfile"):
                node.srcfile = {}
            node.srcfile[parts[-1]] = origin
    return block_over


def _sim_value(m, res, shown, key, default, cli):
    """``simulation.KEY``: from the command line (``--t-end``, ``--step``), the files, or
    ``default``; with where it was written."""
    if cli is not None:  # --t-end / --step
        return cli, Where(f"--{key.replace('_', '-')} {cli}", None)
    if key in m.sim:
        v, w = m.sim[key]
        try:
            v = res.value(v)
        except ExprError as e:
            raise DiagramError(str(e), w.file, w.line) from None
        return v, w
    return default, Where(shown, None)


def _number(key, v, w, allow_none=False):
    """``simulation.KEY`` as a positive float of seconds."""
    if v is None and allow_none:
        return None
    v = seconds(f"simulation.{key}", v, w)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) \
            or v <= 0:
        raise DiagramError(f"simulation.{key} must be a positive number, got {v!r}",
                           w.file, w.line)
    return float(v)


def _timing(m, res, shown, t_end, step) -> tuple[float, float, float | None]:
    """The base step, the end time and the log step, checked: an integer number of ticks."""
    step_v, step_w = _sim_value(m, res, shown, "step", None, step)
    if step_v is None:
        raise DiagramError("simulation.step is not set", shown, 1)
    h = _number("step", step_v, step_w)
    tend_v, tend_w = _sim_value(m, res, shown, "t_end", None, t_end)
    if tend_v is None:
        raise DiagramError("simulation.t_end is not set", shown, 1)
    te = _number("t_end", tend_v, tend_w)
    if not te / h <= MAX_TICKS:  # also catches te / h = inf (step: 1e-320)
        tw = tend_w if t_end is None and step is None else step_w
        raise DiagramError(f"simulation.t_end / step = {te / h:.3g} ticks; at most "
                           f"{MAX_TICKS:.0e} (time is counted in integer ticks)", tw.file,
                           tw.line)
    n = round(te / h)
    if n < 1 or abs(n * h - te) > 1e-9 * te:
        raise DiagramError(f"simulation.t_end {te:g} s is not an integer multiple of the step "
                           f"{h:g} s", tend_w.file, tend_w.line)
    ls_v, ls_w = _sim_value(m, res, shown, "log_step", None, None)
    ls = _number("log_step", ls_v, ls_w, allow_none=True)
    if ls is not None:
        r = round(ls / h) if ls / h <= MAX_TICKS else 0
        if r < 1 or abs(r * h - ls) > 1e-9 * ls:
            raise DiagramError(f"simulation.log_step {ls:g} s is not an integer multiple of the "
                               f"step {h:g} s", ls_w.file, ls_w.line)
    return h, te, ls


def _block_types(m: Merged) -> dict[str, type[Block]]:
    """The installed block types plus the diagram's own (``python:`` files: this runs the
    user's code); a unit given with ``from:`` in a params group converted where written."""
    reg = types()
    for py, w in m.python:  # the diagram's own block types: this runs the user's code
        classes = includes.load_python(py, w.file, w.line)
        bad = [e for c in classes for e in units.declared_errors(c)]
        if bad:  # a typo in a unit: at the class's line, not when the diagram runs
            errs = [DiagramError(msg, _shown_path(f), ln) for f, ln, msg in bad]
            raise DiagramErrors(errs) if len(errs) > 1 else errs[0]
        try:
            add_types(reg, classes, f"python '{os.path.basename(py)}'")
        except BlockError as e:
            raise DiagramError(str(e), w.file, w.line) from None
    from .groupunits import convert_groups

    unit_errors = convert_groups(m, reg)  # "i_max: 6 A" in a group: converted where written
    if unit_errors:
        raise DiagramErrors(unit_errors) if len(unit_errors) > 1 else unit_errors[0]
    return reg


@dataclass
class _Assembly:
    """What the block stages share: the merged files, the resolver, the block types, the
    ``--set`` block parameters, and what they found (where each thing was written, the
    resolved parameters, the problems, the blocks that could not be built)."""

    m: Merged
    res: Resolver
    reg: dict
    block_over: dict
    h: float
    root: str
    resolved: dict[str, dict[str, Any]] = field(default_factory=dict)
    where_block: dict[str, Where] = field(default_factory=dict)
    where_param: dict[tuple[str, str], Where] = field(default_factory=dict)
    errors: list[DiagramError] = field(default_factory=list)  # independent, reported together
    failed: set[str] = field(default_factory=set)  # blocks that could not be built


def _build_block(a: _Assembly, system: System, name: str, spec, w: Where) -> None:
    """Block ``name``: its type, its parameter values (groups, its own keys, ``--set``)
    resolved and converted, the block built and added with its sample time."""
    if "type" not in spec:
        raise DiagramError(f"block '{name}' has no 'type'", w.file, w.line)
    tname = spec["type"]
    if not isinstance(tname, str) or tname not in a.reg:
        raise DiagramError(f"block '{name}': unknown block type '{tname}'{_mean(tname, a.reg)}",
                           w.file, spec.line_of("type"))
    cls = a.reg[tname]
    values = _block_values(a, name, tname, cls, spec, w)
    known = {p.name: p for p in cls.param_specs()}
    final: dict[str, Any] = {}
    for k, v in values.items():
        pw = a.where_param[(name, k)]
        if k not in known and tname != "fmu":
            raise DiagramError(f"block '{name}' ({tname}): unknown parameter '{k}'"
                               f"{_mean(k, known)} (known: {', '.join(known) or 'none'})",
                               pw.file, pw.line)
        final[k] = _param_value(a, name, k, v, known.get(k), pw)
    try:
        blk = cls(name=name, **final)
    except BlockError as e:
        pw = a.where_param.get((name, e.param or ""), w)
        raise DiagramError(f"block '{name}' ({tname}): {e}", pw.file, pw.line) from None
    except DiagramError:
        raise
    except Exception as e:  # noqa: BLE001 - a block's own constructor failed
        raise DiagramError(f"block '{name}' ({tname}): {type(e).__name__}: {e}", w.file,
                           w.line) from None
    st = _sample_time(a, name, spec, w)
    try:
        system.add(name, blk, sample_time=st)
    except WiringError as e:  # a block name that is no identifier
        blk.close()
        raise DiagramError(str(e), w.file, w.line) from None
    a.resolved[name] = {"type": tname, **{k: plain(v) for k, v in final.items()}}
    if st is not None:
        a.resolved[name]["sample_time"] = st


def _block_values(a: _Assembly, name, tname, cls, spec, w) -> dict[str, Any]:
    """A block's raw parameter values, in the order they win: its ``from:`` groups (the
    entries its type declares), its own keys, then ``--set``; with where each was written."""
    values: dict[str, Any] = {}
    if "from" in spec:
        groups = spec["from"] if isinstance(spec["from"], list) else [spec["from"]]
        for g in groups:
            node = a.m.params
            for part in str(g).split("."):
                node = node.get(part) if isinstance(node, dict) else None
            if not isinstance(node, dict):
                raise DiagramError(f"block '{name}': 'from: {g}' names no parameter group"
                                   f"{_mean(g, a.m.params)}", w.file, spec.line_of("from"))
            known_here = {p.name for p in cls.param_specs()}
            for k, v in node.items():
                if k not in known_here and tname != "fmu":
                    continue  # a group serves several block types; take what fits
                values[k] = v
                lines = getattr(node, "lines", {})
                srcfile = getattr(node, "srcfile", {}).get(k, getattr(node, "file", w.file))
                a.where_param[(name, k)] = Where(srcfile or w.file, lines.get(k))
    for k, v in spec.items():
        if k in BLOCK_META:
            continue
        values[k] = v
        a.where_param[(name, k)] = Where(w.file, spec.line_of(k))
    for k, (v, origin) in a.block_over.get(name, {}).items():
        inner = values.get("parameters")
        if tname == "fmu" and isinstance(inner, dict) and k in inner:
            values["parameters"] = {**inner, k: v}  # --set e=... of `parameters: {e:}`
            continue
        values[k] = v
        a.where_param[(name, k)] = Where(origin, None)
    return values


def _param_value(a: _Assembly, name: str, k: str, v, p, pw: Where):
    """One parameter's value: ``$name`` and ``= expr`` resolved, a number with a unit
    converted to the unit its ``Param`` declares (``p``), a relative path made absolute."""
    res = a.res
    try:
        res.from_set.clear()
        res.unit_reads.clear()
        v = res.value(v)
    except ExprError as e:
        via = f" (it reads {', '.join(res.from_set)})" if res.from_set else ""
        if res.unit_reads and "non-number" in str(e):
            reads = "; ".join(f"'{n}' = '{x}' at {f}" + (f":{ln}" if ln else "")
                              for n, x, f, ln in res.unit_reads
                              if not str(f).startswith("--set"))
            via += (f" ({reads + ': ' if reads else ''}a unit in params is "
                    "converted where a block takes its group with from:; "
                    "elsewhere write a plain number)")
        raise DiagramError(f"block '{name}': parameter '{k}': {e}{via}", pw.file,
                           pw.line) from None
    if p is not None and isinstance(v, str) and p.kind in ("float", "any") and \
            (pv := units.parse(v)) is not None:
        if not p.unit:
            raise DiagramError(f"block '{name}': parameter '{k}' has no unit; give a "
                               f"plain number, not '{v}'", pw.file, pw.line)
        try:
            v = units.convert(pv[0], pv[1], p.unit)
        except ValueError as e:
            raise unit_error(name, k, p.unit, f"'{v}' is not ({e})", pw,
                              res.unit_reads) from None
    if p is not None and p.unit and isinstance(v, list) and \
            p.kind in ("vector", "number_or_vector", "array", "matrix", "any"):
        try:  # [3 cm, 4 cm] or rows of them: each entry converted
            v = convert_list(v, p.unit)
        except ValueError as e:
            raise unit_error(name, k, p.unit, str(e), pw, res.unit_reads) \
                from None
    if p is not None and p.kind == "path" and isinstance(v, str) and \
            not os.path.isabs(v):
        base = a.m.dirs.get(pw.file, a.root)
        v = os.path.normpath(os.path.join(base, v))
    return v


def _sample_time(a: _Assembly, name: str, spec, w: Where):
    """A block's ``sample_time`` (its own key, or ``simulation.sample_times``), resolved and
    checked against the tick limit; None for the base step."""
    st = None
    if "sample_time" in spec:
        st = spec["sample_time"]
        a.where_param[(name, "sample_time")] = Where(w.file, spec.line_of("sample_time"))
    if name in a.m.sample_times:
        st, sw = a.m.sample_times[name]
        a.where_param[(name, "sample_time")] = sw
    try:
        st = a.res.value(st)
    except ExprError as e:
        sw = a.where_param[(name, "sample_time")]
        raise DiagramError(f"block '{name}': sample_time: {e}", sw.file, sw.line) from None
    if isinstance(st, str):
        st = seconds(f"block '{name}': sample_time", st, a.where_param[(name, "sample_time")])
    if isinstance(st, (int, float)) and not isinstance(st, bool) and st > 0 \
            and not st / a.h <= MAX_TICKS:
        sw = a.where_param[(name, "sample_time")]
        raise DiagramError(f"block '{name}': sample_time {st:g} s is {st / a.h:.3g} steps; "
                           f"at most {MAX_TICKS:.0e}", sw.file, sw.line)
    return st


def _connections(m: Merged, failed: set[str], errors: list) -> list[tuple[str, str, Where]]:
    """``"src.port -> dst.port, ..."`` as (source, destination, where) pairs; those of a
    block already reported are set aside (they would only echo it)."""
    wiring: list[tuple[str, str, Where]] = []
    for text, w in m.connections:
        if "->" not in text:
            errors.append(DiagramError(f"connection '{text}' must be 'src.port -> dst.port'",
                                       w.file, w.line))
            continue
        src, _, dsts = text.partition("->")
        for dst in dsts.split(","):
            ends = (src.strip(" \t"), dst.strip(" \t"))  # (only blanks: "y\r" is not y)
            heads = {h(e.split(".")[0]) for e in ends for h in (str.strip, str.lstrip)}
            if heads & failed:
                continue  # a block already reported: its connections would only echo it
            wiring.append((*ends, w))
    return wiring


def _wire(system, wiring, m, shown, where_block, where_param, errors):
    """Connect and check the system. A connection naming an unknown block or port is
    reported and set aside, and the rest checked again (so that every such mistake shows);
    any other wiring problem ends the checks."""
    dropped: set[str] = set()  # blocks with an input whose connection was set aside
    while True:
        conn_where: list[Where] = []
        for src, dst, w in wiring:
            conn_where.append(w)
            try:
                system.connect(src, dst)
            except WiringError as e:
                errors.append(DiagramError(e.message, w.file, w.line))
                conn_where.pop()
        log_where: list[Where] = []
        if m.log is not None:
            system.log = [x for x, _ in m.log]
            log_where = [w for _, w in m.log]
        try:
            system.compile()
            if system.log is not None:
                system._columns(system.log)
            return system, conn_where
        except WiringError as e:
            kind = e.ref[0] if e.ref else None
            w = Where(shown, None)
            msg = e.message
            if kind == "conn":
                w = conn_where[e.ref[1]]
                first = next((j for j, (_, d) in enumerate(system.connections)
                              if j < e.ref[1] and d == system.connections[e.ref[1]][1]), None)
                if "two drivers" in msg and first is not None:
                    fw = conn_where[first]
                    msg += f" (first connected at {fw.file}:{fw.line})"
            elif kind == "log":
                w = log_where[e.ref[1]]
            elif kind == "block":
                w = where_block.get(e.ref[1], w)
            elif kind == "sample":
                w = where_param.get((e.ref[1], "sample_time"), where_block.get(e.ref[1], w))
            unconnected = re.match(r"block '(.+)': input '(.+)' is not connected", msg)
            if not (unconnected and errors):  # likely an echo of a mistake already reported
                errors.append(DiagramError(msg, w.file, w.line))
            if kind != "conn" or "unknown" not in msg and not unconnected or \
                    len(errors) >= MAX_ERRORS:
                return system, conn_where
            if unconnected:
                return system, conn_where
            bad = system.connections[e.ref[1]]
            dropped.add(bad[1].block)
            wiring = [x for j, x in enumerate(wiring) if j != _index_of(wiring, bad)]
            system = _rebuilt(system)


def _index_of(wiring, conn) -> int:
    from legcosim.runner.engine.master import parse_endpoint

    for j, (src, dst, _) in enumerate(wiring):
        try:
            if (parse_endpoint(src), parse_endpoint(dst)) == conn:
                return j
        except ValueError:
            continue
    return -1


def _rebuilt(system):
    """The same blocks in a new System, without connections."""
    new = System(step=system.step, t_end=system.t_end, log_step=system.log_step)
    for n, blk in system.blocks.items():
        new.add(n, blk, sample_time=system.sample_times[n])
    return new


class DiagramErrors(DiagramError):
    """Several independent problems: ``str()`` is one ``FILE:LINE: message`` line each."""

    def __init__(self, errors: list[DiagramError]):
        unique: dict[str, DiagramError] = {}  # one problem found by two checks: said once
        for e in errors:
            unique.setdefault(str(e), e)
        errors = list(unique.values())
        super().__init__(errors[0].message, errors[0].file, errors[0].line)
        self.errors = errors

    def __str__(self) -> str:
        lines = [DiagramError.__str__(e) for e in self.errors[:MAX_ERRORS]]
        if len(self.errors) > MAX_ERRORS:
            lines.append(f"... and {len(self.errors) - MAX_ERRORS} more")
        return "\n".join(lines)


def _shown_path(path: str) -> str:
    """``path`` relative to the working folder when it is below it."""
    try:
        rel = os.path.relpath(path)
    except ValueError:  # another drive
        return path
    return path if rel.startswith("..") else rel


