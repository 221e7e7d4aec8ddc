"""Where diagram files come from: the user's files, the shipped diagrams, includes and
``python:`` block files.

* A diagram is a file path, or the name of a shipped diagram (``case1_muscle``, or
  ``legcosim:case1_muscle.yaml``).
* ``include:`` entries are paths relative to the including file, absolute paths, or
  ``legcosim:PATH`` for a file shipped with legcosim (``legcosim:parts/legs.yaml``,
  ``legcosim:case1_muscle.yaml``), read from the installed ``legcosim.diagrams`` package, so
  they work after a non-editable install too. A relative name not found beside the including
  file is looked up in the folders of the ``LEGCOSIM_PATH`` environment variable.
* Every file read for one diagram counts against a budget (files and bytes), so that an
  "include bomb" (files that include the next one many times) is refused quickly.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import stat
import sys
from importlib import resources

from legcosim.runner.core.errors import DiagramError

PREFIX = "legcosim:"
MAX_FILES = 200                # files read for one diagram (includes counted each time)
MAX_TOTAL_BYTES = 20_000_000   # bytes read for one diagram
YAML_EXT = (".yaml", ".yml")


def shipped_root() -> str:
    """The folder of the shipped diagrams (inside the installed package)."""
    return os.path.realpath(str(resources.files("legcosim.diagrams")))


def shipped() -> list[tuple[str, str, str]]:
    """``(name, path, first comment line)`` of every shipped diagram."""
    root = shipped_root()
    out = []
    for f in sorted(os.listdir(root)):
        if f.endswith(".yaml"):
            p = os.path.join(root, f)
            words = []
            with open(p, encoding="utf-8") as fh:
                for line in fh:  # the first sentence of the leading comment
                    if not line.startswith("#") or line.startswith("#  "):
                        break
                    words.append(line.lstrip("#").strip())
                    if words[-1].endswith("."):
                        break
            desc = " ".join(words)
            desc = re.split(r"\.\s+(?=[A-Z])", desc)[0].rstrip(".:")
            if len(desc) > 160:  # a long first sentence: up to its first colon outside ()
                depth = 0
                for i, ch in enumerate(desc):
                    depth += (ch == "(") - (ch == ")")
                    if ch == ":" and depth == 0 and desc[i + 1:i + 2] == " ":
                        desc = desc[:i]
                        break
            out.append((f[:-5], p, desc))
    return out


def _shipped_path(rel: str, shown: str, line: int | None) -> str:
    root = shipped_root()
    p = os.path.realpath(os.path.join(root, rel))
    if os.path.commonpath([p, root]) != root:
        raise DiagramError(f"'{PREFIX}{rel}' is outside the shipped diagrams", shown, line)
    return p


def _shown_for(real: str, via_shipped: bool, including_shown: str) -> str:
    root = shipped_root()
    if via_shipped and os.path.commonpath([real, root]) == root:
        return PREFIX + os.path.relpath(real, root).replace(os.sep, "/")
    if os.path.isabs(including_shown):
        return real
    return os.path.relpath(real, os.getcwd())


def resolve_diagram(arg: str) -> tuple[str, str]:
    """``(path to open, name for messages)`` of the diagram the user named."""
    if arg.startswith(PREFIX):
        rel = arg[len(PREFIX):]
        return _shipped_path(rel, arg, None), arg
    if os.path.exists(arg):
        return arg, arg
    names = [n for n, _, _ in shipped()]
    if os.sep in arg or "/" in arg or arg.endswith(YAML_EXT):
        stem = os.path.splitext(os.path.basename(arg))[0]
        if stem in names:  # diagrams/case1_muscle.yaml outside a checkout
            raise DiagramError(f"no such file; the shipped diagram '{stem}' is found by its "
                               f"name alone: `legcosim run {stem}`", arg)
        return arg, arg
    if arg in names:
        return _shipped_path(arg + ".yaml", arg, None), f"{PREFIX}{arg}.yaml"
    from legcosim.blocks.base import did_you_mean

    raise DiagramError(f"no such file, nor a shipped diagram{did_you_mean(arg, names)} "
                       "(`legcosim diagrams` lists them)", arg)


def resolve_include(item: str, including_real: str, including_shown: str,
                    line: int | None) -> tuple[str, str]:
    """``(real path, shown name)`` of an ``include:`` entry of ``including_real``."""
    if item.startswith(PREFIX):
        real = _shipped_path(item[len(PREFIX):], including_shown, line)
        return real, _shown_for(real, True, including_shown)
    via_shipped = including_shown.startswith(PREFIX)
    if os.path.isabs(item):
        return os.path.realpath(item), item
    target = os.path.join(os.path.dirname(including_real), item)
    if not os.path.exists(target):
        for d in os.environ.get("LEGCOSIM_PATH", "").split(os.pathsep):
            if d and os.path.exists(os.path.join(d, item)):
                target = os.path.join(d, item)
                break
    real = os.path.realpath(target)
    return real, _shown_for(real, via_shipped, including_shown)


def check_regular(path: str, shown: str, line: int | None = None, what: str = "") -> None:
    """Refuse FIFOs, devices and sockets before anything opens them (open() could block)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise DiagramError(f"{what}no such file", shown, line) from None
    except OSError as e:
        raise DiagramError(f"{what}cannot read: {e.strerror}", shown, line) from None
    if stat.S_ISDIR(st.st_mode):
        raise DiagramError(f"{what}is a directory, not a diagram file", shown, line)
    if not stat.S_ISREG(st.st_mode):
        raise DiagramError(f"{what}not a regular file (a FIFO, device or socket)", shown, line)


