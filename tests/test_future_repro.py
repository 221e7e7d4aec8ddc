"""The future-work entries of `legcosim reproduce` (repro/future.py) on shortened runs: the
QP-allocation and gear-efficiency experiments run through the same threshold search as the
baselines and appear in the report table beside the baseline and the thesis' number."""
from __future__ import annotations

from legcosim.repro.experiments import THESIS, Config
from legcosim.repro.future import CONTROL, FUTURE, future_text, future_thresholds, gear_text


def test_future_thresholds_and_text_on_short_runs():
    cfg = Config(lo=10.0, hi=20.0, tol=5.0, t_end=0.05)   # before the force's onset
    fut = future_thresholds(cfg, workers=1)
    assert set(fut) == set(FUTURE)
    for name, d in fut.items():
        assert d["threshold"] == 20.0 and d["lowest_failure"] is None, name
        assert d["runs"] >= 1
    base = {"case1_muscle": {"threshold": 20.0}, "case1_conventional": {"threshold": 20.0}}
    text = "\n".join(future_text(fut, base, THESIS["threshold_N"]))
    assert "| case1_muscle_qp | 20.0 | 20.0 | 68.0 |" in text
    assert "| case1_conventional_eta72 | 20.0 | 20.0 | 43.0 |" in text
    assert f"| {CONTROL} | 20.0 | 20.0 | 43.0 |" in text
    assert "fails between" not in text     # no failure in the bracket: no comparison


def test_gear_text_compares_the_brackets_it_was_given():
    row = lambda a, b: {"threshold": a, "lowest_failure": b, "model": "case1_conventional"}
    base = {"case1_conventional": {"threshold": 43.0}}
    lim = {"tau_conv": 5.16444, "i_max": 5.0}
    same = " ".join(gear_text({"case1_conventional_eta72": row(73.5, 74.0),
                               CONTROL: row(73.8, 74.3)}, base, lim))
    assert "the same, so the braking ankle" in same and "7.17 N m" in same
    assert "43.0 N / eta = 59.7 N" in same
    apart = " ".join(gear_text({"case1_conventional_eta72": row(55.0, 55.5),
                                CONTROL: row(73.8, 74.3)}, base, lim))
    assert "the same" not in apart and "exceeds" not in apart
    # a lossy search that fails at its lower end has no threshold: no comparison, no crash
    low = " ".join(gear_text({"case1_conventional_eta72": row(None, 20.0),
                              CONTROL: row(73.8, 74.3)}, base, lim))
    assert "braking" in low and "exceeds" not in low and "fails between" not in low
