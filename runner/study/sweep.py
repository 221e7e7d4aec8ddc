"""Sweeps: many runs of one or more diagrams over parameter sets, one result row per run.

A sweep file (YAML)::

    diagrams: [case1_conventional.yaml, case1_muscle]   # relative to the sweep file, or shipped
    set: ["ref.T=1.0"]                    # fixed overrides for every run (optional)
    grid:                                 # the Cartesian product of these values ...
      force.F: [40, 50, 60]
    runs:                                 # ... and/or an explicit list of parameter sets
      - {force.F: 75, ref.case: 2}
    metrics:                              # optional, computed from each run's traces
      error:                              #   max |u - ref| over the run (Euclidean norm of
                                          #   the pair's difference; per element as [i])
        hip: [hip.p, ref.p]
      peak: [alloc_st.T, m_ank.i]         #   max |signal| (all elements of a port)

Runs go to a local process pool, or to a Dask ``distributed`` scheduler when one is named.
A run that fails or is invalid is a row with its status and error; the sweep goes on.
"""
from __future__ import annotations

import itertools
import math
import os
import time
from typing import Any

import numpy as np
import pandas as pd

from legcosim.runner.core.errors import DiagramError
from .probe import map_contained, map_timed, probe
from legcosim.runner.loader.yamlio import LList, LMap, load_file

SWEEP_KEYS = ("diagrams", "set", "grid", "runs", "metrics")
MAX_RUNS = 100_000      # runs in one sweep (the grid's size is checked before expanding it)
CONNECT_TIMEOUT = 10    # seconds to reach a Dask scheduler
CL = "<command line>"


def _columns(df: pd.DataFrame, name: str) -> list[str]:
    if name in df.columns:
        return [name]
    return [c for c in df.columns if c.startswith(name + "[")]


class Metrics:
    """Picklable metric computation over a run's traces."""

    def __init__(self, spec: dict | None):
        spec = spec or {}
        self.error = dict(spec.get("error", {}) or {})
        self.peak = list(spec.get("peak", []) or [])

    def __call__(self, df: pd.DataFrame) -> dict[str, float]:
        out: dict[str, float] = {}
        for label, (u, ref) in self.error.items():
            cu, cr = _columns(df, u), _columns(df, ref)
            if not cu or len(cu) != len(cr):
                out[f"error_{label}"] = float("nan")
                continue
            d = df[cu].to_numpy() - df[cr].to_numpy()
            # the Euclidean norm of the difference (|u - ref| for a scalar), as a
            # bound_monitor with norm: euclid judges it; per element below
            out[f"error_{label}"] = float(np.max(np.sqrt(np.sum(d * d, axis=1)))) \
                if len(d) else float("nan")
            if len(cu) > 1:
                for i, c in enumerate(cu):
                    out[f"error_{label}[{i}]"] = float(np.max(np.abs(d[:, i])))
        for s in self.peak:
            cols = _columns(df, s)
            for c in cols:
                out[f"peak_{c}"] = float(np.max(np.abs(df[c].to_numpy()))) if len(df) else \
                    float("nan")
        return out


def _crash_row(job, why: str) -> dict[str, Any]:
    return dict(job[2], status="error", error=why)


def _run_one(job) -> dict[str, Any]:
    path, overrides, params, metrics, engine = job
    row = dict(params)
    row.update(probe(path, list(overrides), metrics, engine=engine))
    return row


def load_sweep(path: str) -> tuple[list[tuple], list[str]]:
    """Jobs ``(diagram, overrides, row params, metrics)`` of a sweep file."""
    return sweep_jobs(load_file(path), path, os.path.dirname(os.path.abspath(path)))


