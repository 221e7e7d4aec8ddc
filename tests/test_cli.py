"""The command line: exit codes, run folders, compare and plot."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from legcosim.runner.cli.commands import main

from ._texts import LAG_MONITOR, lag_file

LAG = LAG_MONITOR % {"tol": 2.0}


@pytest.fixture
def lag(tmp_path):
    return lag_file(tmp_path, 2.0)


def test_run_writes_traces_and_metadata(tmp_path, lag, capsys):
    out = str(tmp_path / "run")
    assert main(["run", lag, "--out", out, "--csv"]) == 0
    meta = json.loads(open(os.path.join(out, "run.json")).read())
    assert meta["status"] == "ok"
    assert meta["step"] == 1e-3 and meta["t_end"] == 1.0
    assert set(meta["versions"]) >= {"legcosim", "fmpy", "numpy", "python"}
    assert len(meta["diagram_sha256"]) == 64
    assert meta["parameters"]["lag"]["A"] == [[-5.0]]
    csv = pd.read_csv(os.path.join(out, "traces.csv"))
    pq = pd.read_parquet(os.path.join(out, "traces.parquet"))
    assert list(csv.columns) == ["time", "u.y", "lag.y", "zero.y"]  # schedule order
    # CSV is written with round-trip precision: both files hold the same numbers
    assert np.array_equal(csv.to_numpy().view(np.int64), pq.to_numpy().view(np.int64))
    assert meta["log_step"] == 1e-3 and meta["log_every"] == 1 and meta["rows"] == 1001
    t = csv["time"].to_numpy()
    np.testing.assert_allclose(csv["lag.y"], 1 - np.exp(-5 * t), atol=1e-12)


def test_existing_run_is_not_overwritten_without_force(tmp_path, lag, capsys):
    out = str(tmp_path / "run")
    assert main(["run", lag, "--out", out, "-q"]) == 0
    assert main(["run", lag, "--out", out, "-q"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["run", lag, "--out", out, "-q", "--force"]) == 0


def test_failed_run_exits_1_and_keeps_partial_traces(tmp_path, lag, capsys):
    out = str(tmp_path / "run")
    assert main(["run", lag, "--out", out, "--set", "mon.tol=0.5"]) == 1
    err = capsys.readouterr().err
    assert "run failed at t = " in err and "block 'mon'" in err
    meta = json.loads(open(os.path.join(out, "run.json")).read())
    assert meta["status"] == "failed" and meta["failed_block"] == "mon"
    # 1 - exp(-5 t) > 0.5  <=>  t > ln(2)/5
    t_fail = np.ceil(np.log(2) / 5 / 1e-3) * 1e-3
    assert meta["failed_at"] == pytest.approx(t_fail)
    df = pd.read_parquet(os.path.join(out, "traces.parquet"))
    assert df["time"].iloc[-1] == pytest.approx(t_fail - 1e-3)


def test_invalid_input_is_one_line_and_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(LAG.replace("type: step", "type: stpe"))
    assert main(["run", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"{p}:3: block 'u': unknown block type 'stpe'; did you mean 'step'?"
    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2
    assert main(["run", str(tmp_path)]) == 2


def test_validate_and_blocks(lag, capsys):
    assert main(["validate", lag]) == 0
    assert "ok (4 blocks" in capsys.readouterr().out
    assert main(["blocks"]) == 0
    listing = capsys.readouterr().out
    assert "state_space" in listing and "bound_monitor" in listing
    assert main(["blocks", "pid"]) == 0
    assert "Kp" in capsys.readouterr().out
    assert main(["blocks", "pidd"]) == 2


def test_compare_and_plot(tmp_path, lag, capsys):
    a, b, c = (str(tmp_path / x) for x in "abc")
    assert main(["run", lag, "--out", a, "-q"]) == 0
    assert main(["run", lag, "--out", b, "-q"]) == 0
    assert main(["run", lag, "--out", c, "-q", "--set", "u.after=1.001"]) == 0
    assert main(["compare", a, b, "--atol", "0", "--rtol", "0"]) == 0  # bit-identical
    assert main(["compare", a, c, "--json"]) == 1
    rec = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rec["passed"] is False
    rows = {r["signal"]: r for r in rec["signals"]}
    assert rows["u.y"]["max_abs"] == pytest.approx(1e-3)
    assert not rows["lag.y"]["passed"] and rows["zero.y"]["passed"]
    assert main(["compare", a, c, "--signals", "zero.y"]) == 0
    png = str(tmp_path / "p.png")
    assert main(["plot", a, c, "--signals", "lag.y", "u.y", "-o", png]) == 0
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", a, "--signals", "lag.yy", "-o", png]) == 2


def test_console_script_runs_as_a_process(tmp_path, lag):
    exe = os.path.join(os.path.dirname(sys.executable), "legcosim")
    r = subprocess.run([exe, "validate", lag], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("blocks: [1, 2\n")
    r = subprocess.run([exe, "run", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_failure_message_shows_enough_digits(tmp_path, capsys):
    p = tmp_path / "m.yaml"
    p.write_text("simulation: {t_end: 0.01, step: 1.0e-3}\nblocks:\n"
                 "  u: {type: constant, value: 0.0100004}\n  z: {type: constant, value: 0.0}\n"
                 "  mon: {type: bound_monitor, tol: 0.01}\n"
                 "connections: [u.y -> mon.u, z.y -> mon.ref]\n")
    assert main(["run", str(p), "--out", str(tmp_path / "r")]) == 1
    assert "|u - ref| = 0.0100004 > 0.01 at t = 0 s" in capsys.readouterr().err
