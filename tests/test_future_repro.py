"""The future-work entries of `legcosim reproduce` (repro/future.py) on shortened runs: the
QP-allocation and gear-efficiency experiments run through the same threshold search as the
baselines and appear in the report table beside the baseline and the thesis' number."""
from __future__ import annotations

from legcosim.repro.experiments import THESIS, Config
from legcosim.repro.future import FUTURE, future_text, future_thresholds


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
