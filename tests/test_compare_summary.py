"""``legcosim compare`` says what matters in at most 15 lines: each run's status, the time
both cover, the first time any signal leaves the tolerance and the signals that differ most;
``--all`` lists every signal, ``--json`` gives it all to tools."""
from __future__ import annotations

import json

import numpy as np
import pytest

from legcosim.runner.view import compare
from legcosim.runner.store import folder as store
from legcosim.runner.cli.commands import main

from ._runs import leg_pair, write


@pytest.fixture
def pair(tmp_path):
    return leg_pair(tmp_path)


def test_a_failed_run_against_a_passing_one(pair, capsys):
    conv, musc = pair
    capsys.readouterr()
    assert main(["compare", conv, musc, "--atol", "1e-4", "--rtol", "0"]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) <= 15, lines
    assert lines[0] == (f"A = {conv}: failed at t = 0.41 s in block 'fail': hip position "
                        "error: |u - ref| = 0.011 > 0.01")
    assert lines[1] == f"B = {musc}: ok, ran to t = 1 s"
    assert lines[2] == ("note: A ends earlier (411 samples to 0.41 s; B 1001 to 1 s): "
                        "compared over the time both cover, 0..0.41 s")
    assert lines[3] == "signals: 5 compared"
    # hip.x parts by 0.099 (t - 0.3) m: beyond 1e-4 m from t = 0.302 s (0.099 * 0.002 m);
    # m.i by 0.099 t A: from t = 0.002 s
    assert lines[4] == ("first beyond the tolerance: t = 0.002 s, m.i (|A - B| = 0.000198 A > "
                        "0.0001 A)")
    assert lines[5].startswith("largest differences (of 2;")
    rows = [ln.split() for ln in lines[7:9]]
    assert [r[0] for r in rows] == ["hip.x", "m.i"]  # relative to size: 0.011/0.052 > 0.04/2.04
    assert rows[0][1:4] == ["m", "1.089e-02", "0.41"]
    assert rows[1][1:4] == ["A", "4.059e-02", "0.41"]
    assert lines[-1] == "3 of 5 compared signals within rtol=0, atol=0.0001: the runs differ"


def test_rms_and_the_first_divergence_are_exact(pair):
    conv, musc = pair
    (da, ma), (db, mb) = store.read_run(conv), store.read_run(musc)
    cmp = compare.compare(da, db, ma, mb, rtol=0, atol=1e-3)
    row = cmp.table.set_index("signal").loc["hip.x"]
    t = np.round(np.arange(0, 0.4105, 1e-3), 12)
    d = 0.099 * np.maximum(t - 0.3, 0)
    assert row["rms"] == pytest.approx(np.sqrt(np.mean(d ** 2)), rel=1e-9)
    # |A - B| > 1e-3 first where 0.099 (t - 0.3) > 1e-3: t = 0.311 s
    assert row["t_first"] == pytest.approx(0.311)
    assert cmp.first["signal"] == "m.i" and cmp.first["t"] == pytest.approx(0.011)
    assert cmp.shorter == "A" and len(cmp.time) == 411


def test_all_and_json(pair, capsys):
    conv, musc = pair
    capsys.readouterr()
    assert main(["compare", conv, musc, "--all"]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "FAIL: run A did not finish: status 'failed' at t = 0.41 s in block 'fail'"
    assert sum(1 for ln in out if ln.split()[:1] in (["hip.x"], ["m.i"], ["ref.x"])) == 3
    assert out[-1] == "3 passed, 2 failed (rtol=1e-06, atol=1e-09): the runs differ"
    assert main(["compare", conv, musc, "--json"]) == 1
    rec = json.loads(capsys.readouterr().out)
    assert rec["runs"][0]["status"] == "failed" and rec["runs"][0]["failed_at"] == 0.41
    assert rec["runs"][1] == {"status": "ok", "t_end": 1.0}
    assert rec["span"] == [0.0, 0.41] and rec["shorter"] == "A"
    assert rec["first_divergence"]["signal"] == "m.i"
    assert {r["signal"] for r in rec["signals"]} == {"hip.x", "ref.x", "hip.q[0]", "hip.q[1]",
                                                   "m.i"}


def test_identical_runs_match_in_a_few_lines(pair, capsys):
    _, musc = pair
    capsys.readouterr()
    assert main(["compare", musc, musc]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"A = {musc}: ok, ran to t = 1 s", f"B = {musc}: ok, ran to t = 1 s",
        "signals: 5 compared", "no signal leaves the tolerance",
        "5 of 5 compared signals within rtol=1e-06, atol=1e-09: the runs match"]


def test_many_differing_signals_still_fit(tmp_path, capsys):
    t = np.arange(0, 0.1, 1e-3)
    a = write(tmp_path / "a", t, {f"s{i}.y": t * i for i in range(200)})
    b = write(tmp_path / "b", t, {f"s{i}.y": t * i + 1e-3 * i for i in range(200)} |
              {"only.y": t})
    capsys.readouterr()
    assert main(["compare", a, b]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) <= 15
    assert lines[2] == "signals: 200 compared; 1 only in B"
    assert lines[4].startswith("largest differences (of 199;")


def test_signals_separated_by_commas_or_spaces_are_the_same_selection(pair, capsys):
    """``--signals hip.x,m.i`` (as plot takes them) selects what ``--signals hip.x m.i``
    does: over the common 0.41 s, m.i differs by (0.1 - 0.001) t, at most 0.0406 A."""
    conv, musc = pair
    said = []
    for sel in (["hip.x,m.i"], ["hip.x", "m.i"], ["hip.x, m.i"]):
        capsys.readouterr()
        assert main(["compare", conv, musc, "--json", "--signals", *sel]) == 1
        said.append(json.loads(capsys.readouterr().out))
    assert said[0] == said[1] == said[2]
    rows = {r["signal"]: r for r in said[0]["signals"]}
    assert set(rows) == {"hip.x", "m.i"}
    assert rows["m.i"]["max_abs"] == pytest.approx(0.099 * 0.41, rel=1e-9)
