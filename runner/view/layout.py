"""The picture of a diagram as geometry, for ``legcosim draw`` without Graphviz.

A layered (Sugiyama) layout with orthogonal wires, in points (1/72 inch, y downwards):

- **columns**: a block's column is the longest path to it from the sources along the
  execution order (feedback into a block with state is set aside), so signals flow left
  to right;
- **bands**: one horizontal band per file the blocks were defined in; inside a band, each
  column is a stack of blocks and of *lanes*, one for every wire that passes the column
  (a wire spanning several columns, or feedback running back), ordered by barycentre
  sweeps so that connected blocks sit level;
- **wires** run only where nothing else is: horizontally along a lane or a port's own row,
  vertically in the channels between columns, each vertical run on its own track of its
  channel (channels are as wide as their tracks need), so no wire crosses a box;
- **boxes** are sized by their text (name, type, one row per port), measured in the font
  they are drawn in (:data:`FONT` points, the smallest text of the picture).

:func:`geometry` returns a :class:`Geometry` that :func:`runner.view.show.figure` draws and that
tests check (no overlapping boxes, no wire through a box, the font size).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

FONT = 9.0          # pt: port labels and types (names are bold, 10 pt)
NAME_FONT = 10.0
ROW = 13.0          # pt between port rows
HEAD = 30.0         # pt: name and type above the ports
LANE = 7.0          # pt: the height of a lane (a wire passing a column)
GAP = 12.0          # pt between items of a stack
TRACK = 6.0         # pt between vertical tracks of a channel
CH_MARGIN = 14.0    # pt at each side of a channel
BAND_PAD = 22.0     # pt above a band's first item (its label) and below its last
BAND_GAP = 16.0     # pt between bands


@dataclass
class Box:
    name: str
    x: float
    y: float
    w: float
    h: float
    group: str
    inputs: list[tuple[str, float]] = field(default_factory=list)   # (label, y of the port)
    outputs: list[tuple[str, float]] = field(default_factory=list)

    def contains(self, x: float, y: float, pad: float = 0.0) -> bool:
        return self.x - pad < x < self.x + self.w + pad and self.y - pad < y < self.y + self.h + pad


@dataclass
class Wire:
    src: str            # "block.port" of the driver
    dst: str            # "block.port" of the reader
    points: list[tuple[float, float]]  # an orthogonal polyline, source port to input port
    feedback: bool
    group: str          # the source block's band


@dataclass
class Geometry:
    boxes: dict[str, Box]
    wires: list[Wire]
    bands: dict[str, tuple[float, float]]  # group -> (y top, y bottom)
    width: float
    height: float
    columns: dict[str, int]  # block -> column
    font: float = FONT


def _textw(text: str, size: float, bold: bool = False) -> float:
    """The width of ``text`` in points, in matplotlib's default font."""
    if not text:
        return 0.0
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import text_to_path

    fp = FontProperties(size=size, weight="bold" if bold else "normal")
    return float(text_to_path.get_text_width_height_descent(text, fp, ismath=False)[0])


def _label(name: str, width: int) -> str:
    return name + (f"[{width}]" if width != 1 else "")


def groups(loaded) -> dict[str, str]:
    """Block -> the name of the file it was defined in (its band)."""
    out = {}
    for n in loaded.system.blocks:
        w = loaded.block_where.get(n)
        f = w.file if w else "?"
        out[n] = os.path.splitext(os.path.basename(f.split(":")[-1]))[0]
    return out


def columns(loaded) -> tuple[dict[str, int], set[int]]:
    """Column of each block, and the indices (into ``system.connections``) of feedback."""
    import networkx as nx

    sysm = loaded.system
    order = sysm.compile()["order"]
    pos = {n: i for i, n in enumerate(order)}
    dag = nx.DiGraph()
    dag.add_nodes_from(sysm.blocks)
    back = set()
    for i, (s, d) in enumerate(sysm.connections):
        if pos[s.block] < pos[d.block]:
            dag.add_edge(s.block, d.block)
        else:
            back.add(i)
    col: dict[str, int] = {}
    for n in nx.topological_sort(dag):
        preds = list(dag.predecessors(n))
        col[n] = 1 + max(col[p] for p in preds) if preds else 0
    for n in reversed(list(nx.topological_sort(dag))):  # sources next to what they feed
        succ = list(dag.successors(n))
        if not list(dag.predecessors(n)) and succ:
            col[n] = max(0, min(col[s] for s in succ) - 1)
    return col, back


