"""Plotting traces of one or more runs, and writing figures.

A panel is a comma-separated list of entries; an entry is a signal (``hip.x``, ``hip.p[0]``,
or a port, ``hip.p``, for all of its elements) or an expression over signals
(``hip.x - ref.x``, ``1e3 * hypot(hip.p[0] - ref.p[0], hip.p[1] - ref.p[1])``: the loader's
safe evaluator, :func:`runner.core.expr.evaluate_signals`). Signals are looked up in each run
separately. Units come from ``run.json`` (one per element) and travel through expressions
with pint, so ``hip.x - ref.x`` is in ``m`` and ``unit="mm"`` converts it (a unit of another
dimension, or an expression mixing lengths and angles, is refused in one line). A run that
failed (or stopped early) is marked on every panel at the time it ended, with the reason in
the legend. Runs differ by line style as well as by colour (in a plot of one run, the
signals of a panel do: solid, dashed, dotted, in the order given, each over the ones before);
the file format follows the extension of the output name (``.png``, ``.pdf``, ``.svg``).
"""
from __future__ import annotations

import os
import re
import textwrap
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .columns import run_end, select
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.loader.portunits import column_unit

FORMATS = ("png", "pdf", "svg")
MAX_SUBPLOTS = 100  # in one figure: 2000 subplots would take minutes and gigabytes
STYLES = ("-", "--", ":", "-.")
FONT = 9  # the smallest text of a figure, in points
CMDLINE = "<command line>"
END_COLOUR = "black"  # the mark of a run's failure: no signal is drawn in it


def pyplot(window: bool = False):
    """matplotlib.pyplot: drawing off-screen (Agg), or, with ``window``, on the default
    interactive backend (DiagramError when there is none: no display)."""
    import matplotlib

    if not window:
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        return plt
    import matplotlib.pyplot as plt

    backend = plt.get_backend().lower()
    if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or \
            backend.startswith("module://matplotlib_inline"):
        why = "no display (DISPLAY is not set)" if not os.environ.get("DISPLAY") and \
            os.name == "posix" and not os.environ.get("WAYLAND_DISPLAY") else \
            f"matplotlib's backend '{backend}' draws no window"
        raise DiagramError(f"--show: cannot open a window here: {why}; write a file with -o",
                           CMDLINE)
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
    from legcosim.runner.core.files import atomic_write

    ext = check_output(out)
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    except OSError as e:
        raise DiagramError(f"cannot create its folder: {e.strerror}", out) from None
    try:
        atomic_write(out, lambda p: fig.savefig(p, dpi=dpi, format=ext))
    except OSError as e:
        raise DiagramError(f"cannot write: {e.strerror or e}", out) from None
    finally:
        pyplot().close(fig)


def _unit_label(cols, units: dict) -> str:
    us = []
    for c in cols:
        u = column_unit(units, c)
        if u and u not in us:
            us.append(u)
    return f" [{', '.join(us)}]" if us else ""


# -- entries: signals and expressions --------------------------------------------------------

def split_entries(spec: str) -> list[str]:
    """``"a,b"`` -> ``["a", "b"]``, keeping commas inside brackets (``max(a, b)``)."""
    out, depth, cur = [], 0, ""
    for ch in spec:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth <= 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    out.append(cur.strip())
    return [x for x in out if x]


def needed(signals: list[str]) -> list[str]:
    """The signals the ``--signals`` entries read (an expression's names; no ``time``):
    the columns to read of each run."""
    from legcosim.runner.core import expr

    out: list[str] = []
    for spec in signals:
        for entry in split_entries(spec):
            if expr._signal_name_of(entry) is not None:
                names = [entry]
            else:
                try:
                    names = expr.signal_names(entry)
                except expr.ExprError as e:
                    if not re.fullmatch(r"[\w.\[\]]+", entry):
                        raise DiagramError(f"--signals '{entry}': {e}", CMDLINE) from None
                    names = [entry]  # a name Python would not parse (a keyword): as it is
            out += [n for n in names if n != "time" and n not in out]
    return out


def _is_signal(df: pd.DataFrame, entry: str) -> bool:
    return entry in df.columns or any(c.startswith(entry + "[") for c in df.columns)


def _available(df: pd.DataFrame, entry: str) -> bool:
    """Whether this run has the signal, or every signal of the expression."""
    if _is_signal(df, entry):
        return True
    from legcosim.runner.core import expr

    try:
        return all(n == "time" or _is_signal(df, n) for n in expr.signal_names(entry))
    except expr.ExprError:
        return False


@dataclass
class Series:
    """One line of a panel: its name, values (over the run's ``time``) and unit."""

    name: str
    y: np.ndarray
    unit: str  # "" when not known


def _pint_unit(u: str):
    from legcosim.runner.core import units

    return units._unit(u)


def _fmt_unit(u) -> str:
    s = f"{u:~P}"
    return "" if s in ("", "dimensionless") else s


