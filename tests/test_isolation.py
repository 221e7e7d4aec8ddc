"""FMU containment (runner/engine/isolate.py): an FMU whose native code segfaults, calls exit(),
aborts or hangs, run with ``isolate: true`` (or ``--isolate-fmus``), ends the run as failed
at the time of the faulty step, naming the block, with the traces up to there kept and
exit status 1; its stdout never reaches legcosim's; no process or temporary file is left.

The test FMU is tests/fmu_src/faulty_native: y' = u exactly (y(t) = 2 t for u = 2) until the
step that starts at t_fail = 0.5 s.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pandas as pd
import pytest

from legcosim.runner.loader import diagram
from legcosim.runner.store import folder as store
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.cli.commands import main

EXE = os.path.join(os.path.dirname(sys.executable), "legcosim")


def diagram_file(folder, fmu, opts, t_end=1.0):
    text = textwrap.dedent(f"""\
        simulation: {{t_end: {t_end}, step: 1.0e-3}}
        blocks:
          u: {{type: constant, value: 2.0}}
          f: {{type: fmu, path: {fmu}, {opts}}}
        connections: [u.y -> f.u]
        """)
    p = folder / "d.yaml"
    p.write_text(text)
    return str(p)


def run(capsys, d, *extra):
    rc = main(["run", d, "--out", "out", "-q", *extra])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err + cap.out
    return rc, cap


def assert_failed_at_half(rc, cap, d, how):
    assert rc == 1, cap.err
    assert cap.err.count("\n") == 1, cap.err
    assert cap.err.startswith(f"{d}: run failed at t = 0.5 s in block 'f': "), cap.err
    assert "the worker process died during update at t=0.5" in cap.err and how in cap.err
    meta = json.loads(open("out/run.json").read())
    assert meta["status"] == "failed" and meta["failed_block"] == "f"
    assert meta["failed_at"] == 0.5
    tr = pd.read_parquet("out/traces.parquet")
    t = tr["time"].to_numpy()
    assert len(t) == 501 and t[-1] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(tr["f.y"], 2.0 * t, rtol=0, atol=1e-12)  # y' = 2 exactly


def start_run_until(d, tmp, cond, what):
    """Start ``legcosim run d`` with TMPDIR ``tmp``; return the process once ``cond()`` holds
    (within 300 s, however loaded the machine: else it is killed and the test fails).
    The interpreted loop: a compiled loop in the cache would finish a long run before the
    signal, or still be loading numba when it comes."""
    p = subprocess.Popen([EXE, "run", d, "--out", "o", "--engine", "python"],
                         stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=dict(os.environ, TMPDIR=str(tmp)))
    wait_until(cond, p, what)
    return p


def wait_until(cond, p, what, timeout=300.0):
    """Poll ``cond()`` until it holds while ``p`` runs; fail (killing ``p``) if ``p`` ends
    first or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while not cond():
        if p.poll() is not None or time.monotonic() > deadline:
            why = f"exit status {p.returncode}" if p.returncode is not None else "timeout"
            p.kill()
            try:
                err = p.communicate(timeout=60)[1] or ""
            except (ValueError, subprocess.TimeoutExpired):  # a reader thread has stderr
                err = ""
            pytest.fail(f"{what} not seen ({why}): {err[-3000:]}")
        time.sleep(0.05)


CHATTY = "faulty_native: doStep at t = "  # what the FMU prints per doStep with chatty: 1


def step_times(lines) -> list[float]:
    """The start times of the doSteps that a chatty FMU announced (before misbehaving)."""
    return [float(ln[len(CHATTY):]) for ln in lines if ln.startswith(CHATTY)]


def assert_clean(tmp_path):
    assert os.listdir(tmp_path / "tmp") == []  # worker logs, extraction folders


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("mode,how", [(1, "killed by SIGSEGV"), (2, "exited with status 0"),
                                      (4, "killed by SIGABRT")])
