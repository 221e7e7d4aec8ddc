"""Includes that try to hang, explode or smuggle: one line, exit 2, and quickly."""
from __future__ import annotations

import os
import subprocess

import pytest

from legcosim.runner.loader import includes
from legcosim.runner.cli.commands import main

from ._cli import EXE, one_line as said_once

TAIL = "simulation: {t_end: 1, step: 0.5}\nblocks: {c: {type: clock}}\n"


def one_line(capsys, argv):
    assert main(argv) == 2
    return said_once(capsys)


def test_fifo_include_and_fifo_diagram_are_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "f.yaml")
    d = tmp_path / "d.yaml"
    d.write_text("include: [f.yaml]\n" + TAIL)
    for target, msg in ((d, f"{d}:1: include 'f.yaml': not a regular file"),
                        (tmp_path / "f.yaml", f"{tmp_path / 'f.yaml'}: not a regular file")):
        r = subprocess.run([EXE, "validate", str(target)], capture_output=True, text=True,
                           timeout=60)  # an open() of the FIFO would block forever
        assert r.returncode == 2 and r.stderr.startswith(msg), r.stderr


def test_device_include(tmp_path, capsys):
    os.symlink("/dev/zero", tmp_path / "z.yaml")
    d = tmp_path / "d.yaml"
    d.write_text("include: [z.yaml]\n" + TAIL)
    assert "include 'z.yaml': not a regular file" in one_line(capsys, ["validate", str(d)])


def test_include_bomb_is_refused(tmp_path, capsys):
    # 15 files, each including the next one 4 times: 4^14 reads without a budget
    for i in range(15):
        inc = "" if i == 14 else "include: [" + ", ".join([f"b{i + 1}.yaml"] * 4) + "]\n"
        (tmp_path / f"b{i}.yaml").write_text(inc + "params: {x%d: 1}\n" % i)
    d = tmp_path / "d.yaml"
    d.write_text("include: [b0.yaml]\n" + TAIL)
    msg = one_line(capsys, ["validate", str(d)])
    assert f"includes read more than {includes.MAX_FILES} files" in msg


def test_oversized_files(tmp_path, capsys, monkeypatch):
    from legcosim.runner.loader import yamlio

    big = tmp_path / "big.yaml"
    big.write_text("params: {x: 1}\n" + "#" * (yamlio.MAX_BYTES + 1) + "\n")
    d = tmp_path / "d.yaml"
    d.write_text("include: [big.yaml]\n" + TAIL)
    assert "file too large" in one_line(capsys, ["validate", str(d)])
    # the total over all included files is bounded as well
    monkeypatch.setattr(includes, "MAX_TOTAL_BYTES", 3000)
    for i in range(4):
        (tmp_path / f"p{i}.yaml").write_text("params: {x%d: 1}\n" % i + "#" * 1000 + "\n")
    d.write_text("include: [p0.yaml, p1.yaml, p2.yaml, p3.yaml]\n" + TAIL)
    assert "included files add up to more than 3000 bytes" in one_line(capsys, ["validate",
                                                                              str(d)])


@pytest.mark.parametrize("content, fragment", [
    ("[1, 2]\n", "a diagram must be a mapping"),
    ("just text\n", "a diagram must be a mapping"),
    ("a: [\n", "YAML syntax error"),
    ("\xff\xfe", "not UTF-8"),
])
def test_non_mapping_or_broken_include(tmp_path, capsys, content, fragment):
    (tmp_path / "x.yaml").write_bytes(content.encode("latin-1"))
    d = tmp_path / "d.yaml"
    d.write_text("include: [x.yaml]\n" + TAIL)
    assert fragment in one_line(capsys, ["validate", str(d)])
