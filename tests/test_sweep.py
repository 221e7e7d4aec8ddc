"""Sweeps: one row per run, failures are rows, local pool and a real Dask cluster agree."""
from __future__ import annotations

import math
import os

import pandas as pd
import pytest

from legcosim.runner.study import sweep
from legcosim.runner.cli.commands import main

from ._texts import LAG_MONITOR

LAG = LAG_MONITOR % {"tol": 1.0}
SWEEP = """\
diagrams: [lag.yaml]
grid:
  u.after: [0.5, 1.0, 2.0]
runs:
  - {lag.A: "oops"}
metrics:
  error: {lag: [lag.y, u.y]}
  peak: [lag.y]
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "lag.yaml").write_text(LAG)
    (tmp_path / "s.yaml").write_text(SWEEP)
    return tmp_path


def check(df):
    assert list(df["u.after"].iloc[:3]) == [0.5, 1.0, 2.0]
    assert list(df["status"]) == ["ok", "ok", "failed", "error"]
    # the lag lags its input by exp(-5 t): the largest error is at t = 0, A exactly
    assert df["error_lag"].iloc[0] == pytest.approx(0.5, abs=1e-12)
    assert df["peak_lag.y"].iloc[1] == pytest.approx(1 - math.exp(-5.0), rel=1e-9)
    t_fail = math.ceil(-math.log(0.5) / 5 / 1e-3) * 1e-3  # 2 (1 - exp(-5t)) > 1
    assert df["failed_at"].iloc[2] == pytest.approx(t_fail)
    # the failing sample: the monitor's deviation there and the limit it crossed
    assert df["failed_value"].iloc[2] == pytest.approx(2 * (1 - math.exp(-5 * t_fail)),
                                                       rel=1e-9)
    assert df["failed_value"].iloc[2] > 1.0 and df["failed_limit"].iloc[2] == 1.0
    assert df["failed_value"].iloc[:2].isna().all()
    assert "lag" in df["error"].iloc[3]


def test_local_sweep(files):
    check(sweep.run_sweep(str(files / "s.yaml"), workers=2))


def test_dask_cluster_sweep(files):
    from dask import distributed  # the `dask` extra, installed by `make test`
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        df = sweep.run_sweep(str(files / "s.yaml"), scheduler=cluster.scheduler_address)
    check(df)


def test_sweep_cli_writes_tables(files, capsys):
    out = str(files / "res")
    # one invalid parameter set: an error row naming it, the other runs complete, exit 1
    assert main(["sweep", str(files / "s.yaml"), "--workers", "1", "--out", out]) == 1
    df = pd.read_parquet(os.path.join(out, "results.parquet"))
    check(df)
    assert os.path.exists(os.path.join(out, "results.csv"))
    text = capsys.readouterr().out
    assert "4 runs: 2 ok, 1 failed, 1 errors" in text
    assert "error in run 3 (diagram=lag.yaml, lag.A=oops): " in text
    (files / "bad.yaml").write_text("diagrams: [nope.yaml]\n")
    assert main(["sweep", str(files / "bad.yaml")]) == 2


def test_error_metric_is_the_euclidean_norm_of_a_vector_pair():
    # |(3, 0)| at one sample and |(2, 2)| = 2.83 at another: the largest component is 3 at
    # the first, the largest Euclidean error 3 as well; (2.5, 2.5) = 3.54 makes them differ
    df = pd.DataFrame({"p[0]": [3.0, 2.5, 0.0], "p[1]": [0.0, 2.5, 0.0],
                       "r[0]": [0.0, 0.0, 0.0], "r[1]": [0.0, 0.0, 0.0]})
    out = sweep.Metrics({"error": {"e": ["p", "r"]}})(df)
    assert out["error_e"] == pytest.approx(math.hypot(2.5, 2.5))
    assert out["error_e[0]"] == 3.0 and out["error_e[1]"] == 2.5


def test_a_failed_run_records_its_failing_sample_in_run_json(tmp_path):
    import json

    import legcosim

    (tmp_path / "lag.yaml").write_text(LAG_MONITOR % {"tol": 0.5})
    r = legcosim.run(str(tmp_path / "lag.yaml"), out=str(tmp_path / "run"))
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    fs = meta["failure_sample"]
    t_fail = math.ceil(-math.log(0.5) / 5 / 1e-3) * 1e-3     # 1 - exp(-5 t) > 0.5
    assert r.status == "failed" and fs["t"] == pytest.approx(t_fail) == meta["failed_at"]
    assert fs["value"] == pytest.approx(1 - math.exp(-5 * t_fail), rel=1e-9)
    assert fs["limit"] == 0.5 and fs["norm"] == "max"
