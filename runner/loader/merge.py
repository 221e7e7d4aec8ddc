"""Reading a diagram file and its includes into one merged view (:class:`Merged`).

:func:`read` reads one YAML file (the user's or a shipped one, :mod:`.includes`), checks its
top-level form, reads its ``include:`` entries first (depth-first, each against the diagram's
budget of files and bytes; a cycle or a nesting deeper than :data:`MAX_INCLUDE_DEPTH` is an
error), and merges it: ``params`` deeply and ``simulation`` key by key (later definitions
win), a block defined again replaces the earlier definition, connections and logs
accumulate. Every entry keeps its file and line (:class:`Where`) for the messages of
:mod:`.diagram`, which resolves and checks the merged view.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from legcosim.blocks.base import did_you_mean

from . import includes
from legcosim.runner.core.errors import DiagramError
from .yamlio import LList, LMap, load_file

__all__ = ["Merged", "SIM_KEYS", "TOP_KEYS", "Where", "deep_merge", "read"]

from .schema import SIM_KEYS, TOP_KEYS  # noqa: E402 - the keys and their meaning, once
MAX_INCLUDE_DEPTH = 16


@dataclass
class Where:
    file: str
    line: int | None



class Merged:
    """Everything read from a diagram and its includes, merged (later definitions win)."""

    def __init__(self):
        self.params = LMap()
        self.params.file, self.params.line, self.params.lines = "", 1, {}
        self.sim: dict[str, tuple[Any, Where]] = {}
        self.sample_times: dict[str, tuple[Any, Where]] = {}
        self.blocks: dict[str, tuple[LMap, Where]] = {}
        self.connections: list[tuple[str, Where]] = []
        self.log: list[tuple[str, Where]] | None = None
        self.files: list[str] = []
        self.dirs: dict[str, str] = {}  # shown file name -> its real directory
        self.python: list[tuple[str, Where]] = []  # block files, in the order given
        self.budget = includes.Budget()


def deep_merge(dst: LMap, src: LMap) -> None:
    for k, v in src.items():
        if isinstance(v, LMap) and isinstance(dst.get(k), LMap):
            deep_merge(dst[k], v)
        else:
            dst[k] = v
            dst.lines[k] = src.line_of(k)
            if not hasattr(dst, "srcfile"):
                dst.srcfile = {}
            dst.srcfile[k] = src.file


def read(path: str, shown: str, m: Merged, stack: list[str]) -> None:
    """Read the diagram file ``path`` (``shown`` in messages) into ``m``: its includes first
    (``stack``: the files including it), then its own sections, each merged by
    :func:`_merge_sections`."""
    real = os.path.realpath(path)
    if real in stack:
        chain = " -> ".join(os.path.basename(s) for s in stack + [real])
        raise DiagramError(f"include cycle: {chain}", shown)
    if len(stack) > MAX_INCLUDE_DEPTH:
        raise DiagramError("includes nest too deeply", shown)
    doc = load_file(path, shown)
    m.files.append(shown)
    m.dirs[shown] = os.path.dirname(real)
    if not isinstance(doc, LMap):
        raise DiagramError("a diagram must be a mapping of include/params/simulation/blocks/"
                           "connections/log", shown, getattr(doc, "line", 1))
    for k in doc:
        if k not in TOP_KEYS:
            raise DiagramError(f"unknown top-level key '{k}'{did_you_mean(k, TOP_KEYS)} (known: "
                               f"{', '.join(TOP_KEYS)})", shown, doc.line_of(k))
    _read_includes(doc, real, shown, m, stack)
    _merge_sections(doc, real, shown, m)


def _read_includes(doc, real: str, shown: str, m: Merged, stack: list[str]) -> None:
    """The files ``doc`` includes, read into ``m`` in order (checked: no cycle, a regular
    YAML file, within the budget)."""
    inc = doc.get("include", [])
    if isinstance(inc, str):
        inc = [inc]
    if not isinstance(inc, list):
        raise DiagramError("'include' must be a file name or a list of file names", shown,
                           doc.line_of("include"))
    for i, item in enumerate(inc):
        line = inc.line_of(i) if isinstance(inc, LList) else doc.line_of("include")
        if not isinstance(item, str) or not item.strip():
            raise DiagramError(f"include entry must be a file name, got {item!r}", shown, line)
        treal, shown_inc = includes.resolve_include(item, real, shown, line)
        if treal in stack + [real]:
            chain = " -> ".join(os.path.basename(x) for x in stack + [real, treal])
            raise DiagramError(f"include cycle: {chain}", shown, line)
        includes.check_regular(treal, shown, line, f"include '{item}': ")
        if not treal.endswith(includes.YAML_EXT):
            raise DiagramError(f"include '{item}': not a YAML file (.yaml or .yml)", shown, line)
        m.budget.take(treal, shown, line)
        try:
            read(treal, shown_inc, m, stack + [real])
        except DiagramError as e:
            if e.file == shown_inc and e.message == "no such file":
                raise DiagramError(f"include '{item}': no such file", shown, line) from None
            raise


def _merge_sections(doc, real: str, shown: str, m: Merged) -> None:
    """``python``, ``params``, ``simulation``, ``blocks``, ``connections`` and ``log`` of one
    file merged into ``m`` (later definitions win; connections and logs accumulate)."""
    if "python" in doc:
        py = doc["python"]
        if isinstance(py, str):
            py = [py]
        if not isinstance(py, list) or not all(isinstance(x, str) and x for x in py):
            raise DiagramError("'python' must be a .py file name or a list of them (relative "
                               "to this file)", shown, doc.line_of("python"))
        for i, item in enumerate(py):
            line = py.line_of(i) if isinstance(py, LList) else doc.line_of("python")
            m.python.append((os.path.join(os.path.dirname(real), item), Where(shown, line)))
    if "params" in doc:
        p = doc["params"]
        if not isinstance(p, LMap):
            raise DiagramError("'params' must be a mapping", shown, doc.line_of("params"))
        deep_merge(m.params, p)
    if "simulation" in doc:
        _merge_simulation(doc, shown, m)
    if "blocks" in doc:
        b = doc["blocks"]
        if not isinstance(b, LMap):
            raise DiagramError("'blocks' must map block names to their definitions", shown,
                               doc.line_of("blocks"))
        for name, spec in b.items():
            if not isinstance(spec, LMap):
                raise DiagramError(f"block '{name}' must be a mapping with at least 'type'",
                                   shown, b.line_of(name))
            m.blocks[str(name)] = (spec, Where(shown, b.line_of(name)))
    if "connections" in doc:
        _merge_connections(doc, shown, m)
    if "log" in doc:
        lg = doc["log"]
        if not isinstance(lg, LList) or not all(isinstance(x, str) for x in lg):
            raise DiagramError("'log' must be a list of block.port names", shown,
                               doc.line_of("log"))
        m.log = (m.log or []) + [(x, Where(shown, lg.line_of(i))) for i, x in enumerate(lg)]


def _merge_simulation(doc, shown: str, m: Merged) -> None:
    """The ``simulation`` section: each setting (and each block's sample time) with where it
    was written."""
    s = doc["simulation"]
    if not isinstance(s, LMap):
        raise DiagramError("'simulation' must be a mapping", shown, doc.line_of("simulation"))
    for k, v in s.items():
        if k not in SIM_KEYS:
            raise DiagramError(f"unknown simulation setting '{k}'{did_you_mean(k, SIM_KEYS)} "
                               f"(known: {', '.join(SIM_KEYS)})", shown, s.line_of(k))
        if k == "sample_times":
            if not isinstance(v, LMap):
                raise DiagramError("'sample_times' must map block names to seconds", shown,
                                   s.line_of(k))
            for b, st in v.items():
                m.sample_times[b] = (st, Where(shown, v.line_of(b)))
        else:
            m.sim[k] = (v, Where(shown, s.line_of(k)))


def _merge_connections(doc, shown: str, m: Merged) -> None:
    """The ``connections`` section: ``"src.port -> dst.port"`` strings or ``{from:, to:}``
    mappings (``to`` one or a list), each with its line."""
    c = doc["connections"]
    if not isinstance(c, LList):
        raise DiagramError("'connections' must be a list of 'src.port -> dst.port'", shown,
                           doc.line_of("connections"))
    for i, item in enumerate(c):
        w = Where(shown, c.line_of(i))
        if isinstance(item, LMap) and set(item) == {"from", "to"}:
            tos = item["to"] if isinstance(item["to"], list) else [item["to"]]
            for t in tos:
                m.connections.append((f"{item['from']} -> {t}", w))
        elif isinstance(item, str):
            m.connections.append((item, w))
        else:
            raise DiagramError("a connection is 'src.port -> dst.port' or "
                               "{from: src.port, to: dst.port}", shown, w.line)
