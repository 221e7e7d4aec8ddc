"""The run folder is a transaction: one whole run or the previous state, never a mix.

Each attack of the hardening issue on the run folder, with its one-line error and status.
"""
from __future__ import annotations

import json
import os
import shutil
import time

import numpy as np
import pandas as pd
import pytest

from legcosim.runner.store import folder as store
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError

from ._cli import EXE, one_line
from ._texts import lag_step


@pytest.fixture
def diag(tmp_path):
    p = tmp_path / "lag.yaml"
    p.write_text(lag_step(1.0))
    return str(p)


def hidden(folder):
    return [f for f in os.listdir(folder) if f.startswith(".")]


def test_published_run_lists_rows_and_checksums(diag, tmp_path):
    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q"]) == 0
    meta = json.loads((out / "run.json").read_text())
    df = pd.read_parquet(out / "traces.parquet")
    assert len(df) == 1001  # t = 0, 1 ms, ..., 1 s
    for f in meta["files"]:
        assert f["rows"] == 1001
        assert f["sha256"] == store._sha256(str(out / f["name"]))
        assert f["bytes"] == os.path.getsize(out / f["name"])
    assert meta["columns"] == list(df.columns)
    assert hidden(tmp_path) == []  # no staging folder, no lock left


def test_second_writer_is_refused_naming_the_owner(diag, tmp_path, capsys):
    out = str(tmp_path / "r")
    with store.RunFolder(out):
        assert main(["run", diag, "--out", out, "--force"]) == 2
        assert one_line(capsys) == (f"<command line>: --out {out}: another legcosim process "
                                    f"(pid {os.getpid()}) is writing this run folder")
    assert hidden(tmp_path) == []
    assert main(["run", diag, "--out", out, "-q"]) == 0  # the lock is gone with its owner


def test_force_is_checked_again_at_publish(tmp_path):
    out = tmp_path / "r"
    rf = store.RunFolder(str(out))
    out.mkdir()  # someone else writes a run there while we simulate (without the lock)
    (out / "run.json").write_text("{}")
    df = pd.DataFrame({"time": [0.0, 1.0], "x": [1.0, 2.0]})
    with pytest.raises(DiagramError, match="already holds a run.*changed during the run.*kept "
                       "in .*r.new-1"):
        rf.publish(lambda d: store.write_files(d, df, {"status": "ok"}))
    rf.close()
    assert (out / "run.json").read_text() == "{}"  # theirs untouched
    kept, _ = store.read_run(str(tmp_path / "r.new-1"))  # ours kept whole
    assert kept["x"].tolist() == [1.0, 2.0]


