"""Several threshold searches sharing one pool, with guesses, known runs and either direction,
against the analytic boundary of the lag diagram: y(t) = A (1 - exp(-5 t)) on t <= 1 s, so a
run with step height A fails the monitor (y > tol) exactly when A (1 - exp(-5)) > tol."""
from __future__ import annotations

import math

import pytest

from legcosim.runner.study import bracket

from ._texts import lag_file

E5 = 1.0 - math.exp(-5.0)


@pytest.fixture
def lag(tmp_path):
    return lag_file(tmp_path, 1.0)


def _brackets(r, exact, tol):
    assert r.threshold <= exact * (1 + 1e-12) and exact <= r.lowest_failure * (1 + 1e-12)
    assert 0 < r.lowest_failure - r.threshold <= tol


def test_searches_at_once_each_bracket_their_boundary(tmp_path):
    paths = []
    for i, tol in enumerate((0.5, 1.0, 2.0)):
        d = tmp_path / str(i)
        d.mkdir()
        paths.append((lag_file(d, tol), tol / E5))
    specs = [bracket.Spec(p, "u.after", 0.1, 5.0, tol=1e-3) for p, _ in paths]
    seen = []
    res = bracket.run(specs, workers=2, progress=lambda n, states: seen.append(n))
    for r, (_, exact) in zip(res, paths):
        _brackets(r, exact, 1e-3)
        # lo and hi, then bisection: (5 - 0.1) / 2^k <= 1e-3 needs k = 13; a search gets a
        # second probe in parallel only when the others need no worker
        assert 2 + 13 <= r.runs <= 2 * (2 + 13)
    assert seen == list(range(1, sum(r.runs for r in res) + 1))


def test_a_guess_saves_runs_and_a_wrong_guess_changes_nothing_but_the_count(lag):
    exact = 1.0 / E5
    plain = bracket.run([bracket.Spec(lag, "u.after", 0.1, 50.0, tol=1e-3)], workers=1)[0]
    near = bracket.run([bracket.Spec(lag, "u.after", 0.1, 50.0, tol=1e-3, guess=1.0,
                                     spread=0.01)], workers=1)[0]
    far = bracket.run([bracket.Spec(lag, "u.after", 0.1, 50.0, tol=1e-3, guess=40.0,
                                    spread=0.01)], workers=1)[0]
    for r in (plain, near, far):
        _brackets(r, exact, 1e-3)
    assert plain.runs == 2 + 16          # 49.9 / 2^16 < 1e-3
    assert near.runs <= 2 + 5            # 0.02 / 2^5 < 1e-3
    assert far.runs > near.runs
    # the guess is outside [lo, hi]: clipped, and the range's ends still decide
    r = bracket.run([bracket.Spec(lag, "u.after", 0.1, 0.5, tol=1e-3, guess=7.0)],
                    workers=1)[0]
    assert r.threshold == 0.5 and r.lowest_failure is None


def test_known_runs_are_used_and_not_repeated(lag):
    exact = 1.0 / E5
    r = bracket.threshold(lag, "u.after", 0.1, 50.0, tol=1e-3, workers=1,
                         known=[(0.5, True), (1.5, False), (3.0, False)])
    _brackets(r, exact, 1e-3)
    assert r.reused == 3 and r.runs == 10  # 1.0 / 2^10 < 1e-3: no run at lo or hi
    assert all(p["value"] not in (0.1, 50.0, 0.5, 1.5) for p in r.probes)
    assert r.as_dict()["reused_runs"] == 3


def test_passes_above_finds_the_smallest_passing_value(tmp_path):
    # the monitor's tol: a run with A = 1 passes for tol >= 1 - exp(-5)
    p = lag_file(tmp_path, 1.0)
    r = bracket.run([bracket.Spec(p, "mon.tol", 0.5, 1.5, tol=1e-4, passes_above=True,
                                  guess=0.9, spread=0.05)], workers=2)[0]
    assert r.lowest_failure < E5 * (1 + 1e-12) and E5 <= r.threshold * (1 + 1e-12)
    assert 0 < r.threshold - r.lowest_failure <= 1e-4
    assert all(p["status"] == ("ok" if p["value"] >= r.threshold else "failed")
               for p in r.probes)


def test_ends_of_the_range_decide_as_before(lag):
    r = bracket.run([bracket.Spec(lag, "u.after", 2.0, 3.0, tol=0.01, guess=2.5)],
                    workers=2)[0]
    assert r.threshold is None and r.lowest_failure == 2.0


def _two_lags(tmp_path):
    """Two lag diagrams whose monitors fail at a step height of 0.5 and 1.5 / E5."""
    paths = []
    for i, tol in enumerate((0.5, 1.5)):
        d = tmp_path / str(i)
        d.mkdir()
        paths.append(lag_file(d, tol))
    return paths


def test_a_search_after_another_starts_around_its_threshold(tmp_path):
    # the second lag fails the monitor at three times the step height of the first: waiting
    # for the first search and starting at 3x its result, the second needs only a few runs
    paths = _two_lags(tmp_path)
    first = bracket.Spec(paths[0], "u.after", 0.1, 50.0, tol=1e-3)
    alone = bracket.run([bracket.Spec(paths[1], "u.after", 0.1, 50.0, tol=1e-3)],
                        workers=1)[0]
    for workers in (1, 2):
        res = bracket.run([first, bracket.Spec(paths[1], "u.after", 0.1, 50.0, tol=1e-3,
                                               spread=2e-3, after=0, guess_scale=3.0)],
                          workers=workers)
        _brackets(res[0], 0.5 / E5, 1e-3)
        _brackets(res[1], 1.5 / E5, 1e-3)
        assert res[1].runs <= 6 < alone.runs
    with pytest.raises(ValueError, match="only for an earlier one"):
        bracket.run([bracket.Spec(paths[0], "u.after", 0.1, 5.0, after=0)], workers=1)


def test_each_search_is_reported_once_when_done_with_its_final_result(tmp_path):
    paths = _two_lags(tmp_path)
    # the first search is done before any run (its known runs bracket it within tol)
    specs = [bracket.Spec(paths[0], "u.after", 0.1, 50.0, tol=0.1,
                          known=((0.5, True), (0.55, False))),
             bracket.Spec(paths[1], "u.after", 0.1, 50.0, tol=1e-3)]
    for workers in (1, 2):
        told = []
        res = bracket.run(specs, workers=workers,
                          on_done=lambda i, r: told.append((i, r, len(told))))
        assert sorted(i for i, _, _ in told) == [0, 1]
        assert told[0][0] == 0 and told[0][1].runs == 0   # at once, before any run
        for i, r, _ in told:
            assert (r.threshold, r.lowest_failure, r.runs) == \
                (res[i].threshold, res[i].lowest_failure, res[i].runs)
        _brackets(res[1], 1.5 / E5, 1e-3)
