"""The Python API, ``legcosim.run`` / ``load`` / ``read`` / ``compare`` / ``sweep``: what
the command line does, for scripts and notebooks (see ``legcosim/__init__.py``).

Invalid input raises :class:`runner.core.errors.DiagramError` (``str()`` is ``FILE:LINE:
message``); a run that fails is a :class:`Run` with ``status == "failed"``, its traces up to
the failure. Nothing here prints.
"""
from __future__ import annotations

import os
from typing import Any, Mapping

import pandas as pd

from legcosim.runner.core.errors import DiagramError


def set_items(values: Mapping[str, Any] | None) -> list[str]:
    """``{"force.F": 50, "m.L": "0.08 mH"}`` -> ``["force.F=50", "m.L=0.08 mH"]`` (the
    ``--set`` items; a value is written as YAML, so lists and booleans keep their type)."""
    import yaml

    out = []
    for k, v in (values or {}).items():
        if isinstance(v, str):
            text = v
        else:
            if hasattr(v, "tolist"):  # numpy scalars and arrays
                v = v.tolist()
            text = yaml.safe_dump(v, default_flow_style=True).strip()
            text = text[:-4].strip() if text.endswith("\n...") else text.removesuffix("...")
        out.append(f"{k}={text.strip()}")
    return out


def _frame(df: pd.DataFrame, meta: dict | None) -> pd.DataFrame:
    """Traces indexed by time, with ``attrs["units"]`` (column -> unit, "" when unknown)."""
    from legcosim.runner.loader.portunits import column_unit

    out = df.set_index("time") if "time" in df.columns else df
    units = (meta or {}).get("units", {})
    out.attrs["units"] = {c: column_unit(units, c) for c in out.columns}
    return out


class Run:
    """One run: ``traces`` (a DataFrame indexed by time, in s; units in
    ``traces.attrs["units"]``), ``status`` (``"ok"``, ``"failed"``, ``"terminated"``),
    ``failed_at`` / ``failed_block`` / ``reason`` for a failed run, ``meta`` (what
    ``run.json`` says) and ``out`` (the run folder, or None)."""

    def __init__(self, traces: pd.DataFrame, meta: dict, out: str | None = None,
                 name: str | None = None):
        self.meta = meta
        self.out = out
        self.name = name or os.path.basename(str(meta.get("diagram", "run")))
        self._raw = traces
        self._traces: pd.DataFrame | None = None

    @property
    def traces(self) -> pd.DataFrame:
        if self._traces is None:
            self._traces = _frame(self._raw, self.meta)
        return self._traces

    @property
    def status(self) -> str:
        return self.meta.get("status", "unknown")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def failed_at(self) -> float | None:
        return self.meta.get("failed_at", self.meta.get("terminated_at"))

    @property
    def failed_block(self) -> str | None:
        return self.meta.get("failed_block", self.meta.get("terminated_by"))

    @property
    def reason(self) -> str | None:
        return self.meta.get("reason")

    @property
    def units(self) -> dict[str, str]:
        """Column -> unit ("" when not known)."""
        return dict(self.traces.attrs["units"])

    def figure(self, *signals: str, unit=None, xlim=None, title: str | None = None):
        """A matplotlib figure of ``signals`` (as ``legcosim plot --signals``: one panel per
        argument, ``"a,b"`` overlaid, expressions such as ``"hip.x - ref.x"``); ``unit``
        converts (``"mm"``); a failed run is marked where it failed."""
        from legcosim.runner.view import plot

        return plot.figure([(self.name, self._raw, self.meta)], list(signals), title,
                           unit=unit, xlim=xlim)

    def __repr__(self) -> str:
        end = f" at t = {self.failed_at:g} s" if self.failed_at is not None else ""
        return (f"<Run {self.name}: {self.status}{end}, {len(self._raw)} samples, "
                f"{len(self._raw.columns) - 1} signals>")


def load(diagram: str, set: Mapping[str, Any] | None = None, t_end: float | None = None,
         step: float | None = None):
    """Load and check a diagram (a file, or a shipped diagram's name) without running it:
    a :class:`runner.loader.diagram.Loaded` (``.system.blocks``, ``.params``, ``.units``, ...)."""
    from legcosim.runner.loader import diagram as _diagram

    return _diagram.load(diagram, overrides=set_items(set), t_end=t_end, step=step)


