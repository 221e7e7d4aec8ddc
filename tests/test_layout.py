"""``legcosim draw`` without Graphviz is readable: no box overlaps another, no wire crosses a
box, wires are orthogonal and end at their ports, labels are at least 9 pt at the picture's
natural size (checked on the layout's geometry, and on the figure matplotlib draws)."""
from __future__ import annotations

import pytest

from legcosim.runner.loader import diagram
from legcosim.runner.view import layout, show as view
from legcosim.runner.cli.commands import main

USER = """\
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  u:   {type: step, t0: 0.1, after: 2.0}
  e:   {type: sum, signs: "+-"}
  pid: {type: pid, Kp: 2.0, Ki: 1.0}
  sat: {type: saturation, lower: -1, upper: 1}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
  d:   {type: unit_delay}
  mx:  {type: mux, n: 3}
connections: [u.y -> e.u1, d.y -> e.u2, e.y -> pid.e, pid.u -> sat.u, sat.y -> lag.u,
              lag.y -> d.u, "u.y -> mx.u1", "lag.y -> mx.u2", "e.y -> mx.u3"]
"""


def _check(ld):
    geo = layout.geometry(ld)
    assert layout.problems(geo) == []
    assert geo.font >= 9 and layout.FONT >= 9
    assert set(geo.boxes) == set(ld.system.blocks)
    assert len(geo.wires) == len(ld.system.connections)
    for w, (s, d) in zip(geo.wires, ld.system.connections):
        src, dst = geo.boxes[s.block], geo.boxes[d.block]
        (x0, y0), (x1, y1) = w.points[0], w.points[-1]
        ports = [p.name for p in ld.system.blocks[s.block].out_ports]
        assert (x0, y0) == (src.x + src.w, src.outputs[ports.index(s.port)][1])
        ports = [p.name for p in ld.system.blocks[d.block].in_ports]
        assert (x1, y1) == (dst.x, dst.inputs[ports.index(d.port)][1])
        assert w.points[-2][0] < x1  # it arrives from the left, into the input
    return geo


@pytest.mark.parametrize("name, files", [("case1_muscle", 3), ("case1_conventional", 3),
                                         ("case2_muscle", 4)])
def test_shipped_diagrams(name, files):
    geo = _check(diagram.load(name))
    # one band per file: the legs and the two actuation parts (Case2: and the start in
    # motion, whose motors replace the actuation parts' ones)
    assert len(geo.bands) == files


def test_the_fmu_diagram():  # fmus/build: `make test` builds them first
    _check(diagram.load("case1_muscle_fmu"))


def test_a_user_diagram_with_feedback(tmp_path):
    p = tmp_path / "user.yaml"
    p.write_text(USER)
    ld = diagram.load(str(p))
    geo = _check(ld)
    assert sum(w.feedback for w in geo.wires) == 1  # lag.y -> d.u -> e: one loop


def test_the_figure_draws_the_geometry_at_9_pt(tmp_path):
    ld = diagram.load("case1_muscle")
    geo = layout.geometry(ld)
    fig = view.figure(ld)
    texts = [t for t in fig.axes[0].texts if t.get_text()]
    assert min(t.get_fontsize() for t in texts) >= 9
    # one unit is one point: the figure is as large as the layout (plus margins, title)
    w, h = fig.get_size_inches() * 72
    assert w == pytest.approx(geo.width + 2 * view.MARGIN)
    assert h == pytest.approx(geo.height + 2 * view.MARGIN + view.TITLE_H)
    labels = {t.get_text() for t in texts}
    assert {"m_e4", "dc_motor", "tau_hat", "mus_st", "legs", "muscle_stance"} <= labels
    out = tmp_path / "d.png"
    assert main(["draw", "case1_muscle", "-o", str(out), "--engine", "matplotlib"]) == 0
    from matplotlib.image import imread

    px_h, px_w = imread(str(out)).shape[:2]
    assert abs(px_w - w / 72 * view.DPI) <= 1 and abs(px_h - h / 72 * view.DPI) <= 1
