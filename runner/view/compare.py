"""Comparing two runs signal by signal (like Simulink's Data Inspector).

Two runs match when both finished (``run.json`` status ``ok``; ``allow_failed`` relaxes
that) and every signal agrees within the tolerance, with the same port widths. Runs on the
same time grid whose lengths differ (one failed or stopped earlier) are compared over the
time both cover, with a note; runs on different grids only with ``interpolate`` (B is
interpolated onto A's samples over the time span both cover). Besides the table of every
signal, a comparison knows when the runs first part (the earliest sample at which any
signal leaves the tolerance) and :func:`summary` says what matters in a few lines.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from legcosim.runner.core.errors import DiagramError

from .columns import port_of, select, widths

COLUMNS = ["signal", "passed", "max_abs", "max_rel", "t_max", "rms", "t_first", "note"]
SUMMARY_TOP = 5  # signals with the largest differences in the summary


@dataclass
class Comparison:
    table: pd.DataFrame             # one row per signal, failures first
    problems: list[str] = field(default_factory=list)  # run-level reasons to fail
    notes: list[str] = field(default_factory=list)     # run-level remarks that do not fail
    time: np.ndarray | None = None  # the compared samples
    diffs: dict = field(default_factory=dict)  # signal -> (a, b) on ``time``
    meta: tuple = (None, None)      # the two runs' run.json
    shorter: str | None = None      # "A" or "B": the run that ends first, when lengths differ
    rtol: float = 0.0
    atol: float = 0.0
    names: tuple = ("A", "B")      # the runs' names, for the summary
    units: dict = field(default_factory=dict)  # run.json's units, for the summary

    def summary(self, top: int = SUMMARY_TOP) -> list[str]:
        """:func:`summary` of this comparison: at most ``9 + top`` lines."""
        return summary(self, top=top)

    @property
    def first(self) -> dict | None:
        """The earliest sample at which a signal leaves the tolerance: ``{"t", "signal",
        "diff", "tol"}``, or None."""
        rows = self.table.dropna(subset=["t_first"]) if len(self.table) else self.table
        if not len(rows):
            return None
        r = rows.sort_values("t_first", kind="stable").iloc[0]
        x, y = self.diffs[r["signal"]]
        k = int(np.searchsorted(self.time, r["t_first"]))
        return {"t": float(r["t_first"]), "signal": r["signal"],
                "diff": float(abs(x[k] - y[k])), "tol": float(self.atol + self.rtol * abs(y[k]))}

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
    t, ia, bvals, shorter = _samples(a, b, interpolate, problems, notes)
    wa, wb = widths(a), widths(b)
    rows, diffs, seen = [], {}, set()
    for c in _names(a, b, signals):
        p = port_of(c)
        if p in wa and p in wb and wa[p] != wb[p]:
            if p not in seen:  # one row for the port
                seen.add(p)
                rows.append(_row(p, f"width {wa[p]} in A, {wb[p]} in B"))
            continue
        if c not in a.columns or c not in b.columns:
            rows.append(_row(c, "only in " + ("A" if c in a.columns else "B")))
            continue
        if len(t) == 0:
            rows.append(_row(c, "not compared"))
            continue
        x, y = a[c].to_numpy(dtype=float)[ia], bvals(c)
        rows.append(_differences(c, t, x, y, rtol, atol))
        diffs[c] = (x, y)
    table = pd.DataFrame(rows, columns=COLUMNS + ["_score"])
    if len(table):
        # failures first, the worst relative to the signal's size (its peak) on top
        table = table.assign(_score=table["_score"].fillna(np.inf).round(9),
                             _abs=table["max_abs"].fillna(np.inf)).sort_values(
            ["passed", "_score", "_abs"], ascending=[True, False, False], kind="stable")
        table = table.drop(columns="_abs")
        table = table.drop(columns="_score").reset_index(drop=True)
    else:
        table = table.drop(columns="_score")
        problems.append("no signal to compare")
    units = {**(meta_b or {}).get("units", {}), **(meta_a or {}).get("units", {})}
    return Comparison(table=table, problems=problems, notes=notes, time=t, diffs=diffs,
                      meta=(meta_a, meta_b), shorter=shorter, rtol=rtol, atol=atol,
                      units=units)


def _samples(a, b, interpolate: bool, problems: list, notes: list):
    """The compared samples: ``(times, A's row indices, column -> B's values there, which
    run ended earlier or None)``; the same grid or one a prefix of the other (the time both
    cover), else, with ``interpolate``, B interpolated onto A's samples in the common span."""
    ta, tb = a["time"].to_numpy(dtype=float), b["time"].to_numpy(dtype=float)
    n = min(len(ta), len(tb))
    same_grid = len(ta) == len(tb) and np.array_equal(ta, tb)
    prefix = not same_grid and n > 0 and np.array_equal(ta[:n], tb[:n])
    shorter = None
    if same_grid or prefix:  # one run ended earlier: the time both cover
        t, ia = ta[:n], np.arange(n)
        bvals = lambda c: b[c].to_numpy(dtype=float)[:n]  # noqa: E731
        if prefix:
            shorter = "A" if len(ta) < len(tb) else "B"
            other = "B" if shorter == "A" else "A"
            ts, to = (ta, tb) if shorter == "A" else (tb, ta)
            notes.append(f"{shorter} ends earlier ({len(ts)} samples to {ts[-1]:.6g} s; "
                         f"{other} {len(to)} to {to[-1]:.6g} s): compared over the time both "
                         f"cover, {t[0]:.6g}..{t[-1]:.6g} s")
        return t, ia, bvals, shorter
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
    return t, ia, bvals, shorter


