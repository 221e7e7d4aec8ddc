"""Seeing a diagram: ``legcosim show`` (the merged diagram as text) and ``legcosim draw``
(a picture: blocks as boxes with their ports, connections as arrows, left to right along
the signal flow, one horizontal band per file the blocks were defined in).

Without Graphviz the picture is laid out by :mod:`runner.view.layout` (layers, one band per
file, orthogonal wires in the channels between columns: no box overlaps another, no wire
crosses a box) and drawn with matplotlib at its natural size, labels 9 pt; ``.dot`` writes
Graphviz source, and with Graphviz' ``dot`` on the PATH ``engine="dot"`` (the default when
it is there) renders PNG/SVG/PDF through it.
"""
from __future__ import annotations

import os
import shutil
import subprocess

from legcosim.runner.core.errors import DiagramError

FORMATS = ("png", "svg", "pdf", "dot")


def _fmt_s(v) -> str:
    return "-" if v is None else f"{v:g} s"


def show(loaded) -> str:
    """The merged diagram as text: blocks (type, sample time, where defined), connections
    (``src.port -> dst.port`` and where written) and the execution order."""
    sysm = loaded.system
    order = sysm.compile()["order"]
    lines = [f"diagram {loaded.path}: t_end {loaded.t_end:g} s, step {loaded.step:g} s"
             + (f", log_step {sysm.log_step:g} s" if sysm.log_step else ""),
             "files: " + ", ".join(loaded.files), "", f"blocks ({len(sysm.blocks)}):"]
    rows = []
    for name, blk in sysm.blocks.items():
        w = loaded.block_where.get(name)
        ins = ", ".join(f"{p.name}[{n}]" if n != 1 else p.name
                        for p, n in zip(blk.in_ports, blk.in_widths))
        outs = ", ".join(f"{p.name}[{n}]" if n != 1 else p.name
                         for p, n in zip(blk.out_ports, blk.out_widths))
        rows.append((name, blk.type_name, blk.kind, f"{blk.dt:g} s",
                     f"{w.file}:{w.line}" if w else "", f"({ins}) -> ({outs})"))
    head = ("name", "type", "kind", "sample", "defined at", "ports: in -> out")
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(5)]
    for r in [head] + rows:
        lines.append("  " + "  ".join(c.ljust(widths[i]) for i, c in enumerate(r[:5]))
                     + "  " + r[5])
    lines += ["", f"connections ({len(sysm.connections)}):"]
    texts = [f"{s} -> {d}" for s, d in sysm.connections]
    cw = max((len(t) for t in texts), default=0)
    for t, w in zip(texts, loaded.conn_where):
        lines.append(f"  {t.ljust(cw)}  {w.file}:{w.line}")
    lines += ["", "execution order (each base step):"]
    lines.append("  " + " -> ".join(order))
    return "\n".join(lines)


# -- the picture ------------------------------------------------------------------------------

def layout(loaded):
    """The geometry of the picture (:func:`runner.view.layout.geometry`)."""
    from .layout import geometry

    return geometry(loaded)


