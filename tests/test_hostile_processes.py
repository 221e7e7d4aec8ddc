"""Round two of the hardening (issue 22) on processes: no crash is a success, no hang is
forever, no kill loses what was finished.

The test FMU is tests/fmu_src/faulty_native (y' = u exactly, y(t) = 2 t for u = 2, until the
step that starts at t_fail): mode 5 calls ``_exit(0)`` (no exit handler sees it), mode 6
leaves a background child holding every descriptor open and exits, mode 7 also writes the
start of a frame to every pipe first, mode 3 never returns.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

from legcosim.runner.store import folder as store

from ._cli import EXE
from .test_isolation import CHATTY, diagram_file, step_times, wait_until


def _env(tmp_path, **extra):
    (tmp_path / "tmp").mkdir(exist_ok=True)
    return dict(os.environ, TMPDIR=str(tmp_path / "tmp"), **extra)


def _no_process_left(tmp) -> None:
    """No process of this test (a worker, its FMU's background child) still runs: none has
    a TMPDIR below ``tmp`` (the workers' temp folders are)."""
    left = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            env = open(f"/proc/{pid}/environ", "rb").read().split(b"\0")
        except OSError:
            continue
        if any(e.startswith(b"TMPDIR=" + str(tmp).encode()) for e in env):
            left.append(pid)
    assert left == []


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_an_fmu_calling__exit_0_is_a_failed_run_marked_incomplete(faulty_fmus, work, tmp_path,
                                                                   engine):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 5, t_fail: 0.5")
    t0 = time.monotonic()
    r = subprocess.run([EXE, "run", d, "--out", "out", "-q", "--engine", engine],
                       capture_output=True, text=True, timeout=300, env=_env(tmp_path))
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"{d}: run failed: the process running it ended with status 0 "
                               "(native code calling _exit()?) before the run's end"), r.stderr
    assert r.stdout == ""
    meta = json.loads((work / "out" / "run.json").read_text())
    assert meta["status"] == "incomplete" and "_exit()" in meta["reason"]
    with pytest.raises(Exception, match="incomplete"):
        store.read_run("out")
    assert time.monotonic() - t0 < 300


def test__exit_0_keeps_the_streamed_rows(faulty_fmus, work, tmp_path):
    """Streamed after every chunk of 2000 ticks: the _exit(0) at t = 5 s comes after the
    chunks ending at 3.999 s, whose rows stay, exact (y = 2 t)."""
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 5, t_fail: 5.0", t_end=10.0)
    r = subprocess.run([EXE, "run", d, "--out", "out", "-q"], capture_output=True, text=True,
                       timeout=300, env=_env(tmp_path, LEGCOSIM_STREAM_INTERVAL="0"))
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("\n") == 1 and "traces up to t = 3.999 s kept in out, marked " \
        "incomplete" in r.stderr, r.stderr
    df, meta = store.read_run("out", allow_incomplete=True)
    assert meta["status"] == "incomplete" and len(df) == meta["rows"] == 4000
    np.testing.assert_allclose(df["f.y"], 2.0 * df["time"], rtol=0, atol=1e-9)


def test_sigterm_ends_a_compiled_loop_inside_a_hanging_fmu_within_2_s(faulty_fmus, work,
                                                                       tmp_path):
    """The compiled loop calls the FMU's doStep, which never returns at t = 0.5 s: SIGTERM
    ends the run within 2 s, exit 143, with every row before the hanging step kept."""
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 3, t_fail: 0.5, chatty: 1")
    p = subprocess.Popen([EXE, "run", d, "--out", "out", "-q", "--engine", "compiled"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=_env(tmp_path))
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(p.stderr), daemon=True)
    reader.start()
    wait_until(lambda: any(t >= 0.5 - 0.5e-3 for t in step_times(list(lines))), p,
               "the doStep at t = 0.5 s")
    time.sleep(0.2)  # inside the endless doStep
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    p.wait(timeout=60)
    took = time.monotonic() - t0
    reader.join(10)
    assert p.returncode == 143, lines[-3:]
    assert took < 2.0, took
    err = "".join(ln for ln in lines if not ln.startswith(CHATTY))
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "stopped by SIGTERM" in err and "block 'f'" in err, err
    df, meta = store.read_run("out")
    assert meta["status"] == "failed" and meta["interrupted"] is True
    t = df["time"].to_numpy()
    assert len(t) == 501 and t[-1] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(df["f.y"], 2.0 * t, rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode,how", [
    (6, "it exited with status 3"),          # a background child keeps the pipe open
    (7, "it exited with status 0"),          # ... and a partial frame was written first
])
def test_an_isolated_worker_that_leaves_a_child_never_hangs_the_run(faulty_fmus, work,
                                                                     tmp_path, mode, how):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", f"mode: {mode}, t_fail: 0.5, isolate: true")
    t0 = time.monotonic()
    r = subprocess.run([EXE, "run", d, "--out", "out", "-q", "--engine", "python"],
                       capture_output=True, text=True, timeout=120, env=_env(tmp_path))
    took = time.monotonic() - t0
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"{d}: run failed at t = 0.5 s in block 'f': "), r.stderr
    assert "the worker process died during update at t=0.5" in r.stderr and how in r.stderr
    assert took < 10.0, took  # (the child alone would hold the pipe for 30 s)
    df, meta = store.read_run("out")
    assert meta["status"] == "failed" and meta["failed_at"] == 0.5
    t = df["time"].to_numpy()
    assert len(t) == 501
    np.testing.assert_allclose(df["f.y"], 2.0 * t, rtol=0, atol=1e-12)
    _no_process_left(tmp_path / "tmp")  # the worker's group was killed, child and all
    assert os.listdir(tmp_path / "tmp") == []


