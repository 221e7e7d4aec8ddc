"""The report's figures: each is written, has its legend and axis labels, and is readable in
the ways the report needs (the reference drawn over the traces, failing curves inside the
axes with the failure marked, coinciding curves told apart, no overlapping labels)."""
import numpy as np
import pandas as pd
import pytest

from legcosim.repro import figures as fg


@pytest.fixture
def captured(monkeypatch):
    """The figures the functions save (they close them after saving)."""
    figs = []

    def keep(fig, path):
        fig.canvas.draw()
        figs.append(fig)
        fig.tight_layout()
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
