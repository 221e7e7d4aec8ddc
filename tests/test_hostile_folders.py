"""Round two of the hardening (issue 22) on run folders: ``--force`` deletes only what
legcosim wrote, the lock file never follows a link, and a kill between the two renames that
publish a run never loses the finished run.

Each case ends in one line with exit status 2 (or 0), and every file the user had is still
there, byte for byte.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from legcosim.runner.store import folder as store
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError

from ._cli import one_line
from ._texts import lag_step


@pytest.fixture
def diag(tmp_path):
    p = tmp_path / "lag.yaml"
    p.write_text(lag_step(0.1))
    return str(p)


def snapshot(folder) -> dict:
    """Every file below ``folder`` (relative path -> bytes; links as their target)."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for f in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            p = os.path.join(root, f)
            rel = os.path.relpath(p, folder)
            out[rel] = ("link", os.readlink(p)) if os.path.islink(p) else open(p, "rb").read()
    return out


@pytest.mark.parametrize("files", [
    {"run.json": "{}", "notes.txt": "mine"},                 # a project folder
    {"run.json": '{"status": "ok"}', ".bashrc": "x", "src/a.py": "print(1)"},  # a home
    {"run.json": "{}"},                                       # a run.json someone wrote
    {"traces.csv": "time,x\n0,1\n"},                          # traces without a run.json
])
def test_force_refuses_a_folder_legcosim_did_not_write(diag, tmp_path, capsys, files):
    x = tmp_path / "x"
    for name, text in files.items():
        (x / name).parent.mkdir(parents=True, exist_ok=True)
        (x / name).write_text(text)
    before = snapshot(tmp_path)
    assert main(["run", diag, "--out", str(x), "--force"]) == 2
    line = one_line(capsys)
    assert "legcosim wrote" in line or "holds no run but other files" in line, line
    assert snapshot(tmp_path) == before  # nothing deleted, nothing added


def test_force_replaces_a_run_folder_legcosim_wrote(diag, tmp_path):
    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q", "--csv"]) == 0
    assert main(["run", diag, "--out", str(out), "-q", "--force", "--t-end", "0.05"]) == 0
    df, meta = store.read_run(str(out))
    assert len(df) == 51 and meta["status"] == "ok"
    assert sorted(os.listdir(out)) == ["run.json", "traces.parquet"]


@pytest.mark.parametrize("kind", ["symlink", "hardlink", "fifo"])
def test_a_planted_lock_file_is_never_written_through(diag, tmp_path, capsys, kind):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    lock = tmp_path / ".r.lock"
    if kind == "symlink":
        lock.symlink_to(victim)
    elif kind == "hardlink":
        os.link(victim, lock)
    else:
        os.mkfifo(lock)
    assert main(["run", diag, "--out", str(tmp_path / "r")]) == 2
    line = one_line(capsys)
    assert "the lock file" in line and ".r.lock" in line, line
    assert victim.read_text() == "precious"
    assert not (tmp_path / "r").exists()


KILL_AT_RENAME = r"""
import os, signal, sys
from legcosim.runner.store import folder as store
real = os.rename
out = os.path.abspath(sys.argv[2])
which = sys.argv[1]

def rename(src, dst):
    # killed just before the first rename (--out moved aside) or between the two (the
    # staged run not yet in place)
    if (which == "first" and src == out) or \
            (which == "second" and dst == out and not os.path.lexists(out)):
        os.kill(os.getpid(), signal.SIGKILL)
    return real(src, dst)

os.rename = rename
from legcosim.runner.cli.commands import main
sys.exit(main(sys.argv[3:]))
"""


@pytest.mark.parametrize("which", ["first", "second"])
def test_a_kill_while_publishing_never_loses_the_finished_run(diag, tmp_path, capsys, which):
    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q"]) == 0
    previous = snapshot(out)
    r = subprocess.run([sys.executable, "-c", KILL_AT_RENAME, which, str(out), "run", diag,
                        "--out", str(out), "--force", "-q", "--t-end", "0.05"],
                       env=dict(os.environ, LEGCOSIM_STREAM_INTERVAL="3600"), timeout=60,
                       capture_output=True)
    assert r.returncode == -9, r.stderr
    # the next run of the same --out puts the finished run in place (or beside it) and,
    # without --force, stops there: one line, exit 2
    assert main(["run", diag, "--out", str(out)]) == 2
    assert "already holds a run" in one_line(capsys)
    df, meta = store.read_run(str(out))
    if which == "second":  # --out was moved aside: the finished run takes its place
        assert len(df) == 51 and meta["status"] == "ok"
        assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []
    else:  # --out untouched: it stays, the finished run is kept beside it
        assert snapshot(out) == previous
        kept, kmeta = store.read_run(str(tmp_path / "r.new-1"))
        assert len(kept) == 51 and kmeta["status"] == "ok"
        assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []


def test_a_previous_run_moved_aside_comes_back_when_nothing_was_staged(diag, tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q"]) == 0
    previous = snapshot(out)
    old = tmp_path / ".r.old-abc"  # killed between the renames of a run that had no staging
    old.mkdir()
    os.rename(out, old / "run")
    (tmp_path / ".r.staging-xyz").mkdir()  # an unfinished staging folder: no run.json
    (tmp_path / ".r.staging-xyz" / "traces.parquet").write_bytes(b"PAR1")
    assert main(["run", diag, "--out", str(out)]) == 2
    assert "already holds a run" in one_line(capsys)
    assert snapshot(out) == previous
    assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []


def test_a_full_disk_says_so_and_keeps_the_earlier_run(diag, tmp_path, capsys, monkeypatch):
    from legcosim.runner.store import tracewriter

    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q"]) == 0
    previous = snapshot(out)

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(tracewriter, "_table", full)
    assert main(["run", diag, "--out", str(out), "-q", "--force"]) == 2
    line = one_line(capsys)
    assert f"no space left on the device writing {out}/traces.parquet; it is unchanged" in line
    assert snapshot(out) == previous
    assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []


@pytest.mark.parametrize("field,value,said", [
    ("units", "V", "'units' must be a mapping of signals to unit texts, not \"V\""),
    ("t_end", [1, 2], "'t_end' must be a number, not [1, 2]"),
    ("files", "x", "'files' must be a list of {name, rows, bytes, sha256}"),
    ("files", [{"name": "traces.parquet"}], "'files' must be a list"),
    ("rows", "11", "'rows' must be a whole number >= 0"),
    ("columns", 5, "'columns' must be a list of texts"),
    ("status", ["ok"], "'status' must be a text"),
])
def test_every_reader_checks_run_json_against_one_schema(diag, tmp_path, capsys, field, value,
                                                         said):
    import legcosim

    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q"]) == 0
    good = tmp_path / "good"
    shutil.copytree(out, good)
    meta = json.loads((out / "run.json").read_text())
    meta[field] = value
    (out / "run.json").write_text(json.dumps(meta))
    capsys.readouterr()
    for argv in (["compare", str(out), str(good)], ["compare", str(good), str(out)],
                 ["plot", str(out), "--signals", "lag.y", "-o", str(tmp_path / "p.png")],
                 ["export", str(out), "--csv", "-o", str(tmp_path / "x.csv")]):
        assert main(argv) == 2, argv
        line = one_line(capsys)
        assert line.startswith(f"{out}: run.json: {said}"), line
    with pytest.raises(DiagramError, match="run.json: " + re.escape(said)):
        legcosim.read(str(out))
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "x.csv").exists()
