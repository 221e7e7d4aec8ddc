"""``legcosim show`` and ``legcosim draw`` on every shipped diagram."""
from __future__ import annotations

import re

import pytest

from legcosim.runner.loader import diagram, includes
from legcosim.runner.view import show as view
from legcosim.runner.cli.commands import main

SHIPPED = [n for n, _, _ in includes.shipped()]


@pytest.mark.parametrize("name", SHIPPED)
def test_show_lists_every_block_connection_and_the_order(name, capsys):
    ld = diagram.load(name)
    assert main(["show", name]) == 0
    out = capsys.readouterr().out
    blocks = out.split("blocks (")[1].split("connections (")[0].strip().splitlines()[2:]
    assert len(blocks) == len(ld.system.blocks)
    for line, (bname, blk) in zip(blocks, ld.system.blocks.items()):
        cols = line.split()
        assert cols[0] == bname and cols[1] == blk.type_name
        assert re.match(r"legcosim:[\w/]+\.yaml:\d+$", cols[5]), line  # "0.0001 s" is 2
    conns = out.split("connections (")[1].split("execution order")[0].strip().splitlines()[1:]
    assert len(conns) == len(ld.system.connections)
    for line, (s, d) in zip(conns, ld.system.connections):
        assert line.split()[:3] == [str(s), "->", str(d)]
    order = out.split("execution order (each base step):")[1].strip().split(" -> ")
    assert order == ld.system.compile()["order"] and sorted(order) == sorted(ld.system.blocks)


def test_show_points_at_the_line_of_each_definition(tmp_path, capsys):
    p = tmp_path / "d.yaml"
    p.write_text("simulation: {t_end: 1, step: 0.5}\nblocks:\n  c: {type: clock}\n"
                 "  g: {type: gain, K: 2, sample_time: 1.0}\nconnections:\n  - c.t -> g.u\n")
    assert main(["show", str(p)]) == 0
    out = capsys.readouterr().out
    assert re.search(rf"\n  g +gain +function +1 s +{re.escape(str(p))}:4 +\(u\) -> \(y\)", out)
    assert re.search(rf"\n  c.t -> g.u +{re.escape(str(p))}:6\n", out)
    assert out.rstrip().endswith("c -> g")


@pytest.mark.parametrize("name", SHIPPED)
def test_draw_every_shipped_diagram(name, tmp_path):
    out = tmp_path / f"{name}.png"
    assert main(["draw", name, "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_draw_formats_and_layout(tmp_path, capsys):
    ld = diagram.load("case1_muscle")
    for ext, magic in (("svg", b"<?xml"), ("pdf", b"%PDF")):
        out = tmp_path / "sub" / f"m.{ext}"
        assert main(["draw", "case1_muscle", "-o", str(out), "--engine", "matplotlib"]) == 0
        assert out.read_bytes()[:len(magic)] == magic
    dot = tmp_path / "m.dot"
    assert main(["draw", "case1_muscle", "-o", str(dot)]) == 0
    text = dot.read_text()
    assert text.startswith("digraph diagram {") and "rankdir=LR" in text
    assert text.count(" -> ") == len(ld.system.connections)
    assert text.count("subgraph cluster_") == len(set(w.file for w in ld.block_where.values()))
    # left to right along the signal flow: every connection that is not feedback goes right
    geo = view.layout(ld)
    order = {n: i for i, n in enumerate(ld.system.compile()["order"])}
    for s, d in ld.system.connections:
        if order[s.block] < order[d.block]:
            assert geo.columns[s.block] < geo.columns[d.block], (s, d)
            assert geo.boxes[s.block].x + geo.boxes[s.block].w < geo.boxes[d.block].x
    # blocks of one file share a band, and bands do not overlap
    for b in geo.boxes.values():
        top, bottom = geo.bands[b.group]
        assert top <= b.y and b.y + b.h <= bottom
    spans = sorted(geo.bands.values())
    assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:]))
    capsys.readouterr()
    assert main(["draw", "case1_muscle", "-o", str(tmp_path / "m.jpg")]) == 2
    assert "use one of .png, .svg, .pdf, .dot" in capsys.readouterr().err