def test_traces_without_run_json_need_force_and_are_not_ours(diag, tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    (out / "traces.csv").write_text("time,x\n0,1\n")
    assert main(["run", diag, "--out", str(out)]) == 2
    assert "already holds a run (traces.csv; use --force" in one_line(capsys)
    # no run.json of legcosim's lists it: --force does not replace what legcosim did not write
    assert main(["run", diag, "--out", str(out), "--force", "-q"]) == 2
    assert "not written by legcosim" in one_line(capsys)
    assert (out / "traces.csv").read_text() == "time,x\n0,1\n"


def test_force_replaces_the_run_legcosim_wrote_and_keeps_the_users_files(diag, tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", diag, "--out", str(out), "-q", "--csv"]) == 0
    (out / "hip.png").write_bytes(b"x")  # files of the user's in it: kept, as they are
    (out / "notes").mkdir()
    (out / "notes" / "a.txt").write_text("mine")
    assert main(["run", diag, "--out", str(out), "--force", "-q", "--t-end", "0.5"]) == 0
    # the run's files replaced (traces.csv went: this run wrote none), the user's kept
    assert sorted(os.listdir(out)) == ["hip.png", "notes", "run.json", "traces.parquet"]
    assert (out / "hip.png").read_bytes() == b"x"
    assert (out / "notes" / "a.txt").read_text() == "mine"
    assert len(pd.read_parquet(out / "traces.parquet")) == 501
    assert hidden(tmp_path) == []


@pytest.mark.parametrize("make,fragment", [
    (lambda t: "", "--out: empty folder name"),
    (lambda t: str(t / "file.txt" / "r"), "cannot create"),
    (lambda t: str(t / "file.txt"), "exists and is not a folder"),
    (lambda t: str(t / "other"), "holds no run but other files (notes.txt)"),
    (lambda t: ".", "is the current folder"),
])
def test_impossible_out_is_refused_before_simulating(tmp_path, capsys, make, fragment,
                                                      monkeypatch):
    long = tmp_path / "long.yaml"
    long.write_text(lag_step(5000.0))  # minutes, if it were simulated
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    t0 = time.monotonic()
    assert main(["run", str(long), "--out", make(tmp_path)]) == 2
    assert time.monotonic() - t0 < 10
    assert fragment in one_line(capsys)
    assert (tmp_path / "other" / "notes.txt").read_text() == "mine"


def test_unwritable_meta_leaves_no_half_run(tmp_path):
    out = tmp_path / "r"
    df = pd.DataFrame({"time": [0.0], "x": [1.0]})
    store.write_run(str(out), df, {"status": "ok"})
    before = {f: (out / f).read_bytes() for f in os.listdir(out)}

    class Bad:  # json cannot write it: the publish fails before anything is renamed
        def __repr__(self):
            raise OSError(28, "No space left on device")
    with pytest.raises(DiagramError, match="no space left on the device writing the run; "
                       ".* is unchanged"):
        store.write_run(str(out), pd.DataFrame({"time": [0.0, 1.0], "x": [5.0, 6.0]}),
                        {"status": "ok", "p": Bad()}, force=True)
    assert {f: (out / f).read_bytes() for f in os.listdir(out)} == before
    assert hidden(tmp_path) == []


def test_non_finite_parameters_are_written_as_text(tmp_path):
    out = tmp_path / "r"
    df = pd.DataFrame({"time": [0.0], "x": [1.0]})
    store.write_run(str(out), df, {"status": "ok", "parameters": {"f": {"k": float("nan"),
                                                                         "v": np.array([np.inf])}}})
    meta = json.loads((out / "run.json").read_text())
    assert meta["parameters"]["f"] == {"k": "nan", "v": ["inf"]}


def test_compare_and_plot_refuse_mixed_and_incomplete_folders(diag, tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", diag, "--out", str(a), "-q"]) == 0
    assert main(["run", diag, "--out", str(b), "-q", "--t-end", "0.5"]) == 0
    assert main(["compare", str(a), str(a)]) == 0
    capsys.readouterr()
    mixed = tmp_path / "mixed"
    shutil.copytree(a, mixed)
    shutil.copy(b / "traces.parquet", mixed / "traces.parquet")  # new traces, old run.json
    assert main(["compare", str(mixed), str(a)]) == 2
    assert one_line(capsys) == (f"{mixed}: traces.parquet does not match run.json (another "
                                "run's file, or changed since): a mixed folder")
    partial = tmp_path / "partial"
    shutil.copytree(a, partial)
    (partial / "run.json").unlink()
    assert main(["plot", str(partial), "--signals", "lag.y", "-o", str(tmp_path / "p.png")]) == 2
    assert "traces but no run.json: an incomplete run" in one_line(capsys)
    assert main(["compare", str(partial), str(a), "--incomplete"]) == 0  # asked for


@pytest.mark.parametrize("content,fragment", [
    (b"", "traces.csv is empty"),
    (b"t,x\n0,1\n", "traces.csv has no 'time' column"),
    (b"time,x\nabc,1\n", "column 'time' is not numeric"),
])
def test_compare_on_broken_trace_files(diag, tmp_path, capsys, content, fragment):
    bad = tmp_path / "traces.csv"
    bad.write_bytes(content)
    assert main(["compare", str(bad), str(bad)]) == 2
    assert fragment in one_line(capsys)


def test_compare_on_corrupt_parquet(diag, tmp_path, capsys):
    a = tmp_path / "a"
    assert main(["run", diag, "--out", str(a), "-q"]) == 0
    raw = (a / "traces.parquet").read_bytes()
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(raw[: len(raw) // 2])
    assert main(["compare", str(bad), str(a)]) == 2
    assert "cannot read bad.parquet" in one_line(capsys)


def test_plot_bounds(diag, tmp_path, capsys):
    a = tmp_path / "a"
    assert main(["run", diag, "--out", str(a), "-q"]) == 0
    t0 = time.monotonic()
    assert main(["plot", str(a), "--signals", *(["lag.y"] * 2000), "-o",
                 str(tmp_path / "p.png")]) == 2
    assert time.monotonic() - t0 < 5
    assert "2000 subplots; at most 100" in one_line(capsys)
    (tmp_path / "f").write_text("a file")
    assert main(["plot", str(a), "--signals", "lag.y", "-o", str(tmp_path / "f" / "x.png")]) == 2
    assert "is not a folder" in one_line(capsys)


def test_sigkill_keeps_the_previous_run_and_the_next_run_cleans_up(tmp_path):
    import signal
    import subprocess

    d = tmp_path / "long.yaml"
    d.write_text(lag_step(5000.0))
    out = tmp_path / "r"
    assert subprocess.run([EXE, "run", str(d), "--out", str(out), "--t-end", "0.5", "-q"]
                          ).returncode == 0
    before = (out / "traces.parquet").read_bytes()
    # killed before its first streamed flush (runner.store.stream): the earlier run stays whole
    p = subprocess.Popen([EXE, "run", str(d), "--out", str(out), "--force", "-q"],
                         env=dict(os.environ, LEGCOSIM_STREAM_INTERVAL="3600"))
    deadline = time.monotonic() + 60
    while not any(f.startswith(".r.staging-") for f in os.listdir(tmp_path)):
        assert time.monotonic() < deadline and p.poll() is None
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGKILL)
    p.wait(60)
    assert (out / "traces.parquet").read_bytes() == before  # the previous run, untouched
    df, meta = store.read_run(str(out))
    assert len(df) == 501 and meta["status"] == "ok"
    assert any(f.startswith(".r.staging-") for f in hidden(tmp_path))  # the killed one's
    assert main(["run", str(d), "--out", str(out), "--force", "-q", "--t-end", "0.2"]) == 0
    assert hidden(tmp_path) == []  # its leftovers removed under the lock
    assert len(store.read_run(str(out))[0]) == 201


SLOW_SETUP = '''
import time
from legcosim.blocks import Block, Port


class slow_setup(Block):
    """Sleeps 0.3 s in setup, then passes its input through."""
    type_name = "slow_setup"
    kind = "function"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)

    def setup(self):
        time.sleep(0.3)

    def outputs(self, t, u):
        return (u,)
'''


def test_run_json_keeps_the_setup_out_of_the_engine_wall(tmp_path, monkeypatch):
    # wall_s is the stepping loop's (as a peer's run() is timed); setup_s holds the 0.3 s
    (tmp_path / "b.py").write_text(SLOW_SETUP)
    (tmp_path / "d.yaml").write_text(
        "python: [b.py]\nsimulation: {t_end: 0.01, step: 1.0e-3}\n"
        "blocks: {c: {type: clock}, s: {type: slow_setup}}\nconnections: [c.t -> s.u]\n")
    monkeypatch.chdir(tmp_path)
    assert main(["run", "d.yaml", "--out", "r", "-q", "--engine", "python"]) == 0
    _, meta = store.read_run("r")
    assert meta["setup_s"] >= 0.3 and 0.0 < meta["wall_s"] < 0.3, meta
