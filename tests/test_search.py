"""Threshold search against an analytic failure boundary."""
from __future__ import annotations

import json
import math

import pytest

from legcosim.runner.study import bracket
from legcosim.runner.cli.commands import main

from ._texts import lag_file


@pytest.fixture
def lag(tmp_path):
    return lag_file(tmp_path, 1.0)


def test_threshold_finds_the_analytic_boundary(lag):
    # the lag reaches A (1 - exp(-5 t)); the run fails when that exceeds 1 before t = 1 s
    exact = 1.0 / (1.0 - math.exp(-5.0))
    r = bracket.threshold(lag, "u.after", 0.5, 3.0, tol=1e-3, workers=2)
    assert r.threshold <= exact < r.lowest_failure
    assert r.lowest_failure - r.threshold <= 1e-3
    assert r.runs >= 4


def test_threshold_reports_unbracketed_ranges(lag, capsys):
    r = bracket.threshold(lag, "u.after", 0.1, 0.5, tol=0.01, workers=1)
    assert r.threshold == 0.5 and r.lowest_failure is None
    r = bracket.threshold(lag, "u.after", 2.0, 3.0, tol=0.01, workers=1)
    assert r.threshold is None and r.lowest_failure == 2.0


def test_threshold_cli_json(lag, capsys):
    assert main(["threshold", lag, "--param", "u.after", "--lo", "0.5", "--hi", "2",
                 "--tol", "0.01", "--workers", "2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {"threshold", "runs", "wall_s"}
    assert abs(d["threshold"] - 1.0 / (1.0 - math.exp(-5.0))) < 0.01
    assert main(["threshold", lag, "--param", "u.aftr", "--lo", "0.5", "--hi", "2"]) == 2
