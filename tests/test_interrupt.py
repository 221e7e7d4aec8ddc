"""SIGINT during a long run: partial traces and metadata are written, exit status 130."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd

LONG = """\
simulation: {t_end: 2000.0, step: 1.0e-4, log_step: 0.01}
blocks:
  s: {type: sine, freq: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections: [s.y -> lag.u]
"""


def test_sigint_keeps_partial_traces_and_exits_130(tmp_path):
    d = tmp_path / "long.yaml"
    d.write_text(LONG)
    out = tmp_path / "run"
    exe = os.path.join(os.path.dirname(sys.executable), "legcosim")
    p = subprocess.Popen([exe, "run", str(d), "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not out.exists() and time.monotonic() < deadline:  # the run folder: loaded, running
        time.sleep(0.05)
    time.sleep(1.0)
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted at t = " in err and "Traceback" not in err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["interrupted"] is True
    df = pd.read_csv(out / "traces.csv")
    assert 0 < df["time"].iloc[-1] < 2000.0
    assert abs(df["time"].iloc[-1] - meta["failed_at"]) <= 0.01 + 1e-9
    assert not any(f.startswith(".tmp-") for f in os.listdir(out))  # atomic writes