class _Item:
    """A block or a lane in one (band, column) stack."""

    def __init__(self, key, h: float, band: str):
        self.key, self.h, self.y, self.band = key, h, 0.0, band
        self.nbrs: list[_Item] = []

    @property
    def mid(self) -> float:
        return self.y + self.h / 2

    def want(self) -> float | None:
        """The mean height of its neighbours in its own band (None: it has none)."""
        ys = [n.mid for n in self.nbrs if n.band == self.band]
        return sum(ys) / len(ys) if ys else None


def _place(stack: list[_Item], top: float) -> None:
    """Place the items of a stack, in their order and without overlap, as near their
    neighbours' mean height as possible (least squares: runs of touching items move
    together, the pool-adjacent-violators way), none above ``top``."""
    if not stack:
        return
    want = [it.y if it.want() is None else it.want() - it.h / 2 for it in stack]
    off = [0.0]  # offset of each item from the top of a run that starts at item 0
    for a, b in zip(stack, stack[1:]):
        off.append(off[-1] + a.h + _gap(a, b))
    runs: list[list] = []  # [first, last, t]: item m of a run sits at t + off[m]
    for k in range(len(stack)):
        runs.append([k, k, want[k] - off[k]])
        while len(runs) > 1 and runs[-2][2] > runs[-1][2]:  # overlapping: one run
            lo, hi = runs[-2][0], runs[-1][1]
            runs[-2:] = [[lo, hi, sum(want[m] - off[m] for m in range(lo, hi + 1)) /
                          (hi - lo + 1)]]
    t_min = top - off[0]
    for lo, hi, t in runs:
        t_min = max(t, t_min)
        for m in range(lo, hi + 1):
            stack[m].y = t_min + off[m]


def _gap(a: _Item, b: _Item) -> float:
    """Space between two neighbours of a stack: lanes pack closely, boxes do not."""
    return 3.0 if a.h == LANE and b.h == LANE else GAP


def geometry(loaded) -> Geometry:
    """The layout of diagram ``loaded``: boxes in columns and bands, and orthogonal wires."""
    sysm = loaded.system
    col, back = columns(loaded)
    grp = groups(loaded)
    gnames = list(dict.fromkeys(grp[n] for n in sysm.blocks))
    ncol = max(col.values()) + 1
    size = _box_sizes(sysm)
    cells, items, paths = _stacks(sysm, col, back, grp, size)
    bands = _bands(cells, gnames, ncol)
    # columns' widths, then channels' tracks
    colw = [max([40.0] + [size[n][0] for n in sysm.blocks if col[n] == k]) for k in range(ncol)]
    legs, runs = _legs(sysm, col, back, items, paths)
    track, chw = _tracks(runs)
    x = chw.get(-1, 2 * CH_MARGIN)
    colx = []
    for k in range(ncol):
        colx.append(x)
        x += colw[k] + chw.get(k, 2 * CH_MARGIN)
    width = x
    boxes = _boxes(sysm, size, items, colx, col, grp)
    wires = _wires(sysm, boxes, legs, track, colx, colw, back, grp)
    height = max(hi for _, hi in bands.values()) if bands else 0.0
    return Geometry(boxes, wires, bands, width, height, col)


def _box_sizes(sysm) -> dict[str, tuple]:
    """Each box's size from its text: block -> (width, height, input labels, output labels)."""
    size = {}
    for n, blk in sysm.blocks.items():
        ins = [_label(p.name, w) for p, w in zip(blk.in_ports, blk.in_widths)]
        outs = [_label(p.name, w) for p, w in zip(blk.out_ports, blk.out_widths)]
        st = f", every {blk.dt * 1e3:g} ms" if blk.dt != sysm.step else ""
        w = max(_textw(n, NAME_FONT, True) + 16, _textw(blk.type_name + st, FONT) + 16,
                max([0] + [_textw(x, FONT) for x in ins]) +
                max([0] + [_textw(x, FONT) for x in outs]) + 22, 56)
        h = HEAD + ROW * max(len(ins), len(outs), 1) + 2
        size[n] = (w, h, ins, outs)
    return size


