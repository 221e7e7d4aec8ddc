"""Plotting traces of one or more runs, and writing figures.

Signals are looked up in each run separately; the y axes carry the ports' units (from
``run.json``); runs differ by line style as well as by colour; the file format follows the
extension of the output name (``.png``, ``.pdf``, ``.svg``).
"""
from __future__ import annotations

import os

import pandas as pd

from .compare import port_of, select
from .errors import DiagramError

FORMATS = ("png", "pdf", "svg")
STYLES = ("-", "--", ":", "-.")


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def check_output(out: str, formats=FORMATS) -> str:
    """The format of ``out`` from its extension; raise DiagramError if it is none we write."""
    ext = os.path.splitext(out)[1].lower().lstrip(".")
    if ext not in formats:
        raise DiagramError(f"cannot tell the format from the name: use one of "
                           f"{', '.join('.' + f for f in formats)}", out)
    d = os.path.dirname(os.path.abspath(out))
    if os.path.exists(d) and not os.path.isdir(d):
        raise DiagramError(f"'{os.path.dirname(out)}' is not a folder", out)
    return ext


def figure_out(fig, out: str, dpi: int = 120) -> None:
    """Save ``fig`` to ``out`` (format from the extension; folders created), atomically."""
    from .files import atomic_write

    ext = check_output(out)
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    except OSError as e:
        raise DiagramError(f"cannot create its folder: {e.strerror}", out) from None
    try:
        atomic_write(out, lambda p: fig.savefig(p, dpi=dpi, format=ext))
    finally:
        pyplot().close(fig)


def _unit_label(cols, units: dict) -> str:
    us = []
    for c in cols:
        u = units.get(port_of(c), "")
        if u and u not in us:
            us.append(u)
    return f" [{', '.join(us)}]" if us else ""


def plot(runs: list[tuple[str, pd.DataFrame, dict]], signals: list[str], out: str,
         title: str | None = None) -> None:
    """Write :func:`figure` to ``out`` (``.png``, ``.pdf`` or ``.svg``)."""
    check_output(out)
    figure_out(figure(runs, signals, title), out)


def figure(runs: list[tuple[str, pd.DataFrame, dict]], signals: list[str],
           title: str | None = None):
    """One subplot per entry of ``signals``; ``"a,b"`` draws a and b in the same subplot.
    ``runs`` are ``(label, traces, run.json dict)``."""
    groups = []
    for s in signals:
        wanted = [x.strip() for x in s.split(",") if x.strip()]
        per_run = []
        for label, df, _ in runs:
            cols = []
            for w in wanted:
                try:
                    cols += select(df, [w])
                except DiagramError:
                    pass
            per_run.append(cols)
        for w in wanted:  # a signal no run has: one line with a did-you-mean
            if not any(c == w or c.startswith(w + "[") for cols in per_run for c in cols):
                select(runs[0][1], [w])
        groups.append(per_run)
    plt = pyplot()
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 2.4 * len(groups) + 0.6),
                             sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, per_run in zip(axes[:, 0], groups):
        all_cols: list[str] = []
        units: dict = {}
        for (label, df, meta), cols in zip(runs, per_run):
            units.update(meta.get("units", {}) if meta else {})
            all_cols += [c for c in cols if c not in all_cols]
        for ri, ((label, df, meta), cols) in enumerate(zip(runs, per_run)):
            for c in cols:
                k = ri * len(all_cols) + all_cols.index(c)
                name = c if len(runs) == 1 else f"{label}: {c}"
                ax.plot(df["time"], df[c], label=name, lw=1.3, ls=STYLES[ri % len(STYLES)],
                        color=colours[k % len(colours)])
        lab = all_cols[0] if len(all_cols) == 1 else ", ".join(all_cols)
        if len(lab) > 40:
            lab = lab[:37] + "..."
        ax.set_ylabel(lab + _unit_label(all_cols, units), fontsize=8)
        ax.grid(True, alpha=0.3)
        if len(all_cols) > 1 or len(runs) > 1:
            ax.legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
