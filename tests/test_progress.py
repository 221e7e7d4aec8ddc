"""Progress bars of `threshold` and `reproduce`: on a terminal a tqdm bar counts the runs; in a
pipe nothing but the result is written."""
from __future__ import annotations

import fcntl
import io
import json
import os
import pty
import struct
import subprocess
import sys
import termios

import pytest

from legcosim.repro import report
from legcosim.runner.cli.commands import main

from ._cli import EXE
from ._texts import lag_file

SHORT = report.Config(lo=10.0, hi=20.0, tol=5.0, t_end=0.05, groups=("torques",),
                      figures=False, calibrate=False, mono_threshold=False,
                      sensitivity=False, future=False)


def _threshold_cmd(tmp_path):
    return [EXE, "threshold", lag_file(tmp_path, 1.0), "--param", "u.after", "--lo", "0.5",
            "--hi", "3", "--tol", "0.01", "--workers", "1"]


def test_threshold_in_a_pipe_writes_only_the_result(tmp_path):
    r = subprocess.run(_threshold_cmd(tmp_path) + ["--json"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stderr == ""
    d = json.loads(r.stdout)
    assert d["runs"] >= 8


def test_threshold_on_a_terminal_shows_the_runs(tmp_path):
    master, slave = pty.openpty()
    # a terminal of 100 columns (a new pty has 0: tqdm would draw a bar of no width)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen(_threshold_cmd(tmp_path), stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    err = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:   # the child closed the terminal
            break
        if not chunk:
            break
        err += chunk
    out, _ = p.communicate(timeout=300)
    os.close(master)
    assert p.returncode == 0 and out.decode().startswith("threshold u.after = ")
    assert b"u.after" in err and b"run" in err   # tqdm's bar: "u.after: 12run [...]"


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("terminal", [False, True])
def test_reproduce_progress_only_on_a_terminal(tmp_path, monkeypatch, capsys, terminal):
    monkeypatch.setattr(report, "FULL", SHORT)      # the real experiment set, 0.05 s runs
    if terminal:
        monkeypatch.setattr(sys, "stderr", _Terminal())
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--workers", "1"]) == 0
    cap = capsys.readouterr()
    assert cap.out == str(tmp_path / "r" / "README.md") + "\n"
    details = json.loads((tmp_path / "r" / "details.json").read_text())
    runs = details["run_count"]["total"]
    assert runs == len(details["runs"]) + details["run_count"]["searches"] > len(details["runs"])
    if terminal:
        text = sys.stderr.getvalue()
        assert "thresholds" in text and f"{runs}run" in text.replace(" ", "")
    else:
        assert cap.err == ""