def _names(a, b, signals) -> list[str]:
    """The columns to compare: those ``signals`` select in either run (an unknown one is
    an error with a did-you-mean), else every column of A, then B's others."""
    if not signals:
        return [c for c in a.columns if c != "time"] + \
            [c for c in b.columns if c != "time" and c not in a.columns]
    names: list[str] = []
    for s in signals:
        for df in (a, b):
            try:
                names += [c for c in select(df, [s]) if c not in names]
            except DiagramError:
                pass
        if not any(c == s or c.startswith(s + "[") for c in names):
            select(a, [s])  # raises with a did-you-mean
    return names


def _row(signal: str, note: str) -> dict:
    """The row of a signal that could not be compared."""
    return dict(signal=signal, passed=False, max_abs=np.nan, max_rel=np.nan, t_max=np.nan,
                rms=np.nan, t_first=np.nan, note=note)


def _differences(c: str, t, x, y, rtol: float, atol: float) -> dict:
    """The row of signal ``c``: A's values ``x`` against B's ``y`` at the times ``t``."""
    d = np.abs(x - y)
    d = np.where(np.isnan(x) & np.isnan(y), 0.0, d)
    nan_one = np.isnan(d)
    tol = atol + rtol * np.abs(y)
    ok = bool(np.all(d[~nan_one] <= tol[~nan_one])) and not nan_one.any()
    dd = np.where(nan_one, np.inf, d)
    k = int(np.argmax(dd))
    rel = np.where(d == 0, 0.0, d / np.maximum(np.abs(y), np.finfo(float).tiny))
    out = nan_one | (d > tol)
    j = int(np.argmax(out)) if out.any() else None
    with np.errstate(over="ignore", invalid="ignore"):
        rms = float(np.sqrt(np.mean(np.square(d[~nan_one])))) if (~nan_one).any() \
            else np.nan
    peak = max(float(np.nanmax(np.abs(x), initial=0.0)), float(np.nanmax(np.abs(y),
                                                                        initial=0.0)))
    return dict(signal=c, passed=ok, max_abs=float(dd[k]),
                max_rel=float(np.nanmax(np.where(nan_one, np.inf, rel))),
                t_max=float(t[k]) if dd[k] > 0 else np.nan, rms=rms,
                t_first=float(t[j]) if j is not None else np.nan,
                note="NaN in one run only" if nan_one.any() else "",
                _score=float(dd[k]) / peak if peak > 0 else float(dd[k]))


def to_records(cmp: Comparison) -> dict:
    """A JSON-ready dict with full float precision (NaN/inf as null)."""
    def num(v):
        return float(v) if isinstance(v, (float, np.floating)) and np.isfinite(v) else None

    rows = []
    for r in cmp.table.to_dict(orient="records"):
        rows.append({k: (num(v) if k in ("max_abs", "max_rel", "t_max", "rms", "t_first") else
                         bool(v) if k == "passed" else v) for k, v in r.items()})
    span = [float(cmp.time[0]), float(cmp.time[-1])] if cmp.time is not None and \
        len(cmp.time) else None
    return {"passed": cmp.passed, "problems": cmp.problems, "notes": cmp.notes,
            "runs": [run_status(m) for m in cmp.meta], "span": span, "shorter": cmp.shorter,
            "first_divergence": cmp.first, "signals": rows}


