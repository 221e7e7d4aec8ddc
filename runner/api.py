"""Library entry points used by the CLI (and by users' scripts): load, run, store."""
from __future__ import annotations

import os
import time
from typing import Callable

from . import diagram as _diagram
from .engine import RunResult
from .store import RunFolder, versions, write_run
from .stream import Stream


def stream_meta(loaded: _diagram.Loaded) -> dict:
    """What ``run.json`` says of every run of ``loaded`` (the diagram, its times, the
    versions, parameters and units, when): the whole of it while the run is streamed
    (incomplete), the start of :func:`run_meta`."""
    return {"diagram": loaded.path, "diagram_sha256": loaded.sha256, "t_end": loaded.t_end,
            "step": loaded.step, "versions": versions(), "parameters": loaded.params,
            "units": loaded.units, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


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
        "wall_s": round(result.wall_s, 6),
        "engine": result.info.get("engine", "python"),
        "compile_s": round(result.info.get("compile_s", 0.0), 6),
        "setup_s": round(result.info.get("setup_s", 0.0), 6),
        "process_s": round(process_seconds(), 6),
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
    if result.interrupted:
        meta["interrupted"] = True
    if extra:
        meta.update(extra)
    return meta


def isolate_fmus(system) -> int:
    """Run every ``fmu`` block of ``system`` in a worker process (as ``isolate: true``
    does); returns how many FMU blocks there are."""
    from .fmu import FMUBlock

    n = 0
    for blk in system.blocks.values():
        if isinstance(blk, FMUBlock):
            blk.run_isolated(blk.timeout)
            n += 1
    return n


def run(path: str, overrides=(), t_end: float | None = None, step: float | None = None,
        out: str | None = None, force: bool = False,
        progress: Callable[[int, int], None] | None = None, engine: str | None = None,
        notify: Callable[[str], None] | None = None, isolate: bool = False):
    """Load and run a diagram; write the run folder when ``out`` is given.

    ``engine`` and ``notify`` go to :meth:`runner.engine.System.run` (which loop runs; a
    message when the compiled loop is being compiled). ``isolate`` runs every FMU in a
    worker process (see :mod:`runner.isolate`).

    Returns ``(loaded, result)``. Invalid input raises :class:`runner.errors.DiagramError`;
    a failed run is a result with ``status == "failed"`` (traces up to the failure).
    """
    loaded = _diagram.load(path, overrides=overrides, t_end=t_end, step=step)
    if isolate:
        isolate_fmus(loaded.system)
    if out is None:
        return loaded, loaded.system.run(progress=progress, engine=engine, notify=notify)
    # the run folder is checked and locked before the simulation starts; the result is
    # published as a whole (see store.RunFolder); while it runs, the finished rows stream
    # into it about every second (see runner.stream: a killed run leaves them readable)
    with RunFolder(out, force) as folder:
        with Stream(folder, stream_meta(loaded)) as stream:
            result = loaded.system.run(progress=progress, engine=engine, notify=notify,
                                       on_chunk=stream)
        write_run(out, (result.columns, result.table), run_meta(loaded, result), folder=folder)
    return loaded, result