def test_native_crash_ends_the_run_as_failed(faulty_fmus, work, tmp_path, capsys, version,
                                             mode, how):
    shutil.copy(faulty_fmus[("faulty_native", version)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", f"isolate: true, mode: {mode}, t_fail: 0.5")
    rc, cap = run(capsys, d)
    assert_failed_at_half(rc, cap, d, how)
    assert_clean(tmp_path)


def test_hang_ends_at_the_timeout(faulty_fmus, work, tmp_path, capsys):
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "timeout: 1.5, mode: 3, t_fail: 0.5")  # timeout isolates
    t0 = time.monotonic()
    rc, cap = run(capsys, d)
    assert time.monotonic() - t0 < 30
    assert_failed_at_half(rc, cap, d, "no answer within 1.5 s (killed)")
    assert_clean(tmp_path)


def test_isolate_fmus_flag_contains_exit(faulty_fmus, work, tmp_path, capsys):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 2, t_fail: 0.5")
    rc, cap = run(capsys, d, "--isolate-fmus")
    assert_failed_at_half(rc, cap, d, "exited with status 0")
    assert_clean(tmp_path)


def test_isolated_run_equals_the_in_process_run(faulty_fmus, work, tmp_path):
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 0")
    a = diagram.load(d).system.run()
    b = diagram.load(d, overrides=["f.isolate=true"]).system.run()
    assert a.ok and b.ok and len(a.traces) == 1001
    pd.testing.assert_frame_equal(a.traces, b.traces, check_exact=True)
    assert_clean(tmp_path)


def test_fmu_stdout_never_reaches_legcosim_stdout(faulty_fmus, work, tmp_path):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    for opts in ("chatty: 1, mode: 0, isolate: true", "chatty: 1, mode: 0"):
        d = diagram_file(work, "f.fmu", opts, t_end=0.01)
        r = subprocess.run([EXE, "run", d, "--out", "o", "--force"], capture_output=True,
                           text=True, env=dict(os.environ, TMPDIR=str(tmp_path / "tmp")))
        assert r.returncode == 0, r.stderr
        assert r.stdout.startswith("ok: 0.01 s simulated") and r.stdout.count("\n") == 1
        assert "faulty_native" not in r.stdout
    assert_clean(tmp_path)


def test_ctrl_c_ends_a_hanging_isolated_fmu(faulty_fmus, work, tmp_path):
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "isolate: true, mode: 3, t_fail: 0.5, chatty: 1")
    tmp = tmp_path / "tmp"

    def hanging():  # the worker's log has the step at t = 0.5 s: it is in its endless loop
        logs = [tmp / f / "output.log" for f in os.listdir(tmp)
                if f.startswith("legcosim_worker_")]
        return any(t >= 0.5 - 0.5e-3 for log in logs if log.exists()
                   for t in step_times(log.read_text().splitlines()))
    p = start_run_until(d, tmp, hanging, "the worker's doStep at t = 0.5 s")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted at t = 0.5 s; partial traces kept" in err
    assert CHATTY not in err  # the worker's prints stay in its log
    assert len(pd.read_parquet(work / "o" / "traces.parquet")) == 501
    assert_clean(tmp_path)


# ---- sweep and threshold: a crashing run is one error row ----------------------------------

def test_sweep_with_a_crashing_run(faulty_fmus, work, tmp_path, capsys):
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    diagram_file(work, "f.fmu", "mode: 0, t_fail: 0.5, chatty: 1", t_end=0.6)
    (work / "s.yaml").write_text("diagrams: [d.yaml]\ngrid:\n  f.mode: [0, 1, 0, 2]\n")
    rc = main(["sweep", "s.yaml", "--workers", "2", "--out", "res"])
    cap = capsys.readouterr()
    assert rc == 1 and "Traceback" not in cap.err
    df = pd.read_parquet("res/results.parquet")
    assert list(df["status"]) == ["ok", "error", "ok", "error"]
    assert "killed by SIGSEGV" in df["error"][1] and "exited with status 0" in df["error"][3]
    assert "error in run 1 (diagram=d.yaml, f.mode=1): the run's process died: it was " \
           "killed by SIGSEGV" in cap.out
    assert "4 runs: 2 ok, 0 failed, 2 errors" in cap.out
    assert "faulty_native" not in cap.out  # the FMU's prints went to stderr


