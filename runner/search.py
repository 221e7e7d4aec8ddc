"""Parameter searches over a diagram: failure thresholds and sweeps.

Both run whole diagrams in worker processes (``concurrent.futures`` locally, or a Dask
``distributed`` cluster for sweeps) and only look at each run's status and traces, so they
work for any diagram with a failure criterion (a monitor block).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable

from .errors import DiagramError


def run_best(system, **kw):
    """``system.run(**kw)`` with the compiled loop (each kernel function compiled on first
    use, then loaded from the cache); an engine the diagram or ``$LEGCOSIM_ENGINE`` names
    wins."""
    if getattr(system, "engine", None) or os.environ.get("LEGCOSIM_ENGINE"):
        return system.run(**kw)
    return system.run(engine="best", **kw)  # decided after one setup of the blocks


def probe(path: str, overrides: list[str], metrics: Callable | None = None,
          engine: str | None = None) -> dict:
    """Run ``path`` with ``overrides``; return status, failure time and optional metrics
    (``metrics(traces)``; without it the run logs no signal). ``engine``: as
    ``System.run``'s, or ``"best"`` (:func:`run_best`).

    A run that raises (a broken parameter set) is reported, never raised.
    """
    from . import diagram

    t0 = time.perf_counter()
    try:
        loaded = diagram.load(path, overrides=overrides)
        log = None if metrics is not None else []  # (a verdict reads no trace: none kept)
        res = run_best(loaded.system, log=log) if engine == "best" else \
            loaded.system.run(engine=engine, log=log)
    except DiagramError as e:
        return dict(status="error", error=str(e), wall_s=time.perf_counter() - t0)
    except Exception as e:  # noqa: BLE001 - a sweep row, not a crash
        return dict(status="error", error=f"{type(e).__name__}: {e}",
                    wall_s=time.perf_counter() - t0)
    row: dict[str, Any] = dict(status=res.status, failed_at=res.failed_at,
                               failed_block=res.failed_block, reason=res.reason,
                               wall_s=time.perf_counter() - t0)
    fs = res.failure_sample or {}
    if "value" in fs and "limit" in fs:  # the failing sample of a monitor: what crossed what
        row.update(failed_value=fs["value"], failed_limit=fs["limit"])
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


@dataclass
class Threshold:
    """Result of :func:`threshold`: the largest passing value found, and the bracket."""

    threshold: float | None   # largest value that passed (None: even ``lo`` failed)
    lowest_failure: float | None  # smallest value that failed (None: even ``hi`` passed)
    runs: int
    wall_s: float
    probes: list[dict] = field(default_factory=list)
    errors: list[dict] = field(default_factory=list)  # probes whose process died
    reused: int = 0           # earlier runs (``known``) the search started from

    def as_dict(self) -> dict:
        d = dict(threshold=self.threshold, lowest_failure=self.lowest_failure,
                 runs=self.runs, wall_s=round(self.wall_s, 3))
        if self.reused:
            d["reused_runs"] = self.reused
        if self.errors:
            d["errors"] = [dict(value=e["value"], error=e["error"]) for e in self.errors]
        return d


def threshold(path: str, param: str, lo: float, hi: float, tol: float = 0.5,
              workers: int | None = None, overrides: list[str] | tuple = (),
              executor=None, progress: Callable | None = None, guess: float | None = None,
              spread: float | None = None, known=(), engine: str | None = None) -> Threshold:
    """The largest value of ``param`` (``block.param``) in ``[lo, hi]`` for which the run
    does not fail, assuming runs pass below and fail above a single threshold.

    ``lo`` and ``hi`` are probed first (or, with a ``guess``, values around it, farther
    and farther until one passes and one fails; ``known``: ``(value, passed)`` pairs of
    earlier runs with the same diagram and overrides). Then the bracket between the highest
    passing and the lowest failing value is bisected until it is at most ``tol`` wide (or
    no float is left inside), ``workers`` runs at a time (see :mod:`.bracket`).
    ``progress(runs, bracket_width)`` is called after each run; ``engine`` as for
    :func:`probe`.

    A probe whose process dies (a segfault or ``exit()`` in an FMU) ends the search: the
    result then has ``errors`` (rows with the value and why) and no threshold.
    """
    from . import bracket

    spec = bracket.Spec(path, param, lo, hi, tol, tuple(overrides), guess, spread,
                        tuple(known), engine=engine)
    cb = None
    if progress is not None:
        def cb(runs, states):
            a, b = states[0].bracket()
            progress(runs, None if a is None or b is None else b - a)
    workers = max(1, workers or os.cpu_count() or 1)
    return bracket.run([spec], workers, executor, cb)[0]