def sweep_jobs(doc, path: str, base: str) -> tuple[list[tuple], list[str]]:
    """Jobs of a sweep given as a parsed document (``path``: its name in messages; ``base``:
    the folder its diagram names are relative to)."""
    if not isinstance(doc, LMap):
        raise DiagramError("a sweep file must be a mapping", path, 1)
    for k in doc:
        if k not in SWEEP_KEYS:
            raise DiagramError(f"unknown sweep key '{k}' (known: {', '.join(SWEEP_KEYS)})",
                               path, doc.line_of(k))
    diagrams = doc.get("diagrams")
    if isinstance(diagrams, str):
        diagrams = [diagrams]
    if not isinstance(diagrams, list) or not diagrams:
        raise DiagramError("'diagrams' must list at least one diagram file", path,
                           doc.line_of("diagrams"))
    dpaths, shown = [], {}
    for i, d in enumerate(diagrams):
        p = os.path.normpath(os.path.join(base, str(d)))
        shown[p] = os.path.relpath(p, base)
        if not os.path.isfile(p):
            line = diagrams.line_of(i) if isinstance(diagrams, LList) else doc.line
            from legcosim.runner.loader import includes

            try:  # a shipped diagram by name (case1_muscle) or as legcosim:case1_muscle.yaml
                p = includes.resolve_diagram(str(d))[0]
                shown[p] = str(d)
            except DiagramError as e:
                raise DiagramError(f"diagram '{d}': {e.message}", path, line) from None
            if not os.path.isfile(p):
                raise DiagramError(f"diagram '{d}': no such file", path, line)
        dpaths.append(p)
    fixed = [str(x) for x in doc.get("set", []) or []]
    sets: list[dict] = []
    grid = doc.get("grid")
    if grid is not None:
        if not isinstance(grid, LMap):
            raise DiagramError("'grid' must map block.param names to lists of values", path,
                               doc.line_of("grid"))
        keys = list(grid)
        vals = []
        for k in keys:
            v = grid[k]
            if not isinstance(v, list) or not v:
                raise DiagramError(f"grid '{k}' must be a non-empty list", path, grid.line_of(k))
            vals.append(v)
        size = math.prod(len(v) for v in vals)
        if size * max(1, len(dpaths)) > MAX_RUNS:
            raise DiagramError(f"the grid has {size:,} points ({' x '.join(str(len(v)) for v in vals)}"
                               f") for {len(dpaths)} diagram(s); at most {MAX_RUNS:,} runs in "
                               "one sweep", path, doc.line_of("grid"))
        sets += [dict(zip(keys, combo)) for combo in itertools.product(*vals)]
    runs = doc.get("runs")
    if runs is not None:
        if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
            raise DiagramError("'runs' must be a list of mappings block.param: value", path,
                               doc.line_of("runs"))
        sets += [dict(r) for r in runs]
    if len(sets) * len(dpaths) > MAX_RUNS:
        raise DiagramError(f"{len(sets) * len(dpaths):,} runs; at most {MAX_RUNS:,} in one sweep",
                           path, doc.line_of("runs") if runs is not None else doc.line)
    if not sets:
        sets = [{}]
    metrics = Metrics(doc.get("metrics"))
    jobs = []
    for d in dpaths:
        for s in sets:
            over = fixed + [f"{k}={v!r}" if not isinstance(v, str) else f"{k}={v}"
                            for k, v in s.items()]
            jobs.append((d, over, {"diagram": shown[d], **s}, metrics))
    return jobs, dpaths


def run_sweep(path: str, workers: int | None = None, scheduler: str | None = None,
              progress=None, engine: str | None = None,
              timeout: float | None = None) -> pd.DataFrame:
    """Run every job of a sweep file; one row per run, in the file's order. ``engine``: as
    for ``probe.probe`` (``best``: each worker compiles a diagram's loop once, or loads it
    from the cache, and reuses it for every parameter set). ``timeout``: seconds one run
    may take (each run then has a process of its own, killed at the timeout: an ``error``
    row). SIGINT/SIGTERM stop a local sweep with the finished rows kept: the others are
    ``error`` rows and ``df.attrs["stopped"]`` is the signal's number."""
    return run_jobs(load_sweep(path)[0], workers, scheduler, progress, engine, timeout)


def run_jobs(jobs: list[tuple], workers: int | None = None, scheduler: str | None = None,
             progress=None, engine: str | None = None,
             timeout: float | None = None) -> pd.DataFrame:
    """Run the jobs of :func:`sweep_jobs` (see :func:`run_sweep`)."""
    jobs = [j + (engine,) for j in jobs]
    t0 = time.perf_counter()
    rows: list[dict] = [None] * len(jobs)  # type: ignore[list-item]
    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise DiagramError("--scheduler needs dask's distributed package (pip install "
                               "'legcosim[dask]')", CL) from None
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except Exception as e:  # noqa: BLE001 - OSError, TimeoutError, ValueError, ...
            first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
            raise DiagramError(f"--scheduler {scheduler}: cannot connect: {first}", CL) \
                from None
        with client:
            futs = client.map(_run_one, jobs, pure=False)
            index = {f.key: i for i, f in enumerate(futs)}
            for fut in as_completed(futs):
                i = index[fut.key]
                try:
                    rows[i] = fut.result()
                except Exception as e:  # noqa: BLE001 - a worker died: keep a row
                    rows[i] = dict(jobs[i][2], status="error", error=f"{type(e).__name__}: {e}")
                if progress:
                    progress(1)
    else:
        n = max(1, workers or os.cpu_count() or 1)
        stopped: dict = {}
        if timeout is not None:
            rows, stopped["signal"] = map_timed(_run_one, jobs, n, _crash_row, timeout,
                                                progress=progress)
        else:
            rows = map_contained(_run_one, jobs, n, _crash_row, progress=progress,
                                 stopped=stopped)
    df = pd.DataFrame(rows)
    df.attrs["wall_s"] = time.perf_counter() - t0
    if not scheduler and stopped.get("signal"):
        df.attrs["stopped"] = int(stopped["signal"])
    return df
