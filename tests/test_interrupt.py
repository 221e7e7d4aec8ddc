"""SIGINT / SIGTERM: a run stops at a tick boundary, its partial traces are published as one
whole run folder, exit status 130 / 143; a signal while the folder is written lets the write
finish; nothing of the transaction (staging folder, lock) is left behind."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from legcosim.runner import signals

LONG = """\
simulation: {t_end: 2000.0, step: 1.0e-4, log_step: 0.01}
blocks:
  s: {type: sine, freq: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections: [s.y -> lag.u]
"""

# short to simulate, but ~400 000 rows to write (several seconds of CSV)
BIG = """\
simulation: {t_end: 40.0, step: 1.0e-4}
blocks:
  s: {type: sine, freq: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections: [s.y -> lag.u]
"""

EXE = os.path.join(os.path.dirname(sys.executable), "legcosim")


def _start(tmp_path, text):
    d = tmp_path / "d.yaml"
    d.write_text(text)
    out = tmp_path / "run"
    # the interpreted loop: these long runs would otherwise compile first (engine auto)
    p = subprocess.Popen([EXE, "run", str(d), "--out", str(out), "--engine", "python"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return p, out, tmp_path / ".run.lock"


def _wait_for(cond, p, timeout=60):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        assert p.poll() is None, p.communicate()
        time.sleep(0.02)
    assert cond()


def _clean(tmp_path):
    left = [f for f in os.listdir(tmp_path) if f.startswith(".run.")]
    assert left == [], left  # no staging folder, no lock file


@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_keeps_partial_traces(tmp_path, sig, status):
    p, out, lock = _start(tmp_path, LONG)
    _wait_for(lock.exists, p)  # loaded and locked: the simulation is starting
    time.sleep(1.0)
    assert p.poll() is None, p.communicate()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    assert " at t = " in err and "Traceback" not in err and err.count("\n") == 1
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["interrupted"] is True
    df = pd.read_csv(out / "traces.csv")
    assert 0 < df["time"].iloc[-1] < 2000.0
    assert abs(df["time"].iloc[-1] - meta["failed_at"]) <= 0.01 + 1e-9
    files = {f["name"]: f for f in meta["files"]}
    assert files["traces.csv"]["rows"] == len(df)
    assert sorted(os.listdir(out)) == ["run.json", "traces.csv", "traces.parquet"]
    _clean(tmp_path)


def test_two_signals_while_writing_leave_a_complete_run(tmp_path):
    p, out, _lock = _start(tmp_path, BIG)

    def writing():  # the staging folder has its first file: the run is being written
        return any(os.path.exists(tmp_path / f / "traces.csv")
                   for f in os.listdir(tmp_path) if f.startswith(".run.staging-"))
    _wait_for(writing, p, timeout=120)
    p.send_signal(signal.SIGINT)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "written completely" in err and "Traceback" not in err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "ok" and "interrupted" not in meta
    df = pd.read_parquet(out / "traces.parquet")
    assert len(df) == 400_001 == {f["name"]: f for f in meta["files"]}["traces.csv"]["rows"]
    _clean(tmp_path)


def test_critical_section_holds_a_signal_until_it_ends():
    # in-process, outside the command line: Python's own SIGINT handler, nothing installed;
    # raise_signal delivers to this (the main) thread at once, whatever threads others started
    signals.uninstall()
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    done = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals.critical():
                signal.raise_signal(signal.SIGINT)
                done.append(True)  # reached: the signal was held
    finally:
        signal.signal(signal.SIGINT, old)
    assert done == [True]
