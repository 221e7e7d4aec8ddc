"""The README stays true: every command in its ``sh`` blocks runs, as a user would run it, in
an empty folder holding only the files the README shows (a fenced block whose first line is
``# NAME``): no checkout beside it, the shipped diagrams by name."""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys

import pandas as pd
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, "README.md")
BIN = os.path.dirname(sys.executable)
# run elsewhere: `make` targets (the Makefile and CI run them), the long experiment set
# (tests/test_repro.py), and the Dask cluster commands, which take a real HOST (their options
# are checked below)
SKIP = (("make",), ("dask",), ("legcosim", "reproduce"))
CLUSTER = "tcp://HOST:8786"


def blocks(kind: str) -> list[str]:
    text = open(README, encoding="utf-8").read()
    return re.findall(rf"```{kind}\n(.*?)```", text, flags=re.S)


def commands() -> list[list[str]]:
    out = []
    for b in blocks("sh"):
        for line in b.splitlines():
            argv = shlex.split(line, comments=True)
            if argv and not any(tuple(argv[:len(s)]) == s for s in SKIP) and CLUSTER not in argv:
                out.append(argv)
    return out


def test_the_readme_shows_commands_and_files():
    cmds = commands()
    assert len(cmds) >= 7 and all(c[0] == "legcosim" for c in cmds), cmds
    named = [b.splitlines()[0] for k in ("yaml", "python") for b in blocks(k)
             if b.startswith("# ") and re.match(r"# [\w.]+\.(yaml|py)\b", b)]
    assert {"# lag.yaml", "# my_blocks.py", "# sweep.yaml"} <= {n.split(",")[0] for n in named}


def test_every_readme_command_runs(tmp_path):
    for k in ("yaml", "python"):
        for b in blocks(k):
            m = re.match(r"# ([\w.]+\.(?:yaml|py))\b", b)
            if m:
                (tmp_path / m.group(1)).write_text(b)
    env = dict(os.environ, PATH=BIN + os.pathsep + os.environ.get("PATH", ""))
    for argv in commands():
        r = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=600)
        ok = (0, 1) if argv[1] == "run" else (0,)  # a run may fail (the leg may fall)
        assert r.returncode in ok, f"{shlex.join(argv)}: {r.returncode}\n{r.stderr}"
        assert "Traceback" not in r.stderr, r.stderr
    for f in ("lag.png", "lever.png", "case1_muscle.png"):
        assert (tmp_path / f).read_bytes()[:4] == b"\x89PNG", f
    assert (tmp_path / "runs" / "m60" / "run.json").exists()
    rows = pd.read_csv(tmp_path / "sweep" / "results.csv")
    assert list(rows["diagram"]) == ["case1_conventional"] * 2 + ["case1_muscle"] * 2
    # the conventional leg carries 43 N (its calibration), the muscle leg 68 N: at 60 N only
    # the conventional one falls, and a run that passes kept its hip within the 1 cm bound
    assert list(rows["status"]) == ["ok", "failed", "ok", "ok"], rows
    ok = rows["status"] == "ok"
    assert (rows.loc[ok, "error_hip"] < 0.01).all() and (rows.loc[~ok, "error_hip"] > 5e-3).all()


@pytest.mark.parametrize("argv, option", [(["dask", "scheduler", "--help"], "--port"),
                                          (["dask", "worker", "--help"], "--nworkers")])
def test_the_dask_commands_exist(argv, option):
    r = subprocess.run([os.path.join(BIN, argv[0]), *argv[1:]], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and option in r.stdout