class Budget:
    """Files and bytes read for one diagram."""

    def __init__(self, max_files: int | None = None, max_bytes: int | None = None):
        self.files = 0
        self.bytes = 0
        self.max_files = MAX_FILES if max_files is None else max_files
        self.max_bytes = MAX_TOTAL_BYTES if max_bytes is None else max_bytes

    def take(self, real: str, shown: str, line: int | None) -> None:
        self.files += 1
        self.bytes += os.path.getsize(real)
        if self.files > self.max_files:
            raise DiagramError(f"includes read more than {self.max_files} files (an include "
                               "that includes others many times?)", shown, line)
        if self.bytes > self.max_bytes:
            raise DiagramError(f"included files add up to more than {self.max_bytes} bytes",
                               shown, line)


def load_python(path: str, shown: str, line: int | None):
    """Run a ``python:`` file and return the Block classes it defines (a module named after
    the file's real path, so that loading it twice reuses it)."""
    from legcosim.blocks import module_blocks

    real = os.path.realpath(path)
    check_regular(real, shown, line, f"python '{os.path.basename(path)}': ")
    if not real.endswith(".py"):
        raise DiagramError(f"python '{os.path.basename(path)}': not a .py file", shown, line)
    name = "legcosim_user_" + hashlib.sha256(real.encode()).hexdigest()[:16]
    mtime = os.stat(real).st_mtime_ns
    mod = sys.modules.get(name)
    if mod is None or getattr(mod, "__legcosim_mtime__", None) != mtime:
        spec = importlib.util.spec_from_file_location(name, real)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        try:
            spec.loader.exec_module(mod)
        except BaseException as e:  # noqa: BLE001 - the user's code failed; one line
            sys.modules.pop(name, None)
            if isinstance(e, KeyboardInterrupt):
                raise
            tb = e.__traceback__
            where = ""
            while tb is not None:
                if tb.tb_frame.f_code.co_filename == real:
                    where = f" (line {tb.tb_lineno})"
                tb = tb.tb_next
            text = str(e).splitlines()[0] if str(e) else ""
            if isinstance(e, SyntaxError) and e.filename == real:
                where, text = f" (line {e.lineno})", e.msg
            raise DiagramError(f"python '{os.path.basename(path)}'{where}: "
                               f"{type(e).__name__}: {text}", shown, line) from None
        mod.__legcosim_mtime__ = mtime
    classes = module_blocks(mod)
    if not classes:
        raise DiagramError(f"python '{os.path.basename(path)}' defines no Block subclass with "
                           "a type_name", shown, line)
    return classes


def copy_shipped(dest: str, force: bool = False) -> list[str]:
    """Copy the shipped diagrams with their parts and parameter files into ``dest``."""
    import shutil

    root = shipped_root()
    files = []
    for dirpath, _, names in os.walk(root):
        for f in sorted(names):
            if f.endswith(YAML_EXT):
                files.append(os.path.relpath(os.path.join(dirpath, f), root))
    files.sort()
    if os.path.exists(dest) and not os.path.isdir(dest):
        raise DiagramError("exists and is not a folder", dest)
    taken = [f for f in files if os.path.exists(os.path.join(dest, f))]
    if taken and not force:
        raise DiagramError(f"already holds {taken[0]} (and {len(taken) - 1} more of the "
                           "shipped files); use --force to overwrite", dest)
    out = []
    for f in files:
        target = os.path.join(dest, f)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(os.path.join(root, f), target)
        out.append(target)
    return out