def run(diagram: str, set: Mapping[str, Any] | None = None, t_end: float | None = None,
        step: float | None = None, out: str | None = None, force: bool = False,
        engine: str | None = None) -> Run:
    """Run a diagram; ``set`` overrides parameters as ``--set`` does (``{"force.F": 50}``,
    values may carry units: ``{"m.L": "0.08 mH"}``); ``out`` also writes the run folder
    (``force`` replaces a run already there); ``engine`` as ``legcosim run --engine``."""
    from . import library as api

    loaded, res = api.run(diagram, overrides=set_items(set), t_end=t_end, step=step, out=out,
                          force=force, engine=engine)
    return Run(res.traces, api.run_meta(loaded, res), out=out,
               name=os.path.splitext(os.path.basename(str(loaded.path)))[0])


def read(folder: str, incomplete: bool = False, signals=None) -> Run:
    """A run stored in a folder (by ``legcosim run --out`` or ``run(out=...)``); with
    ``signals`` (names of signals or ports, or expressions over them) only the columns they
    need are read from its Parquet file."""
    from legcosim.runner.store import runs, folder as store

    cols = runs.columns_needed([store.columns_of(folder)], signals)[0] if signals else None
    df, meta = store.read_run(folder, allow_incomplete=incomplete, columns=cols)
    return Run(df, meta or {}, out=folder, name=os.path.basename(os.path.normpath(folder)))


def _as_run(x, signals=None) -> tuple[pd.DataFrame, dict]:
    if isinstance(x, Run):
        return x._raw, x.meta
    if isinstance(x, (str, os.PathLike)):
        r = read(str(x), signals=signals)
        return r._raw, r.meta
    if isinstance(x, pd.DataFrame):
        df = x.reset_index() if "time" not in x.columns and x.index.name == "time" else x
        return df, {"status": "ok"}
    raise DiagramError(f"compare: a Run, a run folder or a DataFrame, not {type(x).__name__}",
                       "compare()")


def compare(a, b, signals=None, rtol: float = 1e-6, atol: float = 1e-9,
            interpolate: bool = False, allow_failed: bool = False):
    """Compare two runs (:class:`Run` objects, run folders or DataFrames) as ``legcosim
    compare`` does: a :class:`runner.view.compare.Comparison` with ``.passed``, ``.table`` (one
    row per signal), ``.first`` (when they first part) and ``.summary()`` lines."""
    from legcosim.runner.view import compare as _compare

    (da, ma), (db, mb) = _as_run(a, signals), _as_run(b, signals)
    cmp = _compare.compare(da, db, ma, mb, signals=signals, rtol=rtol, atol=atol,
                           interpolate=interpolate, allow_failed=allow_failed)
    cmp.names = tuple(x.name if isinstance(x, Run) else str(x) if isinstance(x, str) else k
                      for x, k in ((a, "A"), (b, "B")))
    return cmp


def sweep(diagrams, grid: Mapping[str, list] | None = None, runs: list[dict] | None = None,
          set: Mapping[str, Any] | None = None, metrics: dict | None = None,
          workers: int | None = None, engine: str | None = None) -> pd.DataFrame:
    """Many runs, as ``legcosim sweep`` with the sweep file's keys as arguments: one row per
    diagram and parameter set (``grid``: every combination; ``runs``: a list of sets), with
    the run's status, failure time and the ``metrics``."""
    from legcosim.runner.study import sweep as _sweep
    from legcosim.runner.loader.yamlio import load_text

    import yaml

    doc: dict[str, Any] = {"diagrams": [diagrams] if isinstance(diagrams, str) else
                           list(diagrams)}
    if set:
        doc["set"] = set_items(set)
    if grid:
        doc["grid"] = {k: list(v) for k, v in grid.items()}
    if runs:
        doc["runs"] = [dict(r) for r in runs]
    if metrics:
        doc["metrics"] = metrics
    text = yaml.safe_dump(_plain(doc), sort_keys=False)
    jobs, _ = _sweep.sweep_jobs(load_text(text, "sweep()"), "sweep()", os.getcwd())
    return _sweep.run_jobs(jobs, workers=workers, engine=engine)


def _plain(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    return o
