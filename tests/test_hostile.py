"""The hostile-diagram corpus: every file gets one line, exit status 2, no traceback.

Each file in tests/hostile/ starts with ``# expect: LINE: fragment`` (``-`` for any line).
"""
from __future__ import annotations

import glob
import os
import re
import subprocess

import pytest

from legcosim.runner.cli.commands import main

from ._cli import EXE

HERE = os.path.join(os.path.dirname(__file__), "hostile")
FILES = sorted(f for f in glob.glob(os.path.join(HERE, "[0-9]*.yaml")) if os.path.isfile(f))


def expectation(path):
    with open(path, "rb") as f:
        first = f.readline().decode("utf-8", "replace")
    m = re.match(r"# expect: (\S+): (.*)", first)
    assert m, f"{path}: no expectation header"
    return m.group(1), m.group(2).strip()


def test_corpus_is_large():
    assert len(FILES) >= 40


@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_hostile_diagram(path, capsys):
    line, fragment = expectation(path)
    for cmd in (["validate", path], ["run", path]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        msg = err.strip()
        if line == "-":  # the line is not fixed, or the problem is in an included file
            assert re.match(r"^\S+?(:\d+)?: ", msg), msg
        else:
            assert msg.startswith(f"{path}:{line}: "), msg
        assert fragment in msg, msg


def test_directory_instead_of_a_file(capsys):
    d = os.path.join(HERE, "57_directory.yaml")
    assert main(["run", d]) == 2
    assert capsys.readouterr().err.strip() == f"{d}: is a directory, not a diagram file"


def test_no_traceback_from_the_process():
    for path in FILES[:5] + FILES[-5:]:
        r = subprocess.run([EXE, "run", path], capture_output=True, text=True)
        assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1