def _stacks(sysm, col: dict, back: set, grp: dict, size: dict):
    """The items (blocks and lanes) per (band, column), the blocks' items, each wire's path."""
    cells: dict[tuple[str, int], list[_Item]] = {}
    items: dict[str, _Item] = {}
    for n in sysm.blocks:
        it = items[n] = _Item(n, size[n][1], grp[n])
        cells.setdefault((grp[n], col[n]), []).append(it)
    paths: list[list[_Item]] = []  # per connection: the items it passes, in order
    for i, (s, d) in enumerate(sysm.connections):
        cs, cd = col[s.block], col[d.block]
        lanes = range(cs + 1, cd) if i not in back else range(cs, cd - 1, -1)
        path = [items[s.block]]
        for k in lanes:
            g = grp[s.block] if (i in back or k - cs <= cd - k) else grp[d.block]
            it = _Item(("lane", i, k), LANE, g)
            cells.setdefault((g, k), []).append(it)
            path.append(it)
        path.append(items[d.block])
        paths.append(path)
        for a, b in zip(path, path[1:]):
            a.nbrs.append(b)
            b.nbrs.append(a)
    return cells, items, paths


def _bands(cells: dict, gnames: list, ncol: int) -> dict[str, tuple[float, float]]:
    """Order each stack by barycentre sweeps, place the bands top to bottom; their spans."""
    for (g, k), stack in cells.items():
        y = 0.0
        for it in stack:
            it.y, y = y, y + it.h + GAP
    bands: dict[str, tuple[float, float]] = {}
    for sweep in range(8):
        top = 0.0
        for g in gnames:
            ks = range(ncol) if sweep % 2 == 0 else range(ncol - 1, -1, -1)
            for k in ks:
                stack = cells.get((g, k), [])
                stack.sort(key=lambda it: it.mid if it.want() is None else it.want())
                _place(stack, top + BAND_PAD)
            bottom = max([top + BAND_PAD] + [st[-1].y + st[-1].h for (gg, _), st in
                                             cells.items() if gg == g and st])
            bands[g] = (top, bottom + BAND_PAD / 2)
            top = bottom + BAND_PAD / 2 + BAND_GAP
    return bands


def _port_y(items: dict, n: str, i: int) -> float:
    """The y of port row ``i`` of block ``n``."""
    return items[n].y + HEAD + ROW * i + ROW / 2


def _legs(sysm, col: dict, back: set, items: dict, paths: list):
    """Each wire's vertical runs [(channel, y_from, y_to)], and each channel's runs."""
    # the vertical runs of each channel (channel k: right of column k; -1: left of column 0)
    runs: dict[int, list[list]] = {}
    legs = []  # per connection: [(channel, y_from, y_to)], in order
    for i, ((s, d), path) in enumerate(zip(sysm.connections, paths)):
        bs, bd = sysm.blocks[s.block], sysm.blocks[d.block]
        y0 = _port_y(items, s.block, [p.name for p in bs.out_ports].index(s.port))
        y1 = _port_y(items, d.block, [p.name for p in bd.in_ports].index(d.port))
        ys = [y0] + [it.mid for it in path[1:-1]] + [y1]
        cs = col[s.block]
        chans = [cs + j for j in range(len(ys) - 1)] if i not in back else \
            [cs - j for j in range(len(ys) - 1)]
        legs.append(list(zip(chans, ys, ys[1:])))
        for ch, ya, yb in legs[-1]:
            runs.setdefault(ch, []).append([f"{s.block}.{s.port}", ya, yb, i])
    return legs, runs


