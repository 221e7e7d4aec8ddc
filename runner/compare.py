"""Comparing two runs signal by signal (like Simulink's Data Inspector).

Two runs compare only when they are comparable: both finished (``run.json`` status ``ok``),
on the same time grid, with the same port widths. Anything else is a failed comparison that
says why, unless the caller allows it (``interpolate``: B is interpolated onto A's samples
over the time span both cover; ``allow_failed``: compare the traces of unfinished runs).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .errors import DiagramError

_ELEM = re.compile(r"^(.*)\[(\d+)\]$")
COLUMNS = ["signal", "passed", "max_abs", "max_rel", "t_max", "note"]


def port_of(column: str) -> str:
    """``"ik.q[1]"`` -> ``"ik.q"``; a scalar column is its own port."""
    m = _ELEM.match(column)
    return m.group(1) if m else column


def widths(df: pd.DataFrame) -> dict[str, int]:
    out: dict[str, int] = {}
    for c in df.columns:
        if c != "time":
            p = port_of(c)
            out[p] = out.get(p, 0) + 1
    return out


def columns_for(names: list[str], signals) -> list[str]:
    """``time`` and the columns of ``names`` that ``signals`` select (a port name selects all
    of its elements; a signal not there selects nothing): what to read of a run."""
    out = ["time"]
    for s in signals:
        out += [c for c in names if c != "time" and (c == s or c.startswith(s + "["))
                and c not in out]
    return out


def select(df, signals) -> list[str]:
    """Column names for ``signals`` (a port name selects all of its elements); ``df``: a
    DataFrame or the column names."""
    names = list(df.columns) if hasattr(df, "columns") else list(df)
    cols = [c for c in names if c != "time"]
    if not signals:
        return cols
    out = []
    for s in signals:
        if s in names and s != "time":
            out.append(s)
            continue
        elems = [c for c in cols if c.startswith(s + "[")]
        if not elems:
            from legcosim.blocks.base import did_you_mean

            raise DiagramError(f"unknown signal '{s}'{did_you_mean(s, cols)}", "<command line>")
        out += elems
    return out


@dataclass
class Comparison:
    table: pd.DataFrame             # one row per signal, failures first
    problems: list[str] = field(default_factory=list)  # run-level reasons to fail
    notes: list[str] = field(default_factory=list)     # run-level remarks that do not fail
    time: np.ndarray | None = None  # the compared samples
    diffs: dict = field(default_factory=dict)  # signal -> (a, b) on ``time``

    @property
    def passed(self) -> bool:
        return not self.problems and bool(self.table["passed"].all()) and len(self.table) > 0


def _status(meta: dict, label: str) -> str | None:
    if not meta:
        return None
    st = meta.get("status", "unknown")
    if st == "ok" and not meta.get("interrupted"):
        return None
    at = meta.get("failed_at")
    blk = meta.get("failed_block")
    where = (f" at t = {at:g} s" if isinstance(at, (int, float)) else "") + \
        (f" in block '{blk}'" if blk else "")
    return f"run {label} did not finish: status '{st}'{where}"


def _grid(t: np.ndarray) -> str:
    if len(t) == 0:
        return "no samples"
    step = f", step {np.median(np.diff(t)):.6g} s" if len(t) > 1 else ""
    return f"{t[0]:.6g}..{t[-1]:.6g} s, {len(t)} samples{step}"


def compare(a: pd.DataFrame, b: pd.DataFrame, meta_a: dict | None = None,
            meta_b: dict | None = None, signals=None, rtol: float = 1e-6, atol: float = 1e-9,
            interpolate: bool = False, allow_failed: bool = False) -> Comparison:
    """Per signal: pass/fail, max |a - b|, max relative difference and the time of the
    largest difference. A signal passes when ``|a - b| <= atol + rtol * |b|`` at every
    compared sample (NaN equals NaN)."""
    problems: list[str] = []
    notes: list[str] = []
    for meta, label in ((meta_a, "A"), (meta_b, "B")):
        s = _status(meta or {}, label)
        if s:
            (notes if allow_failed else problems).append(s)
    ta, tb = a["time"].to_numpy(dtype=float), b["time"].to_numpy(dtype=float)
    same_grid = len(ta) == len(tb) and np.array_equal(ta, tb)
    if same_grid:
        t, ia = ta, np.arange(len(ta))
        bvals = lambda c: b[c].to_numpy(dtype=float)  # noqa: E731
    else:
        msg = f"time grids differ: A {_grid(ta)}; B {_grid(tb)}"
        lo, hi = max(ta[0], tb[0]) if len(ta) and len(tb) else 0, \
            min(ta[-1], tb[-1]) if len(ta) and len(tb) else -1
        if not interpolate:
            problems.append(msg + " (--interpolate compares on the common span)")
            ia = np.arange(0)
        else:
            ia = np.nonzero((ta >= lo) & (ta <= hi))[0]
            notes.append(msg + f"; B interpolated onto A's samples in {lo:.6g}..{hi:.6g} s")
            if len(ia) == 0:
                problems.append("the runs share no time span")
        t = ta[ia]
        bvals = lambda c: np.interp(t, tb, b[c].to_numpy(dtype=float))  # noqa: E731
    wa, wb = widths(a), widths(b)
    if signals:
        names = []
        for s in signals:
            for df in (a, b):
                try:
                    names += [c for c in select(df, [s]) if c not in names]
                except DiagramError:
                    pass
            if not any(c == s or c.startswith(s + "[") for c in names):
                select(a, [s])  # raises with a did-you-mean
    else:
        names = [c for c in a.columns if c != "time"] + \
            [c for c in b.columns if c != "time" and c not in a.columns]
    rows, diffs, seen = [], {}, set()
    for c in names:
        p = port_of(c)
        if p in wa and p in wb and wa[p] != wb[p]:
            if p not in seen:  # one row for the port
                seen.add(p)
                rows.append(dict(signal=p, passed=False, max_abs=np.nan, max_rel=np.nan,
                                 t_max=np.nan, note=f"width {wa[p]} in A, {wb[p]} in B"))
            continue
        if c not in a.columns or c not in b.columns:
            rows.append(dict(signal=c, passed=False, max_abs=np.nan, max_rel=np.nan,
                             t_max=np.nan, note="only in " + ("A" if c in a.columns else "B")))
            continue
        if len(t) == 0:
            rows.append(dict(signal=c, passed=False, max_abs=np.nan, max_rel=np.nan,
                             t_max=np.nan, note="not compared"))
            continue
        x, y = a[c].to_numpy(dtype=float)[ia], bvals(c)
        d = np.abs(x - y)
        d = np.where(np.isnan(x) & np.isnan(y), 0.0, d)
        nan_one = np.isnan(d)
        tol = atol + rtol * np.abs(y)
        ok = bool(np.all(d[~nan_one] <= tol[~nan_one])) and not nan_one.any()
        dd = np.where(nan_one, np.inf, d)
        k = int(np.argmax(dd))
        rel = np.where(d == 0, 0.0, d / np.maximum(np.abs(y), np.finfo(float).tiny))
        rows.append(dict(signal=c, passed=ok, max_abs=float(dd[k]),
                         max_rel=float(np.nanmax(np.where(nan_one, np.inf, rel))),
                         t_max=float(t[k]) if dd[k] > 0 else np.nan,
                         note="NaN in one run only" if nan_one.any() else ""))
        diffs[c] = (x, y)
    table = pd.DataFrame(rows, columns=COLUMNS)
    if len(table):
        # failures first, the worst (relative to the tolerance) on top
        score = table["max_abs"].fillna(np.inf)
        table = table.assign(_s=score).sort_values(["passed", "_s"], ascending=[True, False],
                                                   kind="stable").drop(columns="_s")
        table = table.reset_index(drop=True)
    else:
        problems.append("no signal to compare")
    return Comparison(table=table, problems=problems, notes=notes, time=t, diffs=diffs)


def to_records(cmp: Comparison) -> dict:
    """A JSON-ready dict with full float precision (NaN/inf as null)."""
    def num(v):
        return float(v) if isinstance(v, (float, np.floating)) and np.isfinite(v) else None

    rows = []
    for r in cmp.table.to_dict(orient="records"):
        rows.append({k: (num(v) if k in ("max_abs", "max_rel", "t_max") else
                         bool(v) if k == "passed" else v) for k, v in r.items()})
    return {"passed": cmp.passed, "problems": cmp.problems, "notes": cmp.notes, "signals": rows}


def plot_differences(cmp: Comparison, out: str, rtol: float, atol: float,
                     max_signals: int = 8, names: tuple[str, str] = ("A", "B"),
                     units: dict | None = None) -> None:
    """|a - b| of the worst signals against the tolerance band atol + rtol*|b|; ``names``
    of the two runs for the title, ``units`` (port -> unit, run.json's) for the y axes."""
    from .plot import _unit_label, figure_out, pyplot

    plt = pyplot()
    shown = [s for s in cmp.table["signal"] if s in cmp.diffs][:max_signals]
    if not shown:
        raise DiagramError("nothing to plot: no signal was compared", out)
    fig, axes = plt.subplots(len(shown), 1, figsize=(8, 1.9 * len(shown) + 0.9), sharex=True,
                             squeeze=False)
    for k, (ax, c) in enumerate(zip(axes[:, 0], shown)):
        x, y = cmp.diffs[c]
        d = np.abs(x - y)
        band = atol + rtol * np.abs(y)
        floor = max(np.nanmin(band[band > 0]) if np.any(band > 0) else 1e-300, 1e-300) * 1e-3
        ax.fill_between(cmp.time, floor, band, color="tab:green", alpha=0.2, lw=0,
                        label="tolerance atol + rtol |B|")
        ax.plot(cmp.time, np.maximum(d, floor), color="tab:red", lw=1.0, label="|A - B|")
        ax.set_yscale("log")
        ax.set_ylabel(f"|A - B| {c}" + _unit_label([c], units or {}), fontsize=8)
        ax.grid(True, alpha=0.3, which="major")
        bad = d > band
        if bad.any():
            ax.plot(cmp.time[bad], d[bad], "x", color="tab:red", ms=3,
                    label="outside the tolerance")
        if k == 0:
            ax.legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"A = {names[0]}, B = {names[1]}: |A - B| against the tolerance "
                 f"(rtol={rtol:g}, atol={atol:g})", fontsize=10)
    fig.tight_layout()
    figure_out(fig, out)