def test_threshold_with_a_crashing_probe_keeps_json_clean(faulty_fmus, work, tmp_path):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    diagram_file(work, "f.fmu", "mode: 0, t_fail: 0.05, chatty: 1", t_end=0.1)
    r = subprocess.run([EXE, "threshold", "d.yaml", "--param", "f.mode", "--lo", "0", "--hi",
                        "1", "--workers", "2", "--json"], capture_output=True, text=True,
                       env=dict(os.environ, TMPDIR=str(tmp_path / "tmp")), timeout=600)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    d = json.loads(r.stdout)  # one JSON object: the FMU's stdout never got there
    assert d["threshold"] is None and d["runs"] == 2
    assert d["errors"] == [{"value": 1.0, "error": "the run's process died: it was killed "
                                                   "by SIGSEGV"}]


def test_nan_fmu_parameter_is_written_as_text(faulty_fmus, work, tmp_path, capsys):
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 0, t_fail: .nan", t_end=0.01)
    rc, cap = run(capsys, d)  # the FMU refuses it at setup: a failed run, and its run.json
    assert rc == 1 and cap.err.count("\n") == 1 and "'t_fail' must be finite" in cap.err
    meta = json.loads(open("out/run.json").read())  # JSON has no NaN: written as text
    assert meta["status"] == "failed" and meta["parameters"]["f"]["t_fail"] == "nan"
    assert_clean(tmp_path)


def test_sigterm_removes_the_extraction_folder(faulty_fmus, work, tmp_path):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 0", t_end=2000.0)
    # the run streams into o/ once a second: its run.json says the loop is under way
    p = start_run_until(d, tmp_path / "tmp", lambda: (work / "o" / "run.json").exists(),
                        "the streamed o/run.json")
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert err.startswith("stopped by SIGTERM at t = ") and err.count("\n") == 1, err
    tr = pd.read_parquet(work / "o" / "traces.parquet")
    np.testing.assert_allclose(tr["f.y"], 2.0 * tr["time"], rtol=1e-9, atol=1e-6)
    assert_clean(tmp_path)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_exit_in_an_fmu_without_isolate_fails_the_run_with_its_traces(faulty_fmus, work,
                                                                      tmp_path, engine):
    """exit(0) in doStep of an in-process FMU: the CLI's exit handler (runner.cli.guard) marks
    the run failed at the right time and block (the compiled loop keeps both where the exit
    handler reads them), keeps every finished row and exits 1."""
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 2, t_fail: 0.5")
    r = subprocess.run([EXE, "run", d, "--out", "out", "-q", "--engine", engine],
                       capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, TMPDIR=str(tmp_path / "tmp"),
                                LEGCOSIM_CACHE_DIR=str(tmp_path / "cache")))  # its own loop
    assert r.returncode == 1, r.stderr
    err = r.stderr
    assert err.count("\n") == 1 and "Traceback" not in err, err
    who = " in block 'f'"
    assert err.startswith(f"{d}: run failed at t = 0.5 s{who}: native code{who} called "
                          "exit(0) during the run"), err
    assert "isolate: true" in err and "traces up to t = 0.5 s kept in out" in err
    df, meta = store.read_run("out")
    assert meta["status"] == "failed"
    assert meta["failed_block"] == "f"
    assert meta["failed_at"] == 0.5
    t = df["time"].to_numpy()
    assert len(t) == 501 and t[-1] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(df["f.y"], 2.0 * t, rtol=0, atol=1e-12)  # y' = 2 exactly
    assert_clean(tmp_path)  # the extraction folder is gone too


