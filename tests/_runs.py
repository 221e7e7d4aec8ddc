"""Run folders made without running anything: known traces, so that plot and compare tests
assert exact values (the runner's own runs are tested elsewhere)."""
from __future__ import annotations

import numpy as np

from legcosim.runner.store import folder as store


def write(path, t, signals: dict, units: dict | None = None, status: str = "ok", **meta) -> str:
    """A run folder at ``path``: ``time`` = ``t``, columns ``signals`` (name -> values),
    ``run.json`` with ``units``, ``status`` and any other ``meta`` (``failed_at``, ...)."""
    cols = ["time", *signals]
    rows = np.column_stack([np.asarray(t, float)] + [np.asarray(v, float) for v in
                                                     signals.values()])
    m = {"diagram": "made.yaml", "t_end": float(meta.pop("t_end", t[-1])), "step": 1e-3,
         "units": units or {}, "status": status, **meta}
    store.write_run(str(path), (cols, rows), m)
    return str(path)


def leg_pair(tmp_path):
    """A failed 'conventional' run (to 0.41 s) and a passing 'muscle' run (to 1 s) with the
    same signals: the hip leaves the reference from 0.3 s on by 0.1 (t - 0.3) m in the first,
    by 0.001 (t - 0.3) m in the second."""
    t = np.round(np.arange(0, 1.0005, 1e-3), 12)
    ref = 0.1 * t
    units = {"hip.x": "m", "ref.x": "m", "hip.q": ["rad", "m"], "m.i": "A"}

    def traces(k, n):
        tt = t[:n]
        return tt, {"hip.x": ref[:n] + k * np.maximum(tt - 0.3, 0), "ref.x": ref[:n],
                    "hip.q[0]": 0.5 + 0 * tt, "hip.q[1]": 0.2 + 0 * tt, "m.i": 2.0 + k * tt}
    ta, sa = traces(0.1, 411)
    tb, sb = traces(0.001, len(t))
    a = write(tmp_path / "conv", ta, sa, units, status="failed", failed_at=0.41,
              failed_block="fail", reason="hip position error: |u - ref| = 0.011 > 0.01",
              t_end=1.0)
    b = write(tmp_path / "musc", tb, sb, units, t_end=1.0)
    return a, b