def _convert(s: Series, target: str | None, what: str) -> Series:
    if not target:
        return s
    from legcosim.runner.core import units

    if not s.unit:
        raise DiagramError(f"--unit {target}: the unit of '{what}' is not known (its run.json "
                           "names none)", CMDLINE)
    try:
        dst = _pint_unit(target)
    except ValueError as e:
        raise DiagramError(f"--unit {target}: {e}", CMDLINE) from None
    try:
        q = units.registry().Quantity(s.y, _pint_unit(s.unit)).to(dst)
    except Exception:  # noqa: BLE001 - pint.DimensionalityError
        raise DiagramError(f"--unit {target}: '{what}' is in {s.unit} "
                           f"({units._dim(_pint_unit(s.unit))}), {target} is "
                           f"{units._dim(dst)}", CMDLINE) from None
    return Series(s.name, np.asarray(q.magnitude, dtype=float), target)


def _signal(df, meta, entry) -> list[Series]:
    units = (meta or {}).get("units", {})
    return [Series(c, df[c].to_numpy(dtype=float), column_unit(units, c))
            for c in select(df, [entry])]


def _expression(df, meta, entry) -> list[Series]:
    """The columns of an expression over signals of one run (a port gives one column per
    element: ``hip.p - ref.p`` is two lines)."""
    from legcosim.runner.core import expr, units as U

    units = (meta or {}).get("units", {})
    try:
        names = expr.signal_names(entry)
    except expr.ExprError as e:
        raise DiagramError(f"--signals '{entry}': {e}", CMDLINE) from None
    cols: dict[str, list[Series]] = {}
    for n in names:
        if n == "time":
            cols[n] = [Series("time", df["time"].to_numpy(dtype=float), "s")]
        elif _is_signal(df, n):
            cols[n] = _signal(df, meta, n)
        else:
            select(df, [n])  # unknown: one line with a did-you-mean
    known = all(s.unit for v in cols.values() for s in v) and \
        all(len({s.unit for s in v}) == 1 for v in cols.values())
    Q = U.registry().Quantity if known and cols else None

    def lookup(name):
        v = cols[name]
        a = np.column_stack([s.y for s in v])
        return Q(a, _pint_unit(v[0].unit)) if Q else a
    try:
        r = expr.evaluate_signals(entry, lookup)
    except expr.ExprError as e:
        raise DiagramError(f"--signals '{entry}': {e}", CMDLINE) from None
    unit = ""
    if Q is not None and hasattr(r, "units"):
        unit, r = _fmt_unit(r.units), r.magnitude
    a = np.asarray(r, dtype=float)
    n = len(df)
    if a.ndim == 0:
        a = np.full((n, 1), float(a))
    a = a.reshape(n, -1) if a.size else np.zeros((n, 0))
    if a.shape[1] == 1:
        return [Series(entry, a[:, 0], unit)]
    return [Series(f"{entry} [{k}]", a[:, k], unit) for k in range(a.shape[1])]


def series(df: pd.DataFrame, meta: dict | None, entry: str) -> list[Series]:
    """The lines ``entry`` (a signal, a port or an expression) gives in one run."""
    if _is_signal(df, entry):
        return _signal(df, meta, entry)
    return _expression(df, meta, entry)


# -- the figure ----------------------------------------------------------------------------

def plot(runs: list[tuple[str, pd.DataFrame, dict]], signals: list[str], out: str,
         title: str | None = None, unit=None, xlim=None) -> None:
    """Write :func:`figure` to ``out`` (``.png``, ``.pdf`` or ``.svg``)."""
    check_output(out)
    figure_out(figure(runs, signals, title, unit=unit, xlim=xlim), out)


def show(runs, signals, title=None, unit=None, xlim=None) -> None:
    """Open :func:`figure` in a window (blocks until it is closed)."""
    plt = pyplot(window=True)
    figure(runs, signals, title, unit=unit, xlim=xlim, plt=plt)
    plt.show()


def _units_per_panel(unit, n: int) -> list[str | None]:
    if unit is None:
        return [None] * n
    us = [unit] if isinstance(unit, str) else list(unit)
    if len(us) == 1:
        return [None if us[0] in ("", "-") else us[0]] * n
    if len(us) != n:
        raise DiagramError(f"--unit: {len(us)} units for {n} panels; give one for all, or one "
                           "per --signals entry ('-' keeps a panel's own)", CMDLINE)
    return [None if u in ("", "-") else u for u in us]


def _window(t: np.ndarray, xlim) -> np.ndarray:
    if not xlim:
        return np.ones(len(t), dtype=bool)
    lo, hi = xlim
    k = np.nonzero((t >= lo) & (t <= hi))[0]
    m = np.zeros(len(t), dtype=bool)
    if len(k):  # one sample beyond each edge: the line reaches the frame
        m[max(k[0] - 1, 0):min(k[-1] + 2, len(t))] = True
    return m


