"""The layering of ARCHITECTURE.md, checked on the source: what each layer may import and do.

- ``blocks/`` knows nothing of files, YAML, the command line or the runner;
- ``runner/`` knows no leg block and no experiment (``blocks.leg``, ``repro``);
- ``repro/`` uses only public names (no ``_private`` import from legcosim);
- the library never prints or exits: only the thin CLI modules do;
- no Python file in ``blocks/``, ``runner/`` or ``repro/`` is over 600 lines;
- no function in ``blocks/``, ``runner/`` or ``repro/`` is over 100 lines, and no import
  circle joins their modules (imports inside functions count);
- ``runner/`` is laid out by concern as ARCHITECTURE.md's table says.
"""
import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("blocks", "runner", "repro")
CLI = ("runner/cli/", "repro/cli.py")  # the thin CLI modules (print and exit)
MAX_LINES = 600
MAX_FUNCTION_LINES = 100


def _files(layer: str) -> list[Path]:
    return sorted(p for p in (ROOT / layer).rglob("*.py") if "__pycache__" not in p.parts)


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return "legcosim." + ".".join(parts)


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """``(absolute module, imported names, line)`` of every import in the file."""
    tree = ast.parse(path.read_text())
    pkg = _module_name(path).split(".")
    if path.name != "__init__.py":
        pkg = pkg[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((mod, [a.name for a in node.names], node.lineno))
    return out


def _calls(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else (
                f"{f.value.id}.{f.attr}" if isinstance(f, ast.Attribute)
                and isinstance(f.value, ast.Name) else "")
            found.append((name, node.lineno))
    return found


def _rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


def test_the_layers_exist():
    for layer in LAYERS:
        assert len(_files(layer)) >= 5, layer


def test_blocks_know_no_files_yaml_cli_or_runner():
    banned = ("legcosim.runner", "legcosim.repro", "yaml", "argparse", "pathlib", "shutil",
              "tempfile")
    bad = [f"{_rel(p)}:{line}: imports {mod}" for p in _files("blocks")
           for mod, _, line in _imports(p)
           if any(mod == b or mod.startswith(b + ".") for b in banned)]
    bad += [f"{_rel(p)}:{line}: calls {name}()" for p in _files("blocks")
            for name, line in _calls(p) if name in ("open", "os.remove", "os.replace")]
    assert not bad, "\n".join(bad)


def test_runner_knows_no_leg_block_and_no_experiment():
    bad = [f"{_rel(p)}:{line}: imports {mod}" for p in _files("runner")
           for mod, _, line in _imports(p)
           if mod.startswith("legcosim.blocks.leg") or mod.startswith("legcosim.repro")]
    assert not bad, "\n".join(bad)


def test_repro_uses_only_public_names():
    bad = []
    for p in _files("repro"):
        for mod, names, line in _imports(p):
            if not mod.startswith("legcosim.") or mod.startswith("legcosim.repro"):
                continue
            private = [n for n in names if n.startswith("_")]
            if private or any(part.startswith("_") for part in mod.split(".")):
                bad.append(f"{_rel(p)}:{line}: from {mod} import {', '.join(names)}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("layer", LAYERS)
def test_the_library_never_prints_or_exits(layer):
    bad = [f"{_rel(p)}:{line}: {name}()" for p in _files(layer) if not _rel(p).startswith(CLI)
           for name, line in _calls(p) if name in ("print", "exit", "sys.exit", "os._exit")]
    assert not bad, "\n".join(bad)


def test_no_file_over_600_lines():
    long = {_rel(p): n for layer in LAYERS for p in _files(layer)
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"over {MAX_LINES} lines (split along a seam): {long}"




def _docstrings(tree) -> set[int]:
    """ids of the docstring constants of a module, its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def _is_code(text: str) -> bool:
    """Whether ``text`` parses as Python statements one of which assigns, branches, returns
    or raises (block behaviour held as a string)."""
    try:
        tree = ast.parse(text)
    except SyntaxError:
        return False
    return any(isinstance(n, (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.If, ast.Return,
                              ast.Raise)) for n in ast.walk(tree))


def test_no_block_holds_behaviour_as_source_strings():
    """Block behaviour is Python functions (blocks/kernel.py), never code in strings."""
    found = []
    for p in _files("blocks"):
        tree = ast.parse(p.read_text())
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                    id(node) not in docs and _is_code(node.value):
                found.append(f"{p.relative_to(ROOT)}:{node.lineno}")
            elif isinstance(node, ast.JoinedStr):  # an f-string that makes a statement
                parts = "".join(v.value if isinstance(v, ast.Constant) else "x"
                                for v in node.values)
                if _is_code(parts):
                    found.append(f"{p.relative_to(ROOT)}:{node.lineno}")
    assert found == []
    assert _is_code("y0 = u0 * self.K") and not _is_code("a plain sentence: y = K u")


def test_nothing_runs_strings_as_code():
    """No ``exec``/``eval``/``compile`` of source anywhere in the library."""
    found = []
    for layer in LAYERS:
        for p in _files(layer):
            for node in ast.walk(ast.parse(p.read_text())):
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                        node.func.id in ("exec", "eval", "compile"):
                    found.append(f"{p.relative_to(ROOT)}:{node.lineno}: {node.func.id}")
    assert found == []


# -- runner/ by concern (ARCHITECTURE.md's drawing and table) --------------------------------

def _allowed() -> dict[str, set[str]]:
    """ARCHITECTURE.md's table: sub-package -> the sub-packages it may import (``core``
    always; ``every sub-package [but X]`` as written)."""
    text = (ROOT / "ARCHITECTURE.md").read_text()
    rows = re.findall(r"^\| `(\w+)` \| (.+?) \|$", text, re.M)
    subs = {name for name, _ in rows}
    out = {}
    for name, may in rows:
        if may.startswith("every sub-package"):
            but = set(re.findall(r"but `(\w+)`", may))
            out[name] = subs - but - {name}
        else:
            out[name] = set(re.findall(r"`(\w+)`", may)) | ({"core"} - {name})
    return out


def test_runner_has_at_most_ten_entries_each_a_concern_architecture_names():
    entries = sorted(p.name for p in (ROOT / "runner").iterdir()
                     if p.name not in ("__init__.py", "__pycache__"))
    allowed = _allowed()
    assert len(entries) <= 10, entries
    assert set(entries) == set(allowed), (entries, sorted(allowed))
    for e in entries:  # a package whose docstring says what it owns and may import
        doc = ast.get_docstring(ast.parse((ROOT / "runner" / e / "__init__.py").read_text()))
        assert doc and ("May import" in doc or "may import" in doc), e


def _sub(mod: str) -> str | None:
    parts = mod.split(".")
    return parts[2] if len(parts) > 2 and parts[:2] == ["legcosim", "runner"] else None


def _module_edges() -> dict[str, set[str]]:
    """module -> the modules of blocks/, runner/, repro/ it imports, anywhere in the file
    (``from X import a``: the module ``X.a`` when there is one, else ``X``)."""
    files = {_module_name(p): p for layer in LAYERS for p in _files(layer)}
    edges: dict[str, set[str]] = {m: set() for m in files}
    for m, p in files.items():
        for mod, names, _ in _imports(p):
            for target in ([f"{mod}.{n}" for n in names] or [mod]):
                t = target if target in files else mod
                while t and t not in files:
                    t = t.rpartition(".")[0]
                if t and t != m:
                    edges[m].add(t)
    return edges


def test_subpackages_of_runner_import_only_what_architecture_allows():
    allowed = _allowed()
    bad = []
    for p in _files("runner"):
        me = _sub(_module_name(p))
        if me is None:
            continue
        for mod, names, line in _imports(p):
            for target in [mod] + [f"{mod}.{n}" for n in names]:
                other = _sub(target)
                if other and other != me and other in allowed and other not in allowed[me]:
                    bad.append(f"{_rel(p)}:{line}: {me} imports {other}")
    assert not bad, "\n".join(sorted(set(bad)))


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle_between_modules():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    assert _cycles(_module_edges()) == []


def test_no_function_over_100_lines():
    long = []
    for layer in LAYERS:
        for p in _files(layer):
            for node in ast.walk(ast.parse(p.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                        (n := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES:
                    long.append(f"{_rel(p)}:{node.lineno}: {node.name} ({n} lines)")
    assert not long, "split along its seams:\n" + "\n".join(long)


def test_an_fmu_exported_before_the_layout_imports_its_slave_by_the_old_path():
    """An FMU written by ``export-fmu`` names its slave class by module path; those of
    earlier versions keep running (runner/__init__.py)."""
    import importlib

    old = importlib.import_module("legcosim.runner.fmu_slave")
    new = importlib.import_module("legcosim.runner.fmu.export.slave")
    assert old is new and old.BlockSlave is new.BlockSlave
    assert importlib.import_module("legcosim.runner.fmu_slave3") is \
        importlib.import_module("legcosim.runner.fmu.export.slave3")
