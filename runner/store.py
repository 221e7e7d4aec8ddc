"""Run folders: ``traces.csv``, ``traces.parquet`` and ``run.json``, written atomically.

Also reading runs back, comparing two runs signal by signal (like Simulink's Data
Inspector) and plotting traces.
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


def _atomic_write(path: str, write) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=d)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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


def select(df: pd.DataFrame, signals: Iterable[str] | None) -> list[str]:
    """Column names for ``signals`` (a port name selects all of its elements)."""
    cols = [c for c in df.columns if c != "time"]
    if not signals:
        return cols
    out = []
    for s in signals:
        if s in df.columns:
            out.append(s)
            continue
        elems = [c for c in cols if c.startswith(s + "[")]
        if not elems:
            import difflib

            close = difflib.get_close_matches(s, cols, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise DiagramError(f"unknown signal '{s}'{hint}", "<command line>")
        out += elems
    return out


def compare(a: pd.DataFrame, b: pd.DataFrame, signals=None, rtol: float = 1e-6,
            atol: float = 1e-9) -> pd.DataFrame:
    """Per-signal max |a - b|, max relative difference and pass/fail.

    Runs are compared at common time samples. A signal passes when
    ``|a - b| <= atol + rtol * |b|`` everywhere; a signal present in only one run fails.
    """
    ta, tb = a["time"].to_numpy(), b["time"].to_numpy()
    common, ia, ib = np.intersect1d(np.round(ta, 12), np.round(tb, 12), return_indices=True)
    names = select(a, signals) if signals else sorted(set(a.columns) | set(b.columns) - {"time"},
                                                     key=lambda c: (c not in a.columns, c))
    rows = []
    for c in names:
        if c == "time":
            continue
        if c not in a.columns or c not in b.columns:
            rows.append(dict(signal=c, max_abs=np.nan, max_rel=np.nan, passed=False,
                             note="only in " + ("A" if c in a.columns else "B")))
            continue
        x, y = a[c].to_numpy()[ia], b[c].to_numpy()[ib]
        d = np.abs(x - y)
        both_nan = np.isnan(x) & np.isnan(y)
        d = np.where(both_nan, 0.0, d)
        rel = d / np.maximum(np.abs(y), np.finfo(float).tiny)
        ok = bool(np.all(d <= atol + rtol * np.abs(y))) and len(common) > 0
        rows.append(dict(signal=c, max_abs=float(np.nanmax(d)) if len(d) else np.nan,
                         max_rel=float(np.nanmax(np.where(d == 0, 0, rel))) if len(d) else np.nan,
                         passed=ok, note="" if len(common) else "no common time samples"))
    return pd.DataFrame(rows, columns=["signal", "max_abs", "max_rel", "passed", "note"])


def plot(frames: list[tuple[str, pd.DataFrame]], signals: list[str], out_png: str,
         title: str | None = None) -> None:
    """One subplot per entry of ``signals``; ``"a,b"`` draws a and b in the same subplot.
    Each run is a line (labelled by run name when there are several)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [select(frames[0][1], s.split(",")) for s in signals]
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 2.4 * len(groups) + 0.6),
                             sharex=True, squeeze=False)
    for ax, cols in zip(axes[:, 0], groups):
        for label, df in frames:
            for c in cols:
                if c in df.columns:
                    name = c if len(frames) == 1 else f"{label}: {c}"
                    ax.plot(df["time"], df[c], label=name, lw=1.2)
        ax.set_ylabel(cols[0] if len(cols) == 1 else ", ".join(cols), fontsize=8)
        ax.grid(True, alpha=0.3)
        if len(cols) > 1 or len(frames) > 1:
            ax.legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _atomic_write(out_png, lambda p: fig.savefig(p, dpi=120, format="png"))
    plt.close(fig)
