"""Streaming a run to disk while it runs: the engine's per-chunk hook (both loops), the
partial run folder a killed process leaves, and what compare/plot say about it."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from legcosim.runner.engine import jit

from ._loops import lag_system


def collect(engine, t_end, chunk, log_step=None):
    s = lag_system()
    s.log_step = log_step
    seen = []

    def on_chunk(T, j, columns):
        seen.append((j, T[:j].copy(), list(columns)))

    res = s.run(t_end=t_end, engine=engine, chunk=chunk, on_chunk=on_chunk)
    return res, seen


ENGINES = ["python"] + (["compiled"] if jit.available() else [])


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("log_step", [None, 3e-3])
def test_each_chunk_hands_over_its_final_rows(engine, log_step):
    res, seen = collect(engine, 1.0, chunk=97, log_step=log_step)
    assert res.ok and res.info["engine"] == engine
    final = res.traces.to_numpy()
    n_ticks = 1000
    assert seen[0][0] == 0  # once before the first tick: the array and its columns
    assert len(seen) == 1 + -(-(n_ticks + 1) // 97)  # then every chunk, the last one too
    js = [j for j, _, _ in seen]
    assert js == sorted(js) and js[-1] == len(final)
    for j, rows, cols in seen:
        assert cols == list(res.traces.columns)
        # rows handed over are never rewritten later: bit-identical to the final traces
        assert np.array_equal(rows.view(np.int64), final[:j].view(np.int64))
    # the rows are the run's logged ticks, in order
    le = 1 if log_step is None else 3
    assert np.allclose(final[:, 0], np.arange(len(final)) * le * 1e-3, rtol=0, atol=1e-12)


# -- a real SIGKILL of a child `legcosim run` --------------------------------------------------
import json  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

from legcosim.runner.store import folder as store  # noqa: E402
from legcosim.runner.cli.commands import main  # noqa: E402
from legcosim.runner.core.errors import DiagramError  # noqa: E402

from ._cli import EXE, one_line  # noqa: E402
from ._texts import lag_step  # noqa: E402


def env(interval):
    return dict(os.environ, LEGCOSIM_STREAM_INTERVAL=str(interval))


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def test_sigkill_mid_run_leaves_a_readable_incomplete_run(tmp_path, capsys):
    d = tmp_path / "long.yaml"
    d.write_text(lag_step(100000.0))  # minutes of work: it is killed long before the end
    out = tmp_path / "r"
    p = subprocess.Popen([EXE, "run", str(d), "--out", str(out), "-q"], env=env(0.2))
    try:
        deadline = time.monotonic() + 120
        while True:  # two flushes seen: the stream is under way
            meta = read_json(out / "run.json")
            if meta and meta.get("parts", 0) >= 2:
                break
            assert time.monotonic() < deadline and p.poll() is None
            time.sleep(0.05)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(60)
    assert p.returncode == -signal.SIGKILL
    seen = meta["rows"]  # on disk when we looked, before the kill
    assert meta["status"] == "incomplete" and seen > 0
    with pytest.raises(DiagramError, match="an incomplete run"):
        store.read_run(str(out))
    df, final = store.read_run(str(out), allow_incomplete=True)
    assert final["status"] == "incomplete" and final["run_id"] == meta["run_id"]
    assert len(df) == final["rows"] >= seen
    assert list(df.columns) == ["time", "u.y", "lag.y"] == final["columns"]
    t = df["time"].to_numpy()
    assert np.array_equal(t, np.arange(len(df)) * 1e-3)  # every tick, in order, no gap
    assert final["t_flushed"] == t[-1]
    # the lag's step response y = 1 - exp(-5 t) (to the integrator's accuracy)
    assert np.allclose(df["lag.y"], 1 - np.exp(-5 * t), rtol=0, atol=1e-9)
    # a kill between a flush's renaming its part into place and its rewriting run.json
    # leaves one part more than run.json records: not part of the run (the same rows read)
    parts = out / "traces.parts"
    assert sorted(os.listdir(parts))[:final["parts"]] == [
        f"part-{i:06d}.parquet" for i in range(1, final["parts"] + 1)]
    extra = parts / f"part-{final['parts'] + 1:06d}.parquet"
    if not extra.exists():  # (the kill came before the next part, as it usually does)
        shutil.copy(parts / f"part-{final['parts']:06d}.parquet", extra)
    df_again, _ = store.read_run(str(out), allow_incomplete=True)
    assert df_again.equals(df)
    # export turns it into a CSV of the same rows (not into the folder, which stays as it is)
    csv = tmp_path / "killed.csv"
    assert main(["export", str(out), "--csv", "--incomplete", "-o", str(csv)]) == 0
    assert capsys.readouterr().out == f"{csv}\n"
    back = pd.read_csv(csv, dtype=float)
    assert list(back.columns) == list(df.columns) and len(back) == len(df)
    assert np.array_equal(back.to_numpy().view(np.int64), df.to_numpy().view(np.int64))
    # compare and plot refuse it in one line (exit 2) and, when asked, read it with a note
    png = str(tmp_path / "p.png")
    assert main(["plot", str(out), "--signals", "lag.y", "-o", png]) == 2
    assert "an incomplete run" in one_line(capsys)
    assert main(["compare", str(out), str(out)]) == 2
    assert "an incomplete run" in one_line(capsys)
    assert main(["plot", str(out), "--signals", "lag.y", "-o", png, "--incomplete"]) == 0
    assert f"note: {out}: an incomplete run ({len(df)} rows" in capsys.readouterr().err
    assert main(["compare", str(out), str(out), "--incomplete"]) == 1  # flagged as unfinished
    cap = capsys.readouterr()
    assert "an incomplete run" in cap.err and f"{out}: did not finish: status 'incomplete'" in cap.out
    assert "the signals match, but run A did not finish" in cap.out
    # the next run into the folder needs --force, as for any run, and replaces it whole
    assert main(["run", str(d), "--out", str(out), "-q", "--t-end", "0.2"]) == 2
    assert "already holds a run" in one_line(capsys)
    assert main(["run", str(d), "--out", str(out), "-q", "--t-end", "0.2", "--force"]) == 0
    df2, m2 = store.read_run(str(out))
    assert m2["status"] == "ok" and len(df2) == 201
    assert sorted(os.listdir(out)) == ["run.json", "traces.parquet"]
    assert [f for f in os.listdir(tmp_path) if f.startswith(".") and "lock" not in f] == []


def test_a_streamed_run_that_finishes_is_an_ordinary_run(tmp_path):
    d = tmp_path / "lag.yaml"
    d.write_text(lag_step(3.0))
    out = tmp_path / "r"
    r = subprocess.run([EXE, "run", str(d), "--out", str(out), "-q"], env=env(0),
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == ""
    assert sorted(os.listdir(out)) == ["run.json", "traces.parquet"]
    df, meta = store.read_run(str(out))
    assert meta["status"] == "ok" and len(df) == 3001 and "run_id" not in meta
