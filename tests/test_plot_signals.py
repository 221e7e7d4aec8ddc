"""``legcosim plot``: expressions over signals, units through pint, the failure marked on
every panel, several runs overlaid; checked on the figure's data, not on a file's bytes."""
from __future__ import annotations

import numpy as np
import pytest

from legcosim.runner.view import plot
from legcosim.runner.store import folder as store
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError

from ._runs import leg_pair


@pytest.fixture
def pair(tmp_path):
    return leg_pair(tmp_path)


def _runs(*folders):
    return [(f.rsplit("/", 1)[-1], *store.read_run(f)) for f in folders]


def test_an_expression_in_mm_with_the_failure_marked(pair, tmp_path, monkeypatch, capsys):
    conv, _ = pair
    figs = []
    monkeypatch.setattr(plot, "figure_out", lambda fig, out: figs.append(fig))
    out = str(tmp_path / "e.png")
    assert main(["plot", conv, "--signals", "hip.x - ref.x", "--unit", "mm", "-o", out]) == 0
    (ax,) = figs[0].axes
    line = ax.get_lines()[0]
    t, y = line.get_data()
    # 0.1 (t - 0.3) m after 0.3 s, in mm: 100 (t - 0.3); the run ends at 0.41 s
    assert np.allclose(y, 100 * np.maximum(t - 0.3, 0), atol=1e-9) and t[-1] == 0.41
    assert y[-1] == pytest.approx(11.0)
    assert ax.get_ylabel() == "hip.x - ref.x [mm]"
    # the failure: a vertical line at 0.41 s on the panel, named in the legend and the title
    marks = [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [0.41, 0.41]]
    assert len(marks) == 1
    legend = [x.get_text() for x in ax.get_legend().get_texts()]
    assert "failed at t = 0.41 s in block 'fail'" in legend
    assert "hip position error: |u - ref| = 0.011 > 0.01" in figs[0]._suptitle.get_text()
    # the real file: a PNG
    monkeypatch.undo()
    assert main(["plot", conv, "--signals", "hip.x - ref.x", "--unit", "mm", "-o", out]) == 0
    assert open(out, "rb").read(4) == b"\x89PNG"


def test_every_panel_is_marked_and_runs_overlay_with_their_names(pair):
    conv, musc = pair
    fig = plot.figure(_runs(conv, musc), ["hip.x - ref.x", "m.i", "hip.q"],
                      unit=["mm", "mA", "-"], xlim=(0.2, 0.6))
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [0.41, 0.41]]
        assert ax.get_xlim() == (0.2, 0.6)
    legend = [x.get_text() for x in fig.axes[0].get_legend().get_texts()]
    assert legend[:2] == ["conv: hip.x - ref.x", "musc: hip.x - ref.x"]
    assert "conv failed at t = 0.41 s in block 'fail'" in legend
    # mA: 2 A + k t, converted; the muscle run's line at t = 0.5 s is 2000 + 0.5 mA
    t, y = fig.axes[1].get_lines()[1].get_data()
    k = int(np.argmin(abs(t - 0.5)))
    assert y[k] == pytest.approx(2000.5) and fig.axes[1].get_ylabel() == "m.i [mA]"
    # a vector port whose elements differ in unit: one line each, both units named
    assert fig.axes[2].get_ylabel() == "hip.q [rad, m]"
    # only the window is drawn (and a sample beyond each edge)
    assert 0.199 <= t[0] < 0.2 and 0.6 < t[-1] <= 0.601


@pytest.mark.parametrize("args, message", [
    (["--signals", "hip.x - hip.q[0]"], "--signals 'hip.x - hip.q[0]': Cannot convert from "
     "'meter' ([length]) to 'radian' ([angle])"),
    (["--signals", "hip.x", "--unit", "deg"], "--unit deg: 'hip.x' is in m ([length]), deg "
     "is [angle]"),
    (["--signals", "hip.x", "--unit", "furlongz"], "--unit furlongz: unknown unit"),
    (["--signals", "hip.x - ref.y"], "unknown signal 'ref.y'; did you mean 'ref.x'?"),
    (["--signals", "hip.x", "ref.x", "--unit", "mm", "m", "m"], "--unit: 3 units for 2 panels"),
    (["--signals", "__import__('os')"], "unsupported syntax"),
    (["--signals", "hip.x", "--xlim", "0.5", "0.2"], "--xlim"),
])
def test_mistakes_are_one_line_and_exit_2(pair, tmp_path, capsys, args, message):
    conv, _ = pair
    capsys.readouterr()
    assert main(["plot", conv, *args, "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_show_without_a_display_says_so(pair, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("MPLBACKEND", "agg")
    conv, _ = pair
    assert main(["plot", conv, "--signals", "hip.x", "--show"]) == 2
    assert "--show: cannot open a window here" in capsys.readouterr().err
    assert main(["plot", conv, "--signals", "hip.x"]) == 2  # neither -o nor --show
    assert "give -o FILE" in capsys.readouterr().err


def test_show_opens_the_figure(pair, monkeypatch):
    shown = []
    conv, _ = pair
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plot, "pyplot", lambda window=False: plt)
    monkeypatch.setattr(plt, "show", lambda: shown.append(plt.gcf()))
    assert main(["plot", conv, "--signals", "hip.x,ref.x", "--show"]) == 0
    assert len(shown) == 1 and shown[0].axes[0].get_ylabel() == "hip.x, ref.x [m]"
    plt.close("all")


def test_entries_split_at_top_level_commas_only():
    assert plot.split_entries("max(hip.x, ref.x),hip.p[0], m.i") == \
        ["max(hip.x, ref.x)", "hip.p[0]", "m.i"]


def test_an_old_run_json_with_alternatives_has_no_unit(tmp_path):
    from ._runs import write

    f = write(tmp_path / "old", [0.0, 1.0], {"m.x": [0.0, 1.0]}, {"m.x": "m|rad"})
    fig = plot.figure(_runs(f), ["m.x"])
    assert fig.axes[0].get_ylabel() == "m.x"  # not "m.x [m|rad]"
    with pytest.raises(DiagramError, match="the unit of 'm.x' is not known"):
        plot.figure(_runs(f), ["m.x"], unit="mm")
