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


def quiet_worker(share: int = 1) -> None:
    """Worker initializer: the worker's file descriptor 1 becomes its stderr, so that native
    code that prints (an FMU's printf) never mixes into the parent's stdout (``--json``);
    no faulthandler dump (a crash in native code is reported by the parent, in one line);
    with ``share`` workers, each gets 1/share of the trace and unpacked-FMU caps."""
    try:
        os.dup2(2, 1)
    except OSError:
        pass
    import signal

    # the pool ends its idle workers with SIGTERM when another worker died (a crash inside
    # an FMU): they end quietly, not through legcosim's handler (a traceback on stderr)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    import faulthandler

    faulthandler.disable()  # a crash in native code is reported by the parent, in one line
    if share > 1:  # the memory caps hold for all workers together, not for each
        from . import engine
        from .fmu import archive

        engine.MAX_TRACE_BYTES //= share
        archive.MAX_UNPACKED_BYTES //= share


def _child(fn, job, conn) -> None:
    quiet_worker()
    try:
        conn.send(("ok", fn(job)))
    except BaseException as e:  # noqa: BLE001 - reported to the parent
        conn.send(("raised", f"{type(e).__name__}: {e}"))
    conn.close()


def run_alone(fn, job) -> tuple[Any, str | None]:
    """``fn(job)`` in a process of its own: ``(result, None)``, or ``(None, why)`` when the
    process died (a segfault or ``exit()`` in native code) or ``fn`` raised."""
    import multiprocessing

    from .isolate import _describe

    ctx = multiprocessing.get_context()
    r, w = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_child, args=(fn, job, w), daemon=True)
    p.start()
    w.close()
    try:
        kind, value = r.recv()
    except (EOFError, OSError):
        kind, value = None, None
    finally:
        r.close()
        p.join()
    if kind == "ok":
        return value, None
    if kind == "raised":
        return None, value
    return None, f"the run's process died: {_describe(p.exitcode)}"


def map_contained(fn, jobs: list, workers: int, crash_row: Callable[[Any, str], dict],
                  progress: Callable[[int], None] | None = None, executor=None) -> list:
    """``[fn(job) for job in jobs]`` in worker processes, in order, where a job that kills
    its worker (a segfault or ``exit()`` inside an FMU) gives ``crash_row(job, why)`` and the
    other jobs complete. A dead worker breaks the whole pool without saying which job did
    it, so the jobs that were in the broken pool run again, each in a process of its own."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    out: list = [None] * len(jobs)
    broken: list[int] = []
    own = executor is None
    ex = ProcessPoolExecutor(max_workers=max(1, workers), initializer=quiet_worker,
                             initargs=(max(1, workers),)) if own else executor
    try:
        futs = {}
        for i, j in enumerate(jobs):
            try:
                futs[ex.submit(fn, j)] = i
            except (BrokenProcessPool, RuntimeError):
                broken.append(i)
        for fut in as_completed(futs):
            i = futs[fut]
            try:
                out[i] = fut.result()
            except BrokenProcessPool:
                broken.append(i)
                continue
            except Exception as e:  # noqa: BLE001 - a row, not a crash
                out[i] = crash_row(jobs[i], f"{type(e).__name__}: {e}")
            if progress:
                progress(1)
    finally:
        if own:
            ex.shutdown(wait=True, cancel_futures=True)
    for i in sorted(broken):
        res, why = run_alone(fn, jobs[i])
        out[i] = res if why is None else crash_row(jobs[i], why)
        if progress:
            progress(1)
    return out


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
    errors: list[dict] = field(default_factory=list)  # probes whose process died

    def as_dict(self) -> dict:
        d = dict(threshold=self.threshold, lowest_failure=self.lowest_failure,
                 runs=self.runs, wall_s=round(self.wall_s, 3))
        if self.errors:
            d["errors"] = [dict(value=e["value"], error=e["error"]) for e in self.errors]
        return d


class _Crashed(Exception):
    def __init__(self, errors):
        super().__init__("a probe crashed")
        self.errors = errors


def threshold(path: str, param: str, lo: float, hi: float, tol: float = 0.5,
              workers: int | None = None, overrides: list[str] | tuple = (),
              executor=None, progress: Callable | None = None) -> Threshold:
    """The largest value of ``param`` (``block.param``) in ``[lo, hi]`` for which the run
    does not fail, assuming runs pass below and fail above a single threshold.

    Each round runs ``workers`` probes in parallel, evenly inside the current bracket, and
    shrinks it to the interval between the highest passing and the lowest failing probe,
    until it is narrower than ``tol`` (or than the float spacing: no value is left strictly
    inside). ``lo`` and ``hi`` are probed first. ``progress(runs, bracket_width)`` is called
    after each round.

    A probe whose process dies (a segfault or ``exit()`` in an FMU) ends the search: the
    result then has ``errors`` (rows with the value and why) and no threshold.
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
    ex = ProcessPoolExecutor(max_workers=workers, initializer=quiet_worker,
                             initargs=(workers,)) if own else executor
    a_b: list = []

    def crash(job, why):
        return dict(status="error", error=why, crashed=True, value=job[2])

    def run_all(values):
        jobs = [(path, param, v, tuple(overrides)) for v in values]
        out = map_contained(_probe_value, jobs, workers, crash, executor=ex)
        probes.extend(out)
        for r in out:
            if r["status"] == "error" and not r.get("crashed"):
                raise DiagramError(f"run with {param}={r['value']!r} is invalid: {r['error']}",
                                   path)
        errors = [r for r in out if r["status"] == "error"]
        if errors:
            raise _Crashed(errors)
        if progress is not None:
            progress(len(probes), (a_b[1] - a_b[0]) if a_b else None)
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
        a_b[:] = [a, b]
        while b - a > tol:
            n = workers
            # probes strictly inside (a, b); none left: the bracket is at float spacing
            values = sorted({v for v in (a + (b - a) * (i + 1) / (n + 1) for i in range(n))
                             if a < v < b})
            if not values:
                break
            out = run_all(values)
            b = min([b] + [r["value"] for r in out if r["status"] != "ok"])
            # a non-monotone outcome (a pass above a failure) keeps the lower bracket
            a = max([a] + [r["value"] for r in out if r["status"] == "ok" and r["value"] < b])
            a_b[:] = [a, b]
        return Threshold(a, b, len(probes), time.perf_counter() - t0, probes)
    except _Crashed as c:
        return Threshold(None, None, len(probes), time.perf_counter() - t0, probes,
                         errors=c.errors)
    finally:
        if own and ex is not None:
            ex.shutdown()
