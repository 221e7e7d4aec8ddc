"""The report's figures: each is written, has its legend and axis labels, and is readable in
the ways the report needs (the reference drawn over the traces, failing curves inside the
axes with the failure marked, coinciding curves told apart, no overlapping labels)."""
import numpy as np
import pandas as pd
import pytest

from legcosim.repro import figures as fg


@pytest.fixture(autouse=True)
def _close_figures():
    """Figures kept open by a test (``plt.close`` replaced) are closed after it."""
    import matplotlib.pyplot as plt

    close = plt.close
    yield
    close("all")


@pytest.fixture
def captured(monkeypatch):
    """The figures the functions save (they close them after saving)."""
    figs = []

    def keep(fig, path, layout=None):
        fig.canvas.draw()
        figs.append(fig)
        fg._layout(fig, layout)   # the figure's own layout (fixed, or tight_layout)
        fig.savefig(path, dpi=60, format="png")
        return path
    monkeypatch.setattr(fg, "_save", keep)
    return figs


def _run(F, fail_at=None, t_end=1.0):
    t = np.linspace(0.0, t_end, 1001)
    x = -0.07 + 0.14 * t
    z = 0.392 + 0.0 * t
    drop = 0.0 if fail_at is None else 0.5 * np.clip(t - fail_at + 0.02, 0, None) ** 2 * 100
    tr = pd.DataFrame({"time": t, "ref.x": x, "ref.z": z, "hip.x": x + drop, "hip.z": z - drop,
                       "plant_st.q[0]": 1.6 - 0.35 * t, "plant_st.q[1]": 0.17 + 0 * t})
    for i in range(5):
        tr[f"alloc_st.T[{i}]"] = 0.0 if i >= 3 else np.sin(t + i)
    for i in range(2):
        tr[f"tau_st.y[{i}]"] = np.cos(t + i)
    return dict(F=F, status="ok" if fail_at is None else "failed", failed_at=fail_at,
                traces=tr)


def _png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


def _overlapping_text(fig):
    """Pairs of visible texts of the figure (titles, axis labels, annotations, legends; tick
    labels are matplotlib's to place) whose boxes overlap."""
    from matplotlib.text import Text

    r = fig.canvas.get_renderer()
    ticks = {id(t) for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels()}
    ticks |= {id(t) for ax in fig.axes for a in (ax.xaxis, ax.yaxis)
              for tk in a.get_major_ticks() + a.get_minor_ticks()
              for t in (tk.label1, tk.label2)}
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()
             and id(t) not in ticks]
    boxes = [(t.get_text(), t.get_window_extent(r)) for t in texts]
    return [(a, b) for i, (a, ba) in enumerate(boxes) for b, bb in boxes[i + 1:]
            if ba.overlaps(bb)]


def test_hip_figure_reference_on_top_failing_curves_inside_and_marked(tmp_path, captured):
    runs = [_run(43.0), _run(50.0, fail_at=0.8), _run(60.0, fail_at=0.7)]
    p = fg.hip_xz([("conventional", runs), ("muscle", runs[:1])], str(tmp_path / "h.png"),
                  "hip")
    assert _png(p)
    (fig,) = captured
    ax_x, ax_z = fig.axes[0], fig.axes[2]
    assert ax_x.get_ylabel() == "hip x [m]" and ax_z.get_ylabel() == "hip z [m]"
    assert fig.axes[4].get_xlabel() == "time [s]"
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        traces = [ln for ln in ax.lines if len(ln.get_xdata()) > 2 and ln.get_linestyle() != "--"]
        refs = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        for ln in traces:   # every curve inside the axes (a collapsing one ends at the border)
            y = np.asarray(ln.get_ydata(), float)
            assert np.all((y >= lo - 1e-12) & (y <= hi + 1e-12))
        if refs:            # the reference is drawn over every trace
            assert min(r.get_zorder() for r in refs) > max(ln.get_zorder() for ln in traces)
    labels = [t.get_text() for t in ax_z.get_legend().get_texts()]
    assert labels[0].startswith("reference") and any(lab.startswith("fails") for lab in labels)
    assert "F = 50 N (fails 0.80 s)" in labels
    # the failure is marked on the x curve at the failure time
    crosses = [ln for ln in ax_x.lines if ln.get_marker() == "X"]
    assert sorted(float(ln.get_xdata()[0]) for ln in crosses) == pytest.approx([0.7, 0.8])


def test_joint_torques_tell_t1_and_t3_apart(tmp_path, captured):
    r = _run(0.0)
    lim = dict(tau_conv=5.16, T_muscle=3.44)
    assert _png(fg.joint_torques([("Case1", r, r, lim)], str(tmp_path / "t.png"), "tau"))
    (fig,) = captured
    ax = fig.axes[1]
    by = {ln.get_label(): ln for ln in ax.lines}
    t1 = next(v for k, v in by.items() if k.startswith("T1"))
    t3 = next(v for k, v in by.items() if k.startswith("T3"))
    assert (t1.get_linestyle(), t1.get_linewidth()) != (t3.get_linestyle(), t3.get_linewidth())
    assert "T1 = -T3" in t1.get_label() and "both 0 here" in t3.get_label()
    assert [a.get_ylabel() for a in fig.axes] == ["[N m]", "[N m]"]
    assert ax.get_legend() is not None and fig.axes[0].get_legend() is not None