def _unique_labels(runs) -> list[str]:
    labels = [r[0] for r in runs]
    if len(set(labels)) == len(labels):
        return labels
    return [f"{lab} ({i + 1})" if labels.count(lab) > 1 else lab
            for i, lab in enumerate(labels)]


def figure(runs: list[tuple[str, pd.DataFrame, dict]], signals: list[str],
           title: str | None = None, unit=None, xlim=None, plt=None):
    """One panel per entry of ``signals``; ``"a,b"`` draws a and b in the same panel; an
    entry may be an expression over signals. ``runs`` are ``(label, traces, run.json dict)``;
    ``unit`` converts every panel (a string) or each one (a list; ``"-"`` keeps one);
    ``xlim`` is ``(t0, t1)`` in s."""
    if len(signals) > MAX_SUBPLOTS:
        raise DiagramError(f"--signals: {len(signals)} subplots; at most {MAX_SUBPLOTS} in "
                           "one figure", CMDLINE)
    if xlim is not None and not (len(xlim) == 2 and float(xlim[0]) < float(xlim[1])):
        raise DiagramError(f"--xlim: {xlim}: give T0 T1 with T0 < T1 (seconds)", CMDLINE)
    targets = _units_per_panel(unit, len(signals))
    labels = _unique_labels(runs)
    panels = []  # per panel: per run: [Series]
    for spec, target in zip(signals, targets):
        wanted = split_entries(spec)
        if not wanted:
            raise DiagramError(f"--signals: empty entry '{spec}'", CMDLINE)
        per_run = []
        for _, df, meta in runs:
            lines = []
            for w in wanted:
                if not _available(df, w) and any(_available(d, w) for _, d, _ in runs):
                    continue  # a signal another run has: this run has no line for it
                lines += [_convert(s, target, s.name) for s in series(df, meta, w)]
            per_run.append(lines)
        panels.append((wanted, target, per_run))
    plt = plt or pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.6 * len(panels) + 1.0),
                             sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ends = [run_end(meta) for _, _, meta in runs]
    for ax, (wanted, target, per_run) in zip(axes[:, 0], panels):
        names: list[str] = []
        for lines in per_run:
            names += [s.name for s in lines if s.name not in names]
        us: list[str] = []
        for lines in per_run:
            for s in lines:
                if s.unit and s.unit not in us:
                    us.append(s.unit)
        for ri, ((_, df, _), lines) in enumerate(zip(runs, per_run)):
            t = df["time"].to_numpy(dtype=float)
            win = _window(t, xlim)
            for s in lines:
                k = names.index(s.name)  # a signal keeps its colour; a run, its style
                name = s.name if len(runs) == 1 else f"{labels[ri]}: {s.name}"
                # one run: the signals of a panel take the styles in turn, each drawn over
                # the ones before, so a signal on top of an equal one leaves it visible
                st = STYLES[(k if len(runs) == 1 else ri) % len(STYLES)]
                ax.plot(t[win], s.y[win], label=name, lw=1.3, ls=st,
                        color=colours[k % len(colours)])
        for ri, end in enumerate(ends):
            if end is None:
                continue
            who = labels[ri] + " " if len(runs) > 1 else ""
            short = end[1].split(":")[0]
            ax.axvline(end[0], color=END_COLOUR, lw=1.3, ls=STYLES[ri % len(STYLES)],
                       label=f"{who}{short}", zorder=5)
            ax.plot([end[0]], [1.0], marker="v", color=END_COLOUR, ms=7, clip_on=False,
                    transform=ax.get_xaxis_transform(), zorder=6)
        lab = ", ".join(wanted)
        if len(lab) > 48:
            lab = lab[:45] + "..."
        ax.set_ylabel(lab + (f" [{', '.join(us)}]" if us else ""), fontsize=FONT)
        ax.tick_params(labelsize=FONT)
        ax.grid(True, alpha=0.3)
        if len(names) > 1 or len(runs) > 1 or any(ends):
            ax.legend(loc="best", fontsize=FONT)
        if xlim:
            ax.set_xlim(float(xlim[0]), float(xlim[1]))
    axes[-1, 0].set_xlabel("time [s]", fontsize=FONT)
    notes = [f"{labels[i]} {e[1]}" if len(runs) > 1 else e[1][:1].upper() + e[1][1:]
             for i, e in enumerate(ends) if e]
    head = [title] if title else []
    text = "\n".join(head + [textwrap.fill(n, 110) for n in notes])
    if text:
        fig.suptitle(text, fontsize=FONT + 2 if title and not notes else FONT + 1)
    fig.tight_layout()
    return fig


def plot_differences(cmp, out: str, rtol: float, atol: float,
                     max_signals: int = 8, names: tuple[str, str] = ("A", "B"),
                     units: dict | None = None) -> None:
    """|a - b| of the worst signals against the tolerance band atol + rtol*|b|; ``names``
    of the two runs for the title, ``units`` (port -> unit, run.json's) for the y axes."""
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