def draw(loaded, out: str, engine: str = "auto", title: str | None = None) -> str:
    """Write the picture of ``loaded`` to ``out`` (format from the extension). Returns the
    engine used (``matplotlib``, ``dot`` or ``dot-source``)."""
    ext = os.path.splitext(out)[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise DiagramError("cannot tell the format from the name: use one of "
                           + ", ".join("." + f for f in FORMATS), out)
    if engine not in ("auto", "dot", "matplotlib"):
        raise DiagramError(f"unknown engine '{engine}' (auto, dot, matplotlib)",
                           "<command line>")
    d = os.path.dirname(os.path.abspath(out))
    try:
        os.makedirs(d, exist_ok=True)
    except OSError as e:
        raise DiagramError(f"cannot create its folder: {e.strerror}", out) from None
    from legcosim.runner.core.files import atomic_write as _atomic_write

    if ext == "dot":
        text = to_dot(loaded, title)

        def write(p):
            with open(p, "w", encoding="utf-8") as f:
                f.write(text)
        _atomic_write(out, write)
        return "dot-source"
    dot = shutil.which("dot")
    if engine == "dot" and not dot:
        raise DiagramError("--engine dot: Graphviz' `dot` is not on the PATH", "<command line>")
    if dot and engine in ("auto", "dot"):
        text = to_dot(loaded, title)

        def render(p):
            r = subprocess.run([dot, f"-T{ext}", "-o", p], input=text, text=True,
                               capture_output=True, timeout=120)
            if r.returncode != 0:
                raise DiagramError(f"dot failed: {r.stderr.strip().splitlines()[:1]}", out)
        _atomic_write(out, render)
        return "dot"
    fig = figure(loaded, title)
    from .plot import pyplot

    try:
        _atomic_write(out, lambda p: fig.savefig(p, format=ext, dpi=DPI))
    finally:
        pyplot().close(fig)
    return "matplotlib"


DPI = 110  # of a PNG: a 9 pt label is 14 pixels high
MARGIN = 24.0  # pt around the picture
TITLE_H = 30.0  # pt above it


def figure(loaded, title: str | None = None):
    """The picture as a matplotlib figure at its natural size: one unit is one point, so
    the text is as large as :data:`runner.view.layout.FONT` says at the default size."""
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Rectangle

    from . import layout as L
    from .plot import pyplot

    plt = pyplot()
    geo = L.geometry(loaded)
    sysm = loaded.system
    name = os.path.basename(loaded.path)
    title = title or (f"{name}: {len(sysm.blocks)} blocks, {len(sysm.connections)} connections "
                      "(signal flow left to right; dashed: feedback)")
    tw = L._textw(title, L.NAME_FONT + 2)
    width = max(geo.width, tw + 2 * MARGIN)  # the title fits
    W, H = width + 2 * MARGIN, geo.height + 2 * MARGIN + TITLE_H
    fig = plt.figure(figsize=(W / 72, H / 72))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-MARGIN, width + MARGIN)
    ax.set_ylim(geo.height + MARGIN, -MARGIN - TITLE_H)  # y downwards, as the layout's
    ax.axis("off")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    gcol = {g: colours[i % len(colours)] for i, g in enumerate(geo.bands)}
    for g, (top, bottom) in geo.bands.items():
        ax.add_patch(Rectangle((-MARGIN / 2, top), geo.width + MARGIN, bottom - top,
                               facecolor=gcol[g], alpha=0.07, lw=0, zorder=0))
        ax.text(-MARGIN / 2 + 4, top + 4, g, fontsize=L.NAME_FONT + 1, weight="bold",
                color=gcol[g], va="top", ha="left", zorder=1)
    for w in geo.wires:
        xs, ys = zip(*w.points)
        ax.plot(xs, ys, color=gcol[w.group], lw=0.9, alpha=0.75, ls="--" if w.feedback else "-",
                solid_joinstyle="miter", zorder=2)
        (x1, y1) = w.points[-1]
        ax.add_patch(FancyArrowPatch((x1 - 7, y1), (x1, y1), arrowstyle="-|>",
                                     mutation_scale=7, color=gcol[w.group], lw=0.8, zorder=3))
    for n, b in geo.boxes.items():
        blk = sysm.blocks[n]
        c = gcol[b.group]
        ax.add_patch(FancyBboxPatch((b.x, b.y), b.w, b.h, boxstyle="round,pad=0,rounding_size=4",
                                    facecolor="white", edgecolor=c, lw=1.3, zorder=5))
        ax.text(b.x + b.w / 2, b.y + 4, n, ha="center", va="top", fontsize=L.NAME_FONT,
                weight="bold", zorder=6)
        st = f", every {blk.dt * 1e3:g} ms" if blk.dt != sysm.step else ""
        ax.text(b.x + b.w / 2, b.y + 17, blk.type_name + st, ha="center", va="top",
                fontsize=L.FONT, style="italic", color="0.35", zorder=6)
        ax.plot([b.x + 4, b.x + b.w - 4], [b.y + L.HEAD - 3] * 2, color=c, lw=0.5, alpha=0.5,
                zorder=6)
        for lab, y in b.inputs:
            ax.text(b.x + 5, y, lab, fontsize=L.FONT, va="center", ha="left", zorder=6)
        for lab, y in b.outputs:
            ax.text(b.x + b.w - 5, y, lab, fontsize=L.FONT, va="center", ha="right", zorder=6)
    ax.text(width / 2, -MARGIN - TITLE_H / 2, title, fontsize=L.NAME_FONT + 2, ha="center",
            va="center")
    return fig


def to_dot(loaded, title: str | None = None) -> str:
    """Graphviz source: record nodes with ports, one cluster per file, left to right."""
    from .layout import groups

    sysm = loaded.system
    group = groups(loaded)
    q = lambda s: '"' + str(s).replace('"', r'\"') + '"'  # noqa: E731
    esc = lambda s: str(s).replace("|", r"\|").replace("{", r"\{").replace("}", r"\}") \
        .replace("<", r"\<").replace(">", r"\>")  # noqa: E731
    lines = ["digraph diagram {", "  rankdir=LR;", "  node [shape=record, fontsize=10];",
             f"  label={q(title or os.path.basename(loaded.path))}; labelloc=t;"]
    for gi, gn in enumerate(dict.fromkeys(group.values())):
        lines.append(f"  subgraph cluster_{gi} {{ label={q(gn)}; style=rounded; color=gray;")
        for n, blk in sysm.blocks.items():
            if group[n] != gn:
                continue
            ins = "|".join(f"<i_{p.name}> {esc(p.name)}" for p in blk.in_ports)
            outs = "|".join(f"<o_{p.name}> {esc(p.name)}" for p in blk.out_ports)
            mid = f"{esc(n)}\\n{esc(blk.type_name)}"
            label = "{" + (f"{{{ins}}}|" if ins else "") + mid + (f"|{{{outs}}}" if outs
                                                                  else "") + "}"
            lines.append(f"    {q(n)} [label={q(label)}];")
        lines.append("  }")
    for s, d in sysm.connections:
        attrs = f' [label={q(str(s)[len(s.block) + len(s.port) + 1:])}]' if s.sel is not None \
            else ""
        lines.append(f"  {q(s.block)}:{q('o_' + s.port)}:e -> {q(d.block)}:{q('i_' + d.port)}:w"
                     f"{attrs};")
    lines.append("}")
    return "\n".join(lines) + "\n"
