"""Parameter searches over a diagram: failure thresholds and sweeps.

Both run whole diagrams in worker processes (``concurrent.futures`` locally, or a Dask
``distributed`` cluster for sweeps) and only look at each run's status and traces, so they
work for any diagram with a failure criterion (a monitor block).
"""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable

from .errors import DiagramError


def probe(path: str, overrides: list[str], metrics: Callable | None = None) -> dict:
    """Run ``path`` with ``overrides``; return status, failure time and optional metrics.

    A run that raises (a broken parameter set) is reported, never raised.
    """
    from . import diagram

    t0 = time.perf_counter()
    try:
        loaded = diagram.load(path, overrides=overrides)
        res = loaded.system.run()
    except DiagramError as e:
        return dict(status="error", error=str(e), wall_s=time.perf_counter() - t0)
    except Exception as e:  # noqa: BLE001 - a sweep row, not a crash
        return dict(status="error", error=f"{type(e).__name__}: {e}",
                    wall_s=time.perf_counter() - t0)
    row: dict[str, Any] = dict(status=res.status, failed_at=res.failed_at,
                               failed_block=res.failed_block, reason=res.reason,
                               wall_s=time.perf_counter() - t0)
    if metrics is not None:
        row.update(metrics(res.traces))
    return row


def _probe_value(args):
    path, param, value, extra = args
    r = probe(path, list(extra) + [f"{param}={value!r}"])
    r["value"] = value
    return r


@dataclass
class Threshold:
    """Result of :func:`threshold`: the largest passing value found, and the bracket."""

    threshold: float | None   # largest value that passed (None: even ``lo`` failed)
    lowest_failure: float | None  # smallest value that failed (None: even ``hi`` passed)
    runs: int
    wall_s: float
    probes: list[dict] = field(default_factory=list)

    def as_dict(self) -> dict:
        return dict(threshold=self.threshold, lowest_failure=self.lowest_failure,
                    runs=self.runs, wall_s=round(self.wall_s, 3))


def threshold(path: str, param: str, lo: float, hi: float, tol: float = 0.5,
              workers: int | None = None, overrides: list[str] | tuple = (),
              executor=None) -> Threshold:
    """The largest value of ``param`` (``block.param``) in ``[lo, hi]`` for which the run
    does not fail, assuming runs pass below and fail above a single threshold.

    Each round runs ``workers`` probes in parallel, evenly inside the current bracket, and
    shrinks it to the interval between the highest passing and the lowest failing probe,
    until it is narrower than ``tol``. ``lo`` and ``hi`` are probed first.
    """
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise DiagramError(f"--lo {lo} and --hi {hi} must be finite with lo < hi",
                           "<command line>")
    if not tol > 0:
        raise DiagramError("--tol must be > 0", "<command line>")
    workers = max(1, workers or os.cpu_count() or 1)
    t0 = time.perf_counter()
    probes: list[dict] = []
    own = executor is None
    ex = ProcessPoolExecutor(max_workers=workers) if own and workers > 1 else executor

    def run_all(values):
        jobs = [(path, param, v, tuple(overrides)) for v in values]
        out = list(ex.map(_probe_value, jobs)) if ex is not None else \
            [_probe_value(j) for j in jobs]
        for r in out:
            if r["status"] == "error":
                raise DiagramError(f"run with {param}={r['value']!r} is invalid: {r['error']}",
                                   path)
        probes.extend(out)
        return out

    try:
        ok_hi, bad_lo = None, None
        for r in run_all([lo, hi]):
            if r["status"] == "ok":
                ok_hi = r["value"] if ok_hi is None else max(ok_hi, r["value"])
            else:
                bad_lo = r["value"] if bad_lo is None else min(bad_lo, r["value"])
        if ok_hi is None or (bad_lo is not None and bad_lo <= lo) or bad_lo is None:
            # lo fails, or hi passes: nothing to bisect
            return Threshold(ok_hi, bad_lo, len(probes), time.perf_counter() - t0, probes)
        a, b = ok_hi, bad_lo
        while b - a > tol:
            n = workers
            values = [a + (b - a) * (i + 1) / (n + 1) for i in range(n)]
            out = run_all(values)
            b = min([b] + [r["value"] for r in out if r["status"] != "ok"])
            # a non-monotone outcome (a pass above a failure) keeps the lower bracket
            a = max([a] + [r["value"] for r in out if r["status"] == "ok" and r["value"] < b])
        return Threshold(a, b, len(probes), time.perf_counter() - t0, probes)
    finally:
        if own and ex is not None:
            ex.shutdown()
