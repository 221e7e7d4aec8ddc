"""Columns of a run's traces: which port a column belongs to, how wide each port is, which
columns a list of signals selects, and where a run that did not finish stopped: the pieces
that ``compare`` and ``plot`` share."""
from __future__ import annotations

import re

import pandas as pd

from legcosim.runner.core.errors import DiagramError

_ELEM = re.compile(r"^(.*)\[(\d+)\]$")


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


def run_end(meta: dict | None) -> tuple[float, str] | None:
    """``(time, text)`` where a run that did not run to its end stopped, or None."""
    m = meta or {}
    st = m.get("status")
    if st == "failed" or m.get("interrupted"):
        t = m.get("failed_at")
        blk = m.get("failed_block")
        what = "interrupted" if m.get("interrupted") else "failed"
        where = f" in block '{blk}'" if blk else ""
        reason = f": {m['reason']}" if m.get("reason") else ""
        return (float(t), f"{what} at t = {float(t):.6g} s{where}{reason}") \
            if isinstance(t, (int, float)) else None
    if st == "terminated" and isinstance(m.get("terminated_at"), (int, float)):
        return float(m["terminated_at"]), f"terminated at t = {m['terminated_at']:.6g} s"
    return None
