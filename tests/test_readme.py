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
    compared = []
    for argv in commands():
        r = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=600)
        # a run may fail (the leg may fall), and runs compared may differ
        ok = (0, 1) if argv[1] in ("run", "compare") else (0,)
        assert r.returncode in ok, f"{shlex.join(argv)}: {r.returncode}\n{r.stderr}"
        assert "Traceback" not in r.stderr, r.stderr
        if argv[1] == "compare":
            compared.append(r.stdout.splitlines())
    for f in ("lag.png", "lever.png", "case1_muscle.png", "hip_error.png"):
        assert (tmp_path / f).read_bytes()[:4] == b"\x89PNG", f
    # the conventional leg fails at 50 N, the muscle leg does not: compare says so, and when
    # they first part, in at most 15 lines
    (summary,) = compared
    assert len(summary) <= 15, summary
    assert summary[0].startswith("A = runs/c50: failed at t = ") and "in block 'fail'" in \
        summary[0]
    assert summary[1] == "B = runs/m50: ok, ran to t = 1 s"
    assert any(line.startswith("first beyond the tolerance: t = ") for line in summary)
    assert summary[-1].endswith("the runs differ")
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


def python_examples() -> list[str]:
    """The README's Python blocks that are no file of their own (``# NAME.py``)."""
    return [b for b in blocks("python") if not re.match(r"# [\w.]+\.py\b", b)]


def test_the_readme_python_examples_run(tmp_path):
    """Each Python example runs as a user would run it (a fresh folder, the installed
    package), and says what the README says it does."""
    (example,) = python_examples()
    r = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    from importlib.metadata import version

    out = r.stdout.splitlines()
    assert out[0] == f"legcosim {version('legcosim')}"
    assert out[1].startswith("ok largest hip x error ") and out[1].endswith(" s")
    status, failed_at, block = out[2].split()
    assert status == "failed" and 0.3 < float(failed_at) < 1.0 and block == "fail"
    summary = out[3:out.index(next(x for x in out if x.endswith("the runs differ"))) + 1]
    assert summary[0].startswith("A = case1_conventional: failed at t = ") and \
        len(summary) <= 15
    assert (tmp_path / "c50_hip.png").read_bytes()[:4] == b"\x89PNG"
    rows = out[len(summary) + 3:]
    assert rows[0].split() == ["force.F", "status", "failed_at"]
    assert [x.split()[:2] for x in rows[1:]] == [["40", "ok"], ["60", "failed"]]
