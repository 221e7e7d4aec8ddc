"""Library entry points used by the CLI (and by users' scripts): load, run, store."""
from __future__ import annotations

import time
from typing import Callable

from . import diagram as _diagram
from .engine import RunResult
from .store import prepare_out, versions, write_run


def run_meta(loaded: _diagram.Loaded, result: RunResult, extra: dict | None = None) -> dict:
    """The content of ``run.json`` for a run of ``loaded``."""
    meta = {
        "diagram": loaded.path,
        "diagram_sha256": loaded.sha256,
        "files": [],
        "status": result.status,
        "t_end": loaded.t_end,
        "step": loaded.step,
        "ticks": result.ticks,
        "wall_s": round(result.wall_s, 6),
        "engine": result.info.get("engine", "python"),
        "compile_s": round(result.info.get("compile_s", 0.0), 6),
        "versions": versions(),
        "parameters": loaded.params,
        "schedule": result.info.get("schedule", []),
        "units": loaded.units,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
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


def run(path: str, overrides=(), t_end: float | None = None, step: float | None = None,
        out: str | None = None, force: bool = False,
        progress: Callable[[int, int], None] | None = None, engine: str | None = None,
        notify: Callable[[str], None] | None = None):
    """Load and run a diagram; write the run folder when ``out`` is given.

    ``engine`` and ``notify`` go to :meth:`runner.engine.System.run` (which loop runs; a
    message when the compiled loop is being compiled).

    Returns ``(loaded, result)``. Invalid input raises :class:`runner.errors.DiagramError`;
    a failed run is a result with ``status == "failed"`` (traces up to the failure).
    """
    loaded = _diagram.load(path, overrides=overrides, t_end=t_end, step=step)
    if out is not None:
        prepare_out(out, force)
    result = loaded.system.run(progress=progress, engine=engine, notify=notify)
    if out is not None:
        write_run(out, result.traces, run_meta(loaded, result))
    return loaded, result