def _tracks(runs: dict):
    """Each run's track, (connection, channel) -> x offset in the channel; channels' widths."""
    track: dict[tuple[int, int], float] = {}  # (connection, channel) -> x offset in it
    chw: dict[int, float] = {}
    for ch, rs in runs.items():
        nets: dict[tuple, list] = {}  # one track for the runs of one net that leave one row
        for net, ya, yb, i in rs:
            if abs(ya - yb) < 0.01:  # straight on: no vertical run, no track
                track[(i, ch)] = CH_MARGIN
                continue
            nets.setdefault((net, round(ya, 3)), []).append((ya, yb, i))
        spans = sorted(((min(min(a, b) for a, b, _ in v), max(max(a, b) for a, b, _ in v),
                         [i for _, _, i in v]) for v in nets.values()), key=lambda r: r[0])
        ends: list[float] = []
        for lo, hi, ids in spans:
            t = next((j for j, e in enumerate(ends) if e + 4 < lo), None)
            if t is None:
                ends.append(hi)
                t = len(ends) - 1
            else:
                ends[t] = hi
            for i in ids:
                track[(i, ch)] = CH_MARGIN + t * TRACK
        chw[ch] = 2 * CH_MARGIN + max(0, len(ends) - 1) * TRACK
    return track, chw


def _boxes(sysm, size: dict, items: dict, colx: list, col: dict, grp: dict) -> dict[str, Box]:
    """The blocks' boxes, at their column's x and their item's y, with their ports' rows."""
    boxes: dict[str, Box] = {}
    for n, blk in sysm.blocks.items():
        w, h, ins, outs = size[n]
        it = items[n]
        boxes[n] = Box(n, colx[col[n]], it.y, w, h, grp[n],
                       [(lab, _port_y(items, n, j)) for j, lab in enumerate(ins)],
                       [(lab, _port_y(items, n, j)) for j, lab in enumerate(outs)])
    return boxes


def _wires(sysm, boxes: dict, legs: list, track: dict, colx: list, colw: list, back: set,
           grp: dict) -> list[Wire]:
    """The wires: each an orthogonal polyline along its legs' tracks and lanes."""
    def chan_x(ch: int) -> float:  # left end of channel ch
        return colx[ch] + colw[ch] if ch >= 0 else 0.0

    wires = []
    for i, (s, d) in enumerate(sysm.connections):
        bs = boxes[s.block]
        pts = [(bs.x + bs.w, legs[i][0][1])]
        for j, (ch, ya, yb) in enumerate(legs[i]):
            xt = chan_x(ch) + track[(i, ch)]
            pts += [(xt, ya), (xt, yb)]
            if j < len(legs[i]) - 1:  # across the next column, along its lane
                nxt = ch + 1 if i not in back else ch - 1
                if i not in back:
                    pts += [(colx[nxt], yb), (colx[nxt] + colw[nxt], yb)]
                else:
                    pts += [(colx[ch] + colw[ch], yb), (colx[ch], yb)]
        pts.append((boxes[d.block].x, legs[i][-1][2]))
        clean = [pts[0]]
        for p in pts[1:]:
            if p != clean[-1]:
                clean.append(p)
        wires.append(Wire(str(s), str(d), clean, i in back, grp[s.block]))
    return wires


def _cross(a, b, box: Box, pad: float) -> bool:
    """Whether the axis-parallel segment a-b passes through the inside of ``box``."""
    (x0, y0), (x1, y1) = a, b
    if y0 == y1:
        lo, hi = sorted((x0, x1))
        return box.y + pad < y0 < box.y + box.h - pad and lo < box.x + box.w - pad and \
            hi > box.x + pad
    lo, hi = sorted((y0, y1))
    return box.x + pad < x0 < box.x + box.w - pad and lo < box.y + box.h - pad and \
        hi > box.y + pad


def problems(geo: Geometry) -> list[str]:
    """What makes a picture unreadable: overlapping boxes, wires through boxes, wires that
    are not orthogonal. Empty for a good layout."""
    out = []
    bs = list(geo.boxes.values())
    for i, a in enumerate(bs):
        for b in bs[i + 1:]:
            if a.x < b.x + b.w and b.x < a.x + a.w and a.y < b.y + b.h and b.y < a.y + a.h:
                out.append(f"boxes '{a.name}' and '{b.name}' overlap")
    for w in geo.wires:
        for p, q in zip(w.points, w.points[1:]):
            if p[0] != q[0] and p[1] != q[1]:
                out.append(f"wire {w.src} -> {w.dst}: a slanted segment {p} -> {q}")
            for b in bs:
                if _cross(p, q, b, 0.5):
                    out.append(f"wire {w.src} -> {w.dst} crosses block '{b.name}'")
    return out