def test_segfault_without_isolate_keeps_the_streamed_rows(faulty_fmus, work, tmp_path):
    """A segfault cannot run Python: faulthandler says where, the exit status is the
    signal's, and the folder holds the incomplete run up to the last flush (here every
    chunk of 2000 ticks: the fault at t = 5 s comes after the chunks ending at 3.999 s)."""
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 1, t_fail: 5.0", t_end=10.0)
    r = subprocess.run([EXE, "run", d, "--out", "out", "-q"], capture_output=True, text=True,
                       env=dict(os.environ, LEGCOSIM_STREAM_INTERVAL="0",
                                TMPDIR=str(tmp_path / "tmp")), timeout=120)
    assert r.returncode == -signal.SIGSEGV, r.stderr
    assert r.stderr.startswith("Fatal Python error: Segmentation fault"), r.stderr
    assert "_chunk_compiled" in r.stderr and "loop.py" in r.stderr  # where: the loop's call
    with pytest.raises(DiagramError, match="an incomplete run"):
        store.read_run("out")
    df, meta = store.read_run("out", allow_incomplete=True)
    assert meta["status"] == "incomplete" and len(df) == meta["rows"] == 4000
    np.testing.assert_allclose(df["f.y"], 2.0 * df["time"], rtol=0, atol=1e-9)
    left = os.listdir(tmp_path / "tmp")  # the dead process's extraction folder...
    assert len(left) == 1 and left[0].startswith("legcosim_fmu_"), left
    d0 = diagram_file(work, "f.fmu", "mode: 0", t_end=0.01)
    assert main(["run", d0, "--out", "again", "-q"]) == 0
    assert_clean(tmp_path)  # ...is removed by the next process that unpacks an FMU


def test_hang_without_isolate_still_stops_on_ctrl_c(faulty_fmus, work, tmp_path):
    """An endless loop in doStep never returns to Python, so its signal handler cannot run:
    the CLI's watcher thread notices SIGINT and, with no tick boundary reached within half a second,
    ends the run as failed and interrupted with its rows (exit 130). The FMU announces each
    doStep (chatty; the CLI sends native stdout to stderr): SIGINT comes once it announced
    the step at t = 0.5 s, the one that never returns."""
    shutil.copy(faulty_fmus[("faulty_native", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", "mode: 3, t_fail: 0.5, chatty: 1")
    p = subprocess.Popen([EXE, "run", d, "--out", "out", "-q"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, TMPDIR=str(tmp_path / "tmp")))
    lines: list[str] = []

    def read():
        for ln in p.stderr:
            lines.append(ln)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    wait_until(lambda: any(t >= 0.5 - 0.5e-3 for t in step_times(list(lines))), p,
               "the doStep at t = 0.5 s")
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    p.wait(timeout=120)
    reader.join(60)
    out = p.stdout.read()
    assert p.returncode == 130, lines[-3:]
    assert time.monotonic() - t0 < 60
    # one doStep per tick up to the hanging one; then the CLI's one line, nothing else
    np.testing.assert_allclose(step_times(lines), np.arange(501) * 1e-3, rtol=0, atol=1e-12)
    err = "".join(ln for ln in lines if not ln.startswith(CHATTY))
    assert err.count("\n") == 1 and "Traceback" not in err and out == "", err
    assert err.startswith(f"{d}: run failed at t = 0.5 s in block 'f': stopped by SIGINT: "
                          "native code in block 'f' did not return within 0.5 s"), err
    df, meta = store.read_run("out")
    assert meta["status"] == "failed" and meta["interrupted"] is True
    assert meta["failed_at"] == 0.5 and meta["failed_block"] == "f"
    t = df["time"].to_numpy()
    assert len(t) == 501 and t[-1] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(df["f.y"], 2.0 * t, rtol=0, atol=1e-12)
    assert_clean(tmp_path)