def run_status(meta: dict | None) -> dict:
    """``{"status", "t_end", "failed_at", "failed_block", "reason"}`` of one run."""
    m = meta or {}
    out = {"status": m.get("status", "unknown"), "t_end": m.get("t_end")}
    for k in ("failed_at", "failed_block", "reason", "terminated_at", "interrupted"):
        if m.get(k) is not None:
            out[k] = m[k]
    return out


def _status_line(meta: dict | None) -> str:
    st = run_status(meta)
    if st["status"] == "ok" and not st.get("interrupted"):
        return f"ok, ran to t = {st['t_end']:g} s" if isinstance(st["t_end"], (int, float)) \
            else "ok"
    from .columns import run_end

    end = run_end(meta)
    return end[1] if end else f"did not finish: status '{st['status']}'"


def summary(cmp: Comparison, names: tuple[str, str] | None = None, units: dict | None = None,
            top: int = SUMMARY_TOP) -> list[str]:
    """What matters, in at most ``9 + top`` lines: each run's status (where it failed and
    why), the time span compared, the signals the runs share, the first time any signal
    leaves the tolerance, the ``top`` signals that differ most (relative to their size: max
    and RMS of |A - B|, and when the max is) and the verdict."""
    from legcosim.runner.loader.portunits import column_unit

    names = names or cmp.names
    units = cmp.units if units is None else units
    lines = [f"{k} = {n}: {_status_line(m)}" for k, n, m in zip("AB", names, cmp.meta)]
    lines += [f"FAIL: {p}" for p in cmp.problems if not p.startswith("run ")]
    lines += [f"note: {x}" for x in cmp.notes if not x.startswith("run ")]
    t = cmp.table
    only = {k: int((t["note"] == f"only in {k}").sum()) for k in "AB"}
    widths = int(t["note"].str.startswith("width ").sum())
    compared = t[t["signal"].isin(list(cmp.diffs))]
    extra = ", ".join([f"{v} only in {k}" for k, v in only.items() if v] +
                      ([f"{widths} ports of different widths"] if widths else []))
    lines.append(f"signals: {len(compared)} compared" + (f"; {extra}" if extra else ""))
    f = cmp.first
    if f is not None:
        u = column_unit(units or {}, f["signal"])
        u = f" {u}" if u else ""
        lines.append(f"first beyond the tolerance: t = {f['t']:.6g} s, {f['signal']} "
                     f"(|A - B| = {f['diff']:.3g}{u} > {f['tol']:.3g}{u})")
    elif cmp.diffs:
        lines.append("no signal leaves the tolerance")
    bad = compared[~compared["passed"]]
    if len(bad):
        shown = bad.head(top)
        lines.append(f"largest differences (of {len(bad)}; relative to each signal's size):")
        w = max(len(s) for s in shown["signal"])
        uw = max([4] + [len(column_unit(units or {}, s)) for s in shown["signal"]])
        lines.append(f"  {'signal':<{w}}  {'unit':<{uw}}  {'max |A - B|':>11}  {'at t [s]':>9}"
                     f"  {'RMS':>9}")
        for _, r in shown.iterrows():
            u = column_unit(units or {}, r["signal"]) or "-"
            num = (lambda v, f=".3e": "-" if v != v else format(v, f))  # noqa: E731
            lines.append(f"  {r['signal']:<{w}}  {u:<{uw}}  {num(r['max_abs']):>11}  "
                         f"{num(r['t_max'], '.6g'):>9}  {num(r['rms']):>9}"
                         + (f"  {r['note']}" if r["note"] else ""))
    verdict = "the runs match" if cmp.passed else "the runs differ"
    if not cmp.passed and len(bad) == 0 and cmp.problems:  # (the signals agree, not the rest)
        verdict = f"the signals match, but {cmp.problems[0]}"
    lines.append(f"{len(compared) - len(bad)} of {len(compared)} compared signals within "
                 f"rtol={cmp.rtol:g}, atol={cmp.atol:g}: {verdict}")
    return lines