HANG_BLOCK = '''
import time
from legcosim.blocks import Block, Param, Port


class hang_at(Block):
    """y = u; at t >= t_hang (when t_hang >= 0) the call never returns."""
    type_name = "hang_at"
    kind = "function"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    params = (Param("t_hang", -1.0, "s", "time from which outputs never returns"),)

    def outputs(self, t, u):
        if 0 <= self.t_hang <= t:
            open("hanging", "w").close()  # (in the sweep's folder: the test waits for it)
            while True:
                time.sleep(1.0)
        return (u,)
'''
SWEEP_HANG = """\
diagrams: [d.yaml]
runs:
  - {h.t_hang: -1.0}
  - {h.t_hang: 0.005}
  - {h.t_hang: -1.0}
metrics:
  peak: [h.y]
"""


@pytest.fixture
def hang_sweep(tmp_path):
    (tmp_path / "b.py").write_text(HANG_BLOCK)
    (tmp_path / "d.yaml").write_text(
        "python: [b.py]\nsimulation: {t_end: 0.01, step: 1.0e-3}\n"
        "blocks: {c: {type: clock}, h: {type: hang_at}}\nconnections: [c.t -> h.u]\n")
    (tmp_path / "s.yaml").write_text(SWEEP_HANG)
    return tmp_path


def test_a_sweep_with_a_hanging_run_ends_at_its_timeout(hang_sweep, tmp_path):
    t0 = time.monotonic()
    r = subprocess.run([EXE, "sweep", "s.yaml", "--timeout", "3", "--workers", "2",
                        "--engine", "python", "--out", "res"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120, env=_env(tmp_path))
    assert r.returncode == 1, r.stderr
    assert time.monotonic() - t0 < 60
    import pandas as pd

    df = pd.read_parquet(tmp_path / "res" / "results.parquet")
    assert list(df["status"]) == ["ok", "error", "ok"]
    assert "no result within --timeout 3 s" in df["error"].iloc[1]
    assert list(df["peak_h.y"].iloc[[0, 2]]) == [0.01, 0.01]  # y = t up to t_end
    assert "3 runs: 2 ok, 0 failed, 1 errors -> res" in r.stdout
    _no_process_left(tmp_path / "tmp")


@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stopped_sweep_writes_the_runs_it_finished(hang_sweep, tmp_path, sig, status):
    """Without --timeout: the hanging run holds the sweep until a signal, which ends it
    within seconds with the finished runs written."""
    p = subprocess.Popen([EXE, "sweep", "s.yaml", "--workers", "1", "--engine", "python",
                          "--out", "res"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    # one worker runs the jobs in order: the first finishes, then the second hangs
    import glob
    wait_until(lambda: (tmp_path / "hanging").exists(), p, "the hanging run")
    t0 = time.monotonic()
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert time.monotonic() - t0 < 10, err
    assert p.returncode == status, err
    assert f"stopped by {signal.Signals(sig).name}: the finished runs are kept in res" in err
    import pandas as pd

    df = pd.read_parquet(tmp_path / "res" / "results.parquet")
    assert list(df["status"]) == ["ok", "error", "error"]
    assert df["peak_h.y"].iloc[0] == 0.01
    assert not glob.glob(str(tmp_path / ".res.*"))
    _no_process_left(tmp_path / "tmp")
