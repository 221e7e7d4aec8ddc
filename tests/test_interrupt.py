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

from legcosim.runner.core import signals

LONG = """\
simulation: {t_end: 2000.0, step: 1.0e-4, log_step: 0.01}
blocks:
  s: {type: sine, freq: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections: [s.y -> lag.u]
"""

# short to simulate, but ~400 000 rows to write (a CSV of a second or so, with --csv)
BIG = """\
simulation: {t_end: 40.0, step: 1.0e-4}
blocks:
  s: {type: sine, freq: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections: [s.y -> lag.u]
"""

EXE = os.path.join(os.path.dirname(sys.executable), "legcosim")


def _start(tmp_path, text, *extra):
    d = tmp_path / "d.yaml"
    d.write_text(text)
    out = tmp_path / "run"
    # the interpreted loop: these long runs would otherwise compile first (engine auto)
    p = subprocess.Popen([EXE, "run", str(d), "--out", str(out), "--engine", "python", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return p, out, tmp_path / ".run.lock"


def _wait_for(cond, p, timeout=60):
    deadline = time.monotonic() + timeout
    while not cond():
        if p.poll() is not None or time.monotonic() > deadline:
            why = f"exit status {p.returncode}" if p.returncode is not None else "timeout"
            p.kill()  # (communicate on a live process would wait for the whole run)
            pytest.fail(f"not seen ({why}): {p.communicate()[1][-3000:]}")
        time.sleep(0.02)


def _clean(tmp_path):
    left = [f for f in os.listdir(tmp_path) if f.startswith(".run.")]
    assert left == [], left  # no staging folder, no lock file


@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_keeps_partial_traces(tmp_path, sig, status):
    p, out, _lock = _start(tmp_path, LONG)

    def stepping():  # the run streams into --out once a second: rows past t = 0 are done
        try:
            return json.loads((out / "run.json").read_text())["rows"] >= 2
        except (OSError, ValueError, KeyError):
            return False
    _wait_for(stepping, p, timeout=300)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    assert " at t = " in err and "Traceback" not in err and err.count("\n") == 1
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["interrupted"] is True
    df = pd.read_parquet(out / "traces.parquet")
    assert 0 < df["time"].iloc[-1] < 2000.0
    assert abs(df["time"].iloc[-1] - meta["failed_at"]) <= 0.01 + 1e-9
    files = {f["name"]: f for f in meta["files"]}
    assert files["traces.parquet"]["rows"] == len(df) == meta["rows"]
    assert sorted(os.listdir(out)) == ["run.json", "traces.parquet"]
    _clean(tmp_path)


def test_two_signals_while_writing_leave_a_complete_run(tmp_path):
    p, out, _lock = _start(tmp_path, BIG, "--csv")

    def writing():  # the staging folder has its CSV: the run is being published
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


def test_a_signal_during_setup_ends_the_run_as_interrupted_at_zero():
    """SIGINT that lands in a block's setup (a slow FMU instantiation, a loaded machine):
    the run ends failed and interrupted at t = 0 with no rows, every block set up so far
    closed, and no exception of its own."""
    from legcosim.blocks import Block, Port
    from legcosim.runner.engine.master import System

    closed = []

    class Src(Block):
        type_name = "src"
        kind = "function"
        out_ports = (Port("y", 1),)

        def outputs(self, t):
            return (1.0,)

        def close(self):
            closed.append(self.name)

    class Interrupted(Src):
        type_name = "interrupted"
        in_ports = (Port("u", 1),)

        def setup(self):
            raise KeyboardInterrupt

        def outputs(self, t, u):
            return (u,)

    s = System(step=1e-3)
    s.add("a", Src())
    s.add("b", Interrupted())
    s.connect("a.y", "b.u")
    res = s.run(t_end=0.01, engine="python")
    assert res.status == "failed" and res.interrupted and res.reason == "interrupted"
    assert res.failed_at == 0.0 and res.ticks == 0 and len(res.traces) == 0
    assert res.info["setup_s"] >= 0.0 and res.wall_s == 0.0
    assert closed == ["a"]  # b's setup did not finish: only a is closed
