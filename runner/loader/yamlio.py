"""Safe YAML loading that remembers where every key was written.

Only ``yaml.SafeLoader`` constructs scalars (no ``!!python/...`` tags), duplicate keys are an
error, and documents that expand to very many nodes (alias "billion laughs" bombs) are
refused. Mappings load as :class:`LMap` and sequences as :class:`LList`, which carry the line
of each key/item so that later checks can say ``FILE:LINE: ...``.
"""
from __future__ import annotations

import os
import re
import stat

import yaml

from legcosim.runner.core.errors import DiagramError

MAX_NODES = 200_000  # nodes visited while expanding aliases
MAX_BYTES = 1_000_000  # a diagram is a few kB; PyYAML parses ~0.1-1 MB/s


_PLAIN_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``1e4`` and ``1.0e-4`` as numbers
    (PyYAML's YAML 1.1 resolver wants a dot and a signed exponent)."""


_Loader.yaml_implicit_resolvers = {k: list(v) for k, v in
                                   yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


class LMap(dict):
    """A dict with ``file``, ``line`` (of the mapping) and ``lines[key]`` (line of each key)."""

    file: str
    line: int
    lines: dict

    def line_of(self, key) -> int:
        return self.lines.get(key, self.line)


class LList(list):
    file: str
    line: int
    lines: list

    def line_of(self, i: int) -> int:
        return self.lines[i] if 0 <= i < len(self.lines) else self.line


def _convert(node, loader: "_Loader", file: str, budget: list):
    budget[0] += 1
    if budget[0] > MAX_NODES:
        raise DiagramError(f"document expands to more than {MAX_NODES} nodes (alias bomb?)",
                           file, node.start_mark.line + 1)
    line = node.start_mark.line + 1
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) and node.tag not in _PLAIN_TAGS:
        raise DiagramError(f"unsupported YAML tag '{node.tag}'", file, line)
    if isinstance(node, yaml.MappingNode):
        loader.flatten_mapping(node)  # merge keys (<<)
        m = LMap()
        m.file, m.line, m.lines = file, line, {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise DiagramError("mapping keys must be plain scalars", file,
                                   knode.start_mark.line + 1)
            key = loader.construct_object(knode)
            if not isinstance(key, (str, int, float, bool)) or key is None:
                raise DiagramError(f"unsupported key {key!r}", file, knode.start_mark.line + 1)
            if key in m:
                raise DiagramError(f"duplicate key '{key}' (first at line {m.lines[key]})", file,
                                   knode.start_mark.line + 1)
            m.lines[key] = knode.start_mark.line + 1
            m[key] = _convert(vnode, loader, file, budget)
        return m
    if isinstance(node, yaml.SequenceNode):
        seq = LList()
        seq.file, seq.line, seq.lines = file, line, []
        for item in node.value:
            seq.lines.append(item.start_mark.line + 1)
            seq.append(_convert(item, loader, file, budget))
        return seq
    value = loader.construct_object(node, deep=True)
    if isinstance(value, int) and not isinstance(value, bool) and \
            not INT64_MIN <= value <= INT64_MAX:  # numpy and the compiled loop would wrap it
        raise DiagramError(f"integer {value} is outside the 64-bit range (+-9.2e18); write "
                           f"a float ({float(value):.6g}) if that is what is meant", file, line)
    return value


INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1


# the usual slips, said plainly before PyYAML's own words
_HINTS = (("found character '\\t'", "a tab; YAML indents with spaces only"),
          ("expected <block end>", "a line indented more or less than the lines it belongs "
           "with"),
          ("mapping values are not allowed here", "a ':' YAML cannot place here (a key "
           "indented under a value, or a value with ': ' that needs quotes)"),
          ("expected ',' or '}'", "a '{...}' not closed, or a missing comma"),
          ("expected ',' or ']'", "a '[...]' not closed, or a missing comma"),
          ("while scanning a quoted scalar", "a quoted text not closed"),
          ("could not find expected ':'", "a line that is neither 'key: value' nor '- item'"))


# PyYAML's contexts that begin where the mistake is (the problem is found lines later)
_OPENED = ("while parsing a flow", "while scanning a quoted scalar",
           "while scanning a simple key")


def _hint(msg: str) -> str:
    return next((f"{hint}; PyYAML: " for pattern, hint in _HINTS if pattern in msg), "")


def load_text(text: str, file: str):
    """Parse one YAML document into LMap/LList/scalars, raising DiagramError on any problem."""
    loader = _Loader(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.MarkedYAMLError as e:
            mark = e.problem_mark or e.context_mark
            line = mark.line + 1 if mark else None
            msg = " ".join(str(x) for x in (e.context, e.problem) if x)
            ctx = e.context_mark
            if ctx is not None and e.problem_mark is not None and ctx.line != mark.line and \
                    str(e.context or "").startswith(_OPENED):
                # an unclosed '{', '[' or quote, or a key without ':': the line that opened it
                msg += f" (at line {line})"
                line = ctx.line + 1
            raise DiagramError(f"YAML syntax error: {_hint(msg)}{msg}", file, line) from None
        except yaml.YAMLError as e:
            raise DiagramError(f"YAML error: {e}", file) from None
        except RecursionError:
            raise DiagramError("document nests too deeply", file) from None
        if node is None:
            raise DiagramError("empty file", file, 1)
        try:
            return _convert(node, loader, file, [0])
        except yaml.constructor.ConstructorError as e:
            mark = e.problem_mark or e.context_mark
            problem = (e.problem or "cannot construct value").split("\n")[0]
            raise DiagramError(f"unsupported YAML: {problem}", file,
                               mark.line + 1 if mark else None) from None
        except RecursionError:
            raise DiagramError("document nests too deeply", file) from None
    finally:
        loader.dispose()


def read_bounded(path: str, shown: str, limit: int = MAX_BYTES) -> bytes:
    """The bytes of a *regular* file of at most ``limit`` bytes, else DiagramError.

    A FIFO, a device (``/dev/zero``), a terminal or stdin is refused without reading from it
    (the file is opened non-blocking, so that opening a FIFO cannot hang, and checked with
    ``fstat`` on the open descriptor); the size is checked before reading and again while
    reading (the file may grow)."""
    if os.path.isdir(path):
        raise DiagramError("is a directory, not a diagram file", shown)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise DiagramError("no such file", shown) from None
    except OSError as e:
        raise DiagramError(f"cannot read: {e.strerror}", shown) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            what = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else
                    "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                    "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
            raise DiagramError(f"is {what}, not a regular file; only regular files are read",
                               shown)
        if st.st_size > limit:
            raise DiagramError(f"file too large ({st.st_size} bytes; limit {limit})", shown)
        chunks, n = [], 0
        while True:
            try:
                b = os.read(fd, 1 << 20)
            except OSError as e:
                raise DiagramError(f"cannot read: {e.strerror}", shown) from None
            if not b:
                break
            n += len(b)
            if n > limit:
                raise DiagramError(f"file too large (more than {limit} bytes)", shown)
            chunks.append(b)
        return b"".join(chunks)
    finally:
        os.close(fd)


_PARSED: dict = {}  # (text, shown) -> the parsed document, for copies (see load_file)
PARSED_MAX = 64


def _copy(o):
    """A copy of a parsed document whose maps, lists and line tables are new objects (the
    scalars are immutable and shared): the loader merges and overrides in place."""
    if isinstance(o, LMap):
        m = LMap((k, _copy(v)) for k, v in o.items())
        m.__dict__.update({k: dict(v) if isinstance(v, dict) else v
                           for k, v in o.__dict__.items()})
        return m
    if isinstance(o, LList):
        seq = LList(_copy(v) for v in o)
        seq.__dict__.update({k: list(v) if isinstance(v, list) else v
                             for k, v in o.__dict__.items()})
        return seq
    if isinstance(o, (str, int, float, bool, type(None))):
        return o
    import copy

    return copy.deepcopy(o)


def load_file(path: str, shown: str | None = None):
    """Load a YAML file; ``shown`` is the name used in messages (default: ``path``).

    The file is read every time; a text parsed before in this process (the same bytes, the
    same name) is not parsed again but copied (parsing is most of a diagram's load time, and
    a threshold search or sweep loads the same files for every run)."""
    shown = shown or path
    raw = read_bounded(path, shown)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise DiagramError("not UTF-8 text", shown) from None
    key = (text, shown)
    doc = _PARSED.get(key)
    if doc is None:
        doc = load_text(text, shown)
        if len(_PARSED) >= PARSED_MAX:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[key] = doc
    return _copy(doc)
