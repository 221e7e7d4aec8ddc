"""Seeing a diagram: ``legcosim show`` (the merged diagram as text) and ``legcosim draw``
(a picture: blocks as boxes with their ports, connections as arrows, left to right along
the signal flow, one horizontal band per file the blocks were defined in).

The picture is drawn with networkx (graph, layering) and matplotlib; ``.dot`` writes
Graphviz source, and with Graphviz' ``dot`` on the PATH ``engine="dot"`` (the default when
it is there) renders PNG/SVG/PDF through it.
"""
from __future__ import annotations

import os
import shutil
import subprocess

from .errors import DiagramError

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


# -- layout --------------------------------------------------------------------------------

def _graph(loaded):
    import networkx as nx

    sysm = loaded.system
    g = nx.MultiDiGraph()
    for n in sysm.blocks:
        g.add_node(n)
    for s, d in sysm.connections:
        g.add_edge(s.block, d.block, src=s, dst=d)
    return g


def _layers(loaded, g) -> dict[str, int]:
    """Column of each block: the longest path from the sources, once feedback edges (those
    that close a cycle, into a block that breaks the loop) are set aside."""
    import networkx as nx

    order = loaded.system.compile()["order"]
    pos = {n: i for i, n in enumerate(order)}
    dag = nx.DiGraph()
    dag.add_nodes_from(g.nodes)
    for u, v in g.edges():
        if pos[u] < pos[v]:  # along the execution order: forward
            dag.add_edge(u, v)
    layer = {}
    for n in nx.topological_sort(dag):
        preds = list(dag.predecessors(n))
        layer[n] = 1 + max(layer[p] for p in preds) if preds else 0
    # sinks and blocks with no inputs sit next to their neighbours, not at the far edges
    for n in order:
        if not list(dag.predecessors(n)) and list(dag.successors(n)):
            layer[n] = max(0, min(layer[s] for s in dag.successors(n)) - 1)
    return layer


def _groups(loaded) -> dict[str, str]:
    out = {}
    for n in loaded.system.blocks:
        w = loaded.block_where.get(n)
        f = w.file if w else "?"
        out[n] = os.path.splitext(os.path.basename(f.split(":")[-1]))[0]
    return out


def layout(loaded):
    """``(x column, y row, group)`` per block: one horizontal band per group, rows inside a
    band ordered to keep connected blocks level (a few barycentre sweeps)."""
    g = _graph(loaded)
    layer = _layers(loaded, g)
    group = _groups(loaded)
    gnames = list(dict.fromkeys(group[n] for n in loaded.system.blocks))
    cells: dict[tuple[str, int], list[str]] = {}
    for n in loaded.system.blocks:
        cells.setdefault((group[n], layer[n]), []).append(n)
    height = {gn: max(len(v) for (gg, _), v in cells.items() if gg == gn) for gn in gnames}
    y = {}
    base = 0.0
    band = {}
    for gn in gnames:
        band[gn] = (base, base + height[gn])
        for (gg, _), v in cells.items():
            if gg == gn:
                off = (height[gn] - len(v)) / 2
                for i, n in enumerate(v):
                    y[n] = base + off + i
        base += height[gn] + 0.6
    und = g.to_undirected()
    for _ in range(6):  # barycentre sweeps, within each (group, column) cell
        for (gn, _), v in cells.items():
            bary = {}
            for n in v:
                nb = [y[m] for m in und.neighbors(n) if m != n]
                bary[n] = sum(nb) / len(nb) if nb else y[n]
            v.sort(key=lambda n: bary[n])
            lo, hi = band[gn]
            off = (hi - lo - len(v)) / 2
            for i, n in enumerate(v):
                y[n] = lo + off + i
    return {n: (layer[n], y[n], group[n]) for n in loaded.system.blocks}, band, g


# -- drawing -------------------------------------------------------------------------------

BOX_W, COL_W, ROW_H = 2.5, 4.2, 1.5


TYPE_H = 0.22  # the strip at the top of a box that holds the block's type


def _port_y(y0: float, h: float, i: int, n: int) -> float:
    return y0 + (h - TYPE_H) * (i + 1) / (n + 1)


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
    from .files import atomic_write as _atomic_write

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
        _atomic_write(out, lambda p: fig.savefig(p, format=ext, dpi=120))
    finally:
        pyplot().close(fig)
    return "matplotlib"