def test_polytope_figure_has_one_legend_distinct_colours_and_no_overlapping_labels(
        tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    sq = lambda a, b: np.array([[-a, -b], [a, -b], [a, b], [-a, b]], float)  # noqa: E731
    styles = [dict(color=c) for c in ("k", "tab:blue", "tab:red", "tab:orange", "tab:green")]
    names = ["conventional", "two-way", "one-way", "hip pairs", "allocation"]
    postures = [dict(q=(1.6, 0.17), label=f"posture {i}", vertical_max=100.0 + i,
                     vertical_max_all=[100.0, 120.0],
                     polys=[(sq(10 + k, 100 + 10 * k), styles[k], names[k], 100.0 + 10 * k)
                            for k in range(5)]) for i in range(4)]
    assert _png(fg.polytopes(postures, str(tmp_path / "p.png"), "polytopes"))
    (fig,) = figs
    (leg,) = fig.legends
    assert [t.get_text() for t in leg.get_texts()][:5] == names
    force = fig.axes[4]                  # the first force panel, below the four postures
    colours = {ln.get_color() for ln in force.lines if ln.get_label() in names}
    assert len(colours) == 5
    assert force.get_xlabel() == "hip force Fx [N]"
    assert force.get_ylabel().startswith("hip force Fz [N]")
    fig.canvas.draw()
    assert _overlapping_text(fig) == []


def test_stick_figures_keep_a_failing_run_inside_and_marked(tmp_path, captured):
    runs = [_run(68.0), _run(75.0, fail_at=0.6)]
    assert _png(fg.stick_figures(runs, str(tmp_path / "s.png"), "stick"))
    (fig,) = captured
    top = fig.axes[1]
    lo, hi = top.get_ylim()
    for ln in top.lines:
        if len(ln.get_xdata()) > 2:      # the curves (not the onset line or the markers)
            y = np.asarray(ln.get_ydata(), float)
            assert np.all((y >= lo - 1e-12) & (y <= hi + 1e-12))
    assert any(t.get_text() == "fails" for t in top.get_legend().get_texts())
    assert fig.axes[2].get_xlabel() == "x [m]" and fig.axes[2].get_ylabel() == "z [m]"
    assert "failure" in fig.axes[3].get_title()


def test_torque_sets_and_capacity_figures_have_legends_and_labels(tmp_path, captured):
    sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    assert _png(fg.torque_sets([(sq, dict(color="k"), "box"), (2 * sq, dict(color="b"), "big")],
                               str(tmp_path / "ts.png"), "sets"))
    t = np.linspace(0.3, 1.0, 50)
    assert _png(fg.capacity([("case1_conventional", t, 100 - 50 * t, 90 - 50 * t)],
                            {"case1_conventional": 43.0}, str(tmp_path / "c.png"), "cap"))
    sets, cap = captured
    assert [x.get_text() for x in sets.axes[0].get_legend().get_texts()] == ["box", "big"]
    assert "ankle" in sets.axes[0].get_xlabel() and "knee" in sets.axes[0].get_ylabel()
    ax = cap.axes[0]
    assert len(ax.get_legend().get_texts()) == 2 and ax.get_xlabel() == "time [s]"
    assert any(ln.get_ydata()[0] == 43.0 for ln in ax.lines)   # the measured threshold
    cap.canvas.draw()
    assert _overlapping_text(cap) == []


def _postures():
    sq = lambda a, b: np.array([[-a, -b], [a, -b], [a, b], [-a, b]], float)  # noqa: E731
    styles = [dict(color=c) for c in ("k", "tab:blue", "tab:red", "tab:orange", "tab:green")]
    names = ["conventional", "two-way", "one-way", "hip pairs", "allocation"]
    return [dict(q=(1.6, 0.17), label=f"Case1 start: theta3 95, knee {i} deg",
                 vertical_max=100.0 + i, vertical_max_all=[100.0, 420.0],
                 polys=[(sq(10 + k, 100 + 80 * k), styles[k], names[k], 100.0 + 10 * k)
                        for k in range(5)]) for i in range(4)]


def _fixed_layout_figures(tmp_path, monkeypatch, tight=False):
    """The four figures with a fixed layout (``figures.LAYOUT``), drawn as the report draws
    them (two columns, four postures), laid out (with ``tight``: by ``tight_layout``, as
    before the fixed layouts) and then kept open: {name: figure}."""
    import matplotlib.pyplot as plt

    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    if tight:
        monkeypatch.setattr(fg, "_layout", lambda fig, layout=None: fig.tight_layout(
            rect=(0, 0.08, 1, 1) if layout is fg.LAYOUT["polytopes"] else None))
    runs = [_run(43.0), _run(50.0, fail_at=0.8), _run(60.0, fail_at=0.7)]
    lim = dict(tau_conv=5.16, T_muscle=3.44)
    fg.hip_xz([("conventional, Case1", runs), ("muscle (mono-bi), Case1", runs)],
              str(tmp_path / "h.png"), "Fig. 4.6/4.7: hip x and z, Case1, F = 43/50/60 N")
    fg.stick_figures([_run(68.0), _run(75.0, fail_at=0.6)], str(tmp_path / "s.png"),
                     "Fig. 4.8/4.9: muscle model, Case1, F = 68 and 75 N")
    fg.joint_torques([("Case1", runs[0], runs[0], lim), ("Case2", runs[0], runs[0], lim)],
                     str(tmp_path / "t.png"), "Fig. 4.5: stance joint torques")
    fg.polytopes(_postures(), str(tmp_path / "p.png"), "Fig. 2.7/2.8: hip forces")
    return dict(zip(("hip_xz", "stick_figures", "joint_torques", "polytopes"), kept))


def _margins(fig):
    """left, right, bottom, top [in] and wspace, hspace of the figure's subplots."""
    w, h = fig.get_size_inches()
    sp = fig.subplotpars
    return (sp.left * w, (1 - sp.right) * w, sp.bottom * h, (1 - sp.top) * h, sp.wspace,
            sp.hspace)


def test_fixed_layouts_are_what_tight_layout_finds(tmp_path, monkeypatch):
    """Each figure drawn has its fixed margins, and they leave the room ``tight_layout``
    finds for the same figure (to 4 px at the report's 110 dpi; tight_layout's own pad is
    16 px), here with made-up traces: the fixed layout is the tight one, without laying out
    every tick label a second time. (With the report's runs they are tight_layout's.)"""
    keys = ("left", "right", "bottom", "top", "wspace", "hspace")
    for name, fig in _fixed_layout_figures(tmp_path, monkeypatch).items():
        assert _margins(fig) == pytest.approx(tuple(fg.LAYOUT[name][k] for k in keys),
                                              abs=1e-9)
    assert set(fg.LAYOUT) == {"hip_xz", "stick_figures", "joint_torques", "polytopes"}
    px = 4.0 / 110.0   # inches
    for name, fig in _fixed_layout_figures(tmp_path, monkeypatch, tight=True).items():
        fixed = tuple(fg.LAYOUT[name][k] for k in keys)
        tight = _margins(fig)
        # never less room than tight_layout finds (4 px), at most 0.1 in more (the
        # polytopes' last Fx tick label, which may or may not reach beyond its panel)
        assert all(-px <= f - t <= 0.1 for f, t in zip(fixed[:4], tight[:4])), (name, tight)
        assert fixed[4:] == pytest.approx(tight[4:], abs=0.03), (name, tight)


def test_fixed_layouts_keep_every_text_inside_the_figure(tmp_path, monkeypatch):
    """No title, axis label, tick label or legend of a fixed-layout figure is cut off by
    the figure's edge (each axes' drawn extent, the figure's title and legend inside it),
    and the figure has no overlapping labels."""
    for name, fig in _fixed_layout_figures(tmp_path, monkeypatch).items():
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        box = fig.bbox
        for a in fig.axes + fig.texts + fig.legends + [fig._suptitle]:
            e = a.get_tightbbox(r) if hasattr(a, "get_tightbbox") else a.get_window_extent(r)
            assert box.x0 - 0.5 <= e.x0 and e.x1 <= box.x1 + 0.5 and \
                box.y0 - 0.5 <= e.y0 and e.y1 <= box.y1 + 0.5, (name, a)
        assert _overlapping_text(fig) == [], name


def test_titles_are_where_matplotlib_would_place_them(tmp_path, monkeypatch):
    """The titles given their place (``figures.TITLE_Y``) are where matplotlib's own
    placement puts them (no tick labels or offset text at the top of any axes)."""
    def titles(figs):
        out = []
        for fig in figs.values():
            fig.canvas.draw()
            r = fig.canvas.get_renderer()
            out += [(ax.title.get_text(), tuple(ax.title.get_window_extent(r).bounds))
                    for ax in fig.axes if ax.title.get_text()]
        return out
    given = titles(_fixed_layout_figures(tmp_path, monkeypatch))
    monkeypatch.setattr(fg, "TITLE_Y", None)
    placed = titles(_fixed_layout_figures(tmp_path, monkeypatch))
    assert len(given) == 2 + 4 + 4 + 4 and given == placed


def test_a_saved_figure_has_the_pixels_drawn(tmp_path, monkeypatch):
    """The PNG (zlib level ``PNG_COMPRESS_LEVEL``) holds exactly the pixels of the drawing."""
    import matplotlib.pyplot as plt
    from PIL import Image

    drawn = []
    monkeypatch.setattr(plt, "close", lambda fig=None: drawn.append(
        np.asarray(fig.canvas.buffer_rgba()).copy()))
    sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    p = fg.torque_sets([(sq, dict(color="k"), "box")], str(tmp_path / "ts.png"), "sets")
    (rgba,) = drawn
    assert np.array_equal(np.asarray(Image.open(p).convert("RGBA")), rgba)
