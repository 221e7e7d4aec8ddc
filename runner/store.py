"""Run folders: ``traces.csv``, ``traces.parquet`` and ``run.json``, written atomically.

Also reading runs back (``read_run``); comparing runs is ``runner.compare``, plotting them
``runner.plot``.
"""
from __future__ import annotations

import json
import os
import platform
import tempfile
from importlib import metadata
from typing import Any, Iterable

import numpy as np
import pandas as pd

from .errors import DiagramError


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("legcosim", "fmpy", "numpy", "scipy", "pandas"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


# The atomic write is public in runner.files; the old private names stay importable.
from .files import atomic_write as _atomic_write  # noqa: E402
from .files import umask as _umask  # noqa: E402,F401


def prepare_out(out: str, force: bool, marker: str = "run.json") -> None:
    """Create the run folder; refuse to overwrite an existing run unless ``force``."""
    if os.path.exists(out) and not os.path.isdir(out):
        raise DiagramError(f"--out {out}: exists and is not a folder", "<command line>")
    if os.path.isfile(os.path.join(out, marker)) and not force:
        raise DiagramError(f"--out {out}: already holds a run (use --force to overwrite)",
                           "<command line>")
    os.makedirs(out, exist_ok=True)


def write_run(out: str, traces: pd.DataFrame, meta: dict[str, Any]) -> None:
    """Write the traces (CSV and Parquet) and then ``run.json`` into ``out``."""
    os.makedirs(out, exist_ok=True)
    _atomic_write(os.path.join(out, "traces.csv"),
                  lambda p: traces.to_csv(p, index=False, float_format="%.17g"))
    try:
        _atomic_write(os.path.join(out, "traces.parquet"), lambda p: traces.to_parquet(p))
        meta.setdefault("files", []).append("traces.parquet")
    except ImportError:  # pyarrow missing: CSV stays authoritative
        meta["parquet"] = "unavailable (pyarrow not installed)"
    meta.setdefault("files", []).insert(0, "traces.csv")
    text = json.dumps(meta, indent=2, default=_json_default, allow_nan=False)

    def w(p):
        with open(p, "w") as f:
            f.write(text + "\n")
    _atomic_write(os.path.join(out, "run.json"), w)


def write_table(out: str, stem: str, df: pd.DataFrame) -> None:
    """``OUT/STEM.csv`` and ``OUT/STEM.parquet``, atomically."""
    os.makedirs(out, exist_ok=True)
    _atomic_write(os.path.join(out, stem + ".parquet"), lambda p: df.to_parquet(p))
    _atomic_write(os.path.join(out, stem + ".csv"),
                  lambda p: df.to_csv(p, index=False, float_format="%.17g"))


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def read_run(run: str) -> tuple[pd.DataFrame, dict]:
    """Traces and metadata of a run folder (or of a traces file)."""
    if os.path.isdir(run):
        meta_p = os.path.join(run, "run.json")
        meta = {}
        if os.path.exists(meta_p):
            with open(meta_p) as f:
                meta = json.load(f)
        pq, csv = os.path.join(run, "traces.parquet"), os.path.join(run, "traces.csv")
        if os.path.exists(pq):
            try:
                return pd.read_parquet(pq), meta
            except ImportError:
                pass
        if os.path.exists(csv):
            return pd.read_csv(csv), meta
        raise DiagramError("no traces.csv or traces.parquet in this folder", run)
    if not os.path.exists(run):
        raise DiagramError("no such run folder or file", run)
    if run.endswith(".parquet"):
        return pd.read_parquet(run), {}
    return pd.read_csv(run), {}
