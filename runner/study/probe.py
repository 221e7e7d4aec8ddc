"""One probe of a parameter search (a whole diagram run for its status, failure time and
metrics) and the worker pools that run many: what thresholds (:mod:`.bracket`) and sweeps
(:mod:`.sweep`) share.

Both run whole diagrams in worker processes (``concurrent.futures`` locally, or a Dask
``distributed`` cluster for sweeps) and only look at each run's status and traces, so they
work for any diagram with a failure criterion (a monitor block).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable

from legcosim.runner.core.errors import DiagramError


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
    from legcosim.runner.loader import diagram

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
        from legcosim.runner.engine import master as engine
        from legcosim.runner.fmu import archive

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

    from legcosim.runner.engine.isolate import _describe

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


def _child_alone(fn, job, conn) -> None:
    """A job's own process, in a process group of its own (so that it and what it starts
    can be killed together, and a terminal's Ctrl-C reaches only the parent)."""
    try:
        os.setpgid(0, 0)
    except OSError:
        pass
    _child(fn, job, conn)


def map_timed(fn, jobs: list, workers: int, crash_row: Callable[[Any, str], dict],
              timeout: float | None = None,
              progress: Callable[[int], None] | None = None) -> tuple[list, int | None]:
    """``[fn(job) for job in jobs]``, each job in a process of its own, ``workers`` at a
    time: a job whose process dies, or (with ``timeout``) gives no result within ``timeout``
    seconds, is ``crash_row(job, why)`` (its process group killed). SIGINT/SIGTERM
    (KeyboardInterrupt) kill the running jobs: every job not finished is then
    ``crash_row(job, "not finished: ...")``. Returns ``(rows, signal)``: the rows in order,
    and the signal that stopped the jobs (None: none did)."""
    import multiprocessing
    import signal as _signal
    from multiprocessing.connection import wait

    from legcosim.runner.core import signals
    from legcosim.runner.engine.isolate import _describe

    ctx = multiprocessing.get_context()
    out: list = [None] * len(jobs)
    pending = list(range(len(jobs)))
    running: dict[int, tuple] = {}
    stopped = None

    def end(i: int, row) -> None:
        p, r, _ = running.pop(i)
        for kill in (lambda: os.killpg(p.pid, _signal.SIGKILL), p.kill):
            try:
                kill()
            except (OSError, ValueError):
                pass
        p.join(5)
        r.close()
        out[i] = row
        if progress:
            progress(1)

    try:
        while pending or running:
            while pending and len(running) < max(1, workers):
                i = pending.pop(0)
                r, w = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child_alone, args=(fn, jobs[i], w), daemon=True)
                p.start()
                w.close()
                running[i] = (p, r, time.monotonic())
            wait([x[1] for x in running.values()] + [x[0].sentinel for x in running.values()],
                 timeout=0.2)
            now = time.monotonic()
            for i, (p, r, t0) in list(running.items()):
                if r.poll():
                    try:
                        kind, value = r.recv()
                    except (EOFError, OSError):
                        kind, value = None, None
                    if kind == "ok":
                        end(i, value)
                    elif kind == "raised":
                        end(i, crash_row(jobs[i], value))
                    else:
                        p.join(2)
                        end(i, crash_row(jobs[i], "the run's process died: "
                                         f"{_describe(p.exitcode)}"))
                elif not p.is_alive():
                    end(i, crash_row(jobs[i], f"the run's process died: "
                                     f"{_describe(p.exitcode)}"))
                elif timeout is not None and now - t0 > timeout:
                    end(i, crash_row(jobs[i], f"no result within --timeout {timeout:g} s "
                                     "(killed; a hang?)"))
    except KeyboardInterrupt:
        stopped = signals.received() or _signal.SIGINT
        name = _signal.Signals(stopped).name
        for i in list(running):
            end(i, crash_row(jobs[i], f"not finished: the sweep was stopped by {name}"))
        for i in pending:
            out[i] = crash_row(jobs[i], f"not run: the sweep was stopped by {name}")
    return out, stopped


def map_contained(fn, jobs: list, workers: int, crash_row: Callable[[Any, str], dict],
                  progress: Callable[[int], None] | None = None, executor=None,
                  stopped: dict | None = None) -> list:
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
    except KeyboardInterrupt:  # SIGINT/SIGTERM: the finished jobs stay, the others end now
        if stopped is None or not own:
            raise
        import signal as _signal

        from legcosim.runner.core import signals

        stopped["signal"] = signals.received() or _signal.SIGINT
        name = _signal.Signals(stopped["signal"]).name
        for p in list(getattr(ex, "_processes", {}).values()):  # a hanging one among them
            try:
                p.kill()
            except (OSError, ValueError):
                pass
        ex.shutdown(wait=False, cancel_futures=True)
        own = False
        for i in range(len(jobs)):
            if out[i] is None:
                out[i] = crash_row(jobs[i], f"not finished: the sweep was stopped by {name}")
        return out
    finally:
        if own:
            ex.shutdown(wait=True, cancel_futures=True)
    for i in sorted(broken):
        res, why = run_alone(fn, jobs[i])
        out[i] = res if why is None else crash_row(jobs[i], why)
        if progress:
            progress(1)
    return out
