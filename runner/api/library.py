"""Library entry points used by the CLI (and by users' scripts): load, run, store."""
from __future__ import annotations

import os
import time
from typing import Callable

import math

from legcosim.runner.loader import diagram as _diagram
from legcosim.runner.engine.master import RunResult
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.store.folder import RunFolder, finish_files, versions
from legcosim.runner.store.stream import Stream, WriteError

CL = "<command line>"


def stream_meta(loaded: _diagram.Loaded) -> dict:
    """What ``run.json`` says of every run of ``loaded`` (the diagram, its times, the
    versions, parameters and units, when): the whole of it while the run is streamed
    (incomplete), the start of :func:`run_meta`."""
    every = log_every(loaded)
    meta = {"diagram": loaded.path, "diagram_sha256": loaded.sha256, "t_end": loaded.t_end,
            "step": loaded.step, "log_step": every * loaded.step, "log_every": every,
            "versions": versions(), "parameters": loaded.params,
            "units": loaded.units, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    # blocks that integrate with a solver of their own (Model Exchange FMUs): its settings
    solvers = {name: blk.solver_options() for name, blk in loaded.system.blocks.items()
               if callable(getattr(blk, "solver_options", None))}
    if solvers:
        meta["solvers"] = solvers
    return meta


def planned_rows(loaded: _diagram.Loaded) -> int:
    """The rows of traces a run of ``loaded`` logs when it reaches its end."""
    return round(loaded.t_end / loaded.step) // log_every(loaded) + 1


def log_every(loaded: _diagram.Loaded) -> int:
    """Every how many ticks a row is logged (``simulation.log_step`` / ``step``; 1 without
    it)."""
    ls = loaded.system.log_step
    return 1 if ls is None else max(1, round(ls / loaded.step))


def set_log_step(loaded: _diagram.Loaded, log_step: float) -> None:
    """Log every ``log_step`` seconds (``--log-step``: overrides ``simulation.log_step``); a
    positive integer multiple of the step."""
    h = loaded.step
    if isinstance(log_step, bool) or not isinstance(log_step, (int, float)) \
            or not math.isfinite(log_step) or log_step <= 0:
        raise DiagramError(f"--log-step must be a positive number of seconds, got "
                           f"{log_step!r}", CL)
    r = round(log_step / h)
    if r < 1 or abs(r * h - log_step) > 1e-9 * log_step:
        raise DiagramError(f"--log-step {log_step:g} s is not an integer multiple of the step "
                           f"{h:g} s", CL)
    loaded.system.log_step = r * h


_IMPORTED = time.time()  # (where the process start cannot be read)


def process_seconds() -> float:
    """Seconds since this process started (from ``/proc`` on Linux; elsewhere since this
    module was imported): ``process_s`` of ``run.json``, taken when it is written, the
    run's last step."""
    try:
        with open("/proc/self/stat") as f:
            start = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            up = float(f.read().split()[0])
        return max(0.0, up - start / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError, AttributeError):
        return time.time() - _IMPORTED


def run_meta(loaded: _diagram.Loaded, result: RunResult, extra: dict | None = None) -> dict:
    """The content of ``run.json`` for a run of ``loaded``."""
    meta = stream_meta(loaded)
    meta.update({
        "files": [],
        "status": result.status,
        "ticks": result.ticks,
        "rows": result.info.get("rows", len(result.table)),
        "wall_s": round(result.wall_s, 6),
        "engine": result.info.get("engine", "python"),
        "compile_s": round(result.info.get("compile_s", 0.0), 6),
        "setup_s": round(result.info.get("setup_s", 0.0), 6),
        "process_s": round(process_seconds(), 6),
        "trace_s": round(result.info.get("trace_s", 0.0), 6),
        "schedule": result.info.get("schedule", []),
    })
    if result.info.get("interpreted"):  # blocks called in Python: which and why
        meta["interpreted"] = dict(result.info["interpreted"])
    if result.status == "terminated":  # a clean end requested by a block's model (an FMU)
        meta["terminated_at"] = result.failed_at
        meta["terminated_by"] = result.failed_block
        meta["reason"] = result.reason
    elif result.status != "ok":
        meta["failed_at"] = result.failed_at
        meta["failed_block"] = result.failed_block
        meta["reason"] = result.reason
        if result.failure_sample:
            meta["failure_sample"] = dict(result.failure_sample)
    if result.interrupted:
        meta["interrupted"] = True
    if extra:
        meta.update(extra)
    return meta


def isolate_fmus(system) -> int:
    """Run every ``fmu`` block of ``system`` in a worker process (as ``isolate: true``
    does); returns how many FMU blocks there are."""
    from legcosim.runner.fmu import FMUBlock

    n = 0
    for blk in system.blocks.values():
        if isinstance(blk, FMUBlock):
            blk.run_isolated(blk.timeout)
            n += 1
    return n


def run(path: str, overrides=(), t_end: float | None = None, step: float | None = None,
        out: str | None = None, force: bool = False,
        progress: Callable[[int, int], None] | None = None, engine: str | None = None,
        notify: Callable[[str], None] | None = None, isolate: bool = False,
        log_step: float | None = None, csv: bool = False, keep: bool = True,
        strict: bool = False):
    """Load and run a diagram; write the run folder when ``out`` is given. ``strict``: every
    ``fmu`` block is ``strict`` (``--strict``).

    ``engine`` and ``notify`` go to :meth:`runner.engine.master.System.run` (which loop runs; a
    message when the compiled loop is being compiled). ``isolate`` runs every FMU in a
    worker process (see :mod:`runner.engine.isolate`). ``log_step``: log a row every so many seconds
    (overrides ``simulation.log_step``). With ``out``: ``traces.parquet`` is written as the
    run goes (:mod:`runner.store.stream`), ``traces.csv`` too with ``csv``; ``keep=False`` keeps
    no rows in memory (the result's ``table`` is then empty: read the folder with
    :func:`runner.store.runs.read_run`, only the columns you need), so memory stays flat however
    long the run (the command line's way).

    Returns ``(loaded, result)``. Invalid input raises :class:`runner.core.errors.DiagramError`;
    a failed run is a result with ``status == "failed"`` (traces up to the failure).
    """
    from legcosim.runner.fmu.description import strict_fmus

    with strict_fmus(strict):
        loaded = _diagram.load(path, overrides=overrides, t_end=t_end, step=step)
    if log_step is not None:
        set_log_step(loaded, log_step)
    if isolate:
        isolate_fmus(loaded.system)
    return loaded, run_loaded(loaded, out=out, force=force, progress=progress, engine=engine,
                              notify=notify, csv=csv, keep=keep)


def run_loaded(loaded: _diagram.Loaded, out: str | None = None, force: bool = False,
               progress: Callable[[int, int], None] | None = None,
               engine: str | None = None, notify: Callable[[str], None] | None = None,
               csv: bool = False, keep: bool = True) -> RunResult:
    """Run a loaded diagram (see :func:`run`); its result."""
    if out is None:
        return loaded.system.run(progress=progress, engine=engine, notify=notify)
    # the run folder is checked and locked before the simulation starts; its traces.parquet
    # grows in the staging folder as the run goes, and about every second the finished rows
    # also stream into --out as an incomplete run (see runner.store.stream: a killed run leaves them
    # readable); at the end the whole folder is published at once (see store.RunFolder)
    with RunFolder(out, force) as folder:
        try:
            with Stream(folder, stream_meta(loaded), planned=planned_rows(loaded)) as stream:
                result = loaded.system.run(progress=progress, engine=engine, notify=notify,
                                           on_chunk=stream, keep=keep)
                stream.finish(result.columns)
        except WriteError as e:
            from legcosim.runner.core.files import write_problem

            kept = ("the rows streamed so far stay in it, marked incomplete" if stream.started
                    else "it is unchanged")
            why = write_problem(e.cause, os.path.join(folder.shown, "traces.parquet"))
            raise DiagramError(f"--out {out}: {why}; {kept}", CL) from None
        result.info["trace_s"] = stream.hook_s
        meta = run_meta(loaded, result)
        folder.publish(lambda d: finish_files(d, meta, result.columns, stream.rows, csv=csv))
    return result