def figure(loaded, title: str | None = None):
    from matplotlib.patches import FancyBboxPatch, PathPatch, Rectangle
    from matplotlib.path import Path

    from .plot import pyplot

    plt = pyplot()
    pos, band, g = layout(loaded)
    sysm = loaded.system
    ncol = max(c for c, _, _ in pos.values()) + 1
    nrow = max(hi for _, hi in band.values())
    fig, ax = plt.subplots(figsize=(2.0 + ncol * COL_W * 0.62, 1.2 + nrow * ROW_H * 0.62))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    gcol = {gn: colours[i % len(colours)] for i, gn in enumerate(band)}
    box = {}
    for n, (c, r, gn) in pos.items():
        blk = sysm.blocks[n]
        npt = max(len(blk.in_ports), len(blk.out_ports), 1)
        h = min(ROW_H * 0.78, TYPE_H + 0.2 + 0.16 * npt)
        x0 = c * COL_W
        y0 = -(r * ROW_H) - h / 2 - ROW_H / 2
        box[n] = (x0, y0, h)
    # bands
    for gn, (lo, hi) in band.items():
        y_top, y_bot = -(lo * ROW_H) + 0.15, -(hi * ROW_H) - 0.15
        ax.add_patch(Rectangle((-1.3, y_bot), ncol * COL_W + 0.3, y_top - y_bot,
                               facecolor=gcol[gn], alpha=0.07, lw=0, zorder=0))
        ax.text(-1.2, y_top - 0.1, gn, fontsize=11, weight="bold", color=gcol[gn],
                va="top", ha="left", zorder=1)
    # connections
    for u, v, data in g.edges(data=True):
        s, dd = data["src"], data["dst"]
        bu, bv = sysm.blocks[u], sysm.blocks[v]
        xs, ys, hs = box[u]
        xd, yd, hd = box[v]
        oi = [p.name for p in bu.out_ports].index(s.port)
        ii = [p.name for p in bv.in_ports].index(dd.port)
        p0 = (xs + BOX_W, _port_y(ys, hs, len(bu.out_ports) - 1 - oi, len(bu.out_ports)))
        p1 = (xd, _port_y(yd, hd, len(bv.in_ports) - 1 - ii, len(bv.in_ports)))
        col = gcol[pos[u][2]]
        if p1[0] > p0[0]:  # forward: an S-curve
            k = max(0.8, (p1[0] - p0[0]) * 0.45)
            verts = [p0, (p0[0] + k, p0[1]), (p1[0] - k, p1[1]), p1]
            ls = "-"
        else:  # feedback: loop under the blocks
            low = min(p0[1], p1[1]) - ROW_H * 0.7
            verts = [p0, (p0[0] + 1.4, low), (p1[0] - 1.4, low), p1]
            ls = "--"
        path = Path(verts, [Path.MOVETO, Path.CURVE4, Path.CURVE4, Path.CURVE4])
        ax.add_patch(PathPatch(path, facecolor="none", edgecolor=col, lw=0.9, alpha=0.55,
                               ls=ls, zorder=2))
        ax.annotate("", xy=p1, xytext=(p1[0] - 0.05, p1[1]),
                    arrowprops=dict(arrowstyle="-|>", color=col, lw=0.8, alpha=0.8,
                                    mutation_scale=8), zorder=3)
    # blocks
    for n, (x0, y0, h) in box.items():
        blk = sysm.blocks[n]
        gn = pos[n][2]
        ax.add_patch(FancyBboxPatch((x0, y0), BOX_W, h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                    facecolor="white", edgecolor=gcol[gn], lw=1.4, zorder=5))
        ax.text(x0 + BOX_W / 2, y0 + h + 0.04, n, ha="center", va="bottom", fontsize=8.5,
                weight="bold", zorder=6)
        st = f", every {blk.dt * 1e3:g} ms" if blk.dt != sysm.step else ""
        ax.text(x0 + BOX_W / 2, y0 + h - TYPE_H / 2 - 0.02, blk.type_name + st, ha="center",
                va="center", fontsize=6.5, style="italic", color="0.35", zorder=6)
        ax.plot([x0 + 0.1, x0 + BOX_W - 0.1], [y0 + h - TYPE_H - 0.02] * 2, color=gcol[gn],
                lw=0.4, alpha=0.5, zorder=6)
        for i, (p, w) in enumerate(zip(blk.in_ports, blk.in_widths)):
            yy = _port_y(y0, h, len(blk.in_ports) - 1 - i, len(blk.in_ports))
            ax.text(x0 + 0.06, yy, p.name + (f"[{w}]" if w != 1 else ""), fontsize=5.5,
                    va="center", ha="left", zorder=6)
        for i, (p, w) in enumerate(zip(blk.out_ports, blk.out_widths)):
            yy = _port_y(y0, h, len(blk.out_ports) - 1 - i, len(blk.out_ports))
            ax.text(x0 + BOX_W - 0.06, yy, p.name + (f"[{w}]" if w != 1 else ""),
                    fontsize=5.5, va="center", ha="right", zorder=6)
    ax.set_xlim(-1.4, ncol * COL_W)
    ax.set_ylim(-(nrow * ROW_H) - 0.9, 0.5)
    ax.set_aspect("equal")
    ax.axis("off")
    name = os.path.basename(loaded.path)
    ax.set_title(title or f"{name}: {len(sysm.blocks)} blocks, {len(sysm.connections)} "
                 "connections (signal flow left to right; dashed: feedback)", fontsize=11)
    fig.tight_layout()
    return fig


def to_dot(loaded, title: str | None = None) -> str:
    """Graphviz source: record nodes with ports, one cluster per file, left to right."""
    sysm = loaded.system
    group = _groups(loaded)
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
