"""``compare`` refuses runs that are not comparable, keeps full precision and says where the
largest difference is; ``plot`` looks signals up per run, labels units, writes the format its
file name asks for."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from legcosim.runner.view import compare, plot
from legcosim.runner.store import folder as store
from legcosim.runner.cli.commands import main

from ._texts import LAG_MONITOR

LAG = LAG_MONITOR % {"tol": 2.0}
CLOCK = """\
simulation: {t_end: 0.1, step: 1.0e-3}
blocks:
  c: {type: clock}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: %s}
connections: [c.t -> g.u]
"""


@pytest.fixture
def runs(tmp_path):
    p = tmp_path / "lag.yaml"
    p.write_text(LAG)

    def make(name, *args):
        out = str(tmp_path / name)
        assert main(["run", str(p), "--out", out, "-q", *args]) in (0, 1)
        return out
    return make


def test_different_lengths_compare_over_the_common_time(runs, capsys):
    a, b = runs("a"), runs("b", "--t-end", "0.5")
    capsys.readouterr()
    # the same diagram on the span both cover: identical traces, and the summary says so
    assert main(["compare", a, b, "--atol", "0", "--rtol", "0"]) == 0
    out = capsys.readouterr().out
    assert ("note: B ends earlier (501 samples to 0.5 s; A 1001 to 1 s): compared over the "
            "time both cover, 0..0.5 s") in out
    assert main(["compare", a, b, "--interpolate", "--atol", "0", "--rtol", "0"]) == 0


def test_different_log_steps_fail_and_interpolation_is_linear(runs, tmp_path, capsys):
    p = tmp_path / "lag2.yaml"
    p.write_text(LAG.replace("step: 1.0e-3}", "step: 1.0e-3, log_step: 2.0e-3}"))
    a, b = runs("a"), str(tmp_path / "b")
    assert main(["run", str(p), "--out", b, "-q"]) == 0
    da, ma = store.read_run(a)
    db, mb = store.read_run(b)
    cmp = compare.compare(da, db, ma, mb, signals=["lag.y"])
    assert not cmp.passed and "time grids differ" in cmp.problems[0]
    # linear interpolation of y = 1 - exp(-5 t) between samples 2 ms apart errs by at most
    # h^2/8 max|y''| = (2e-3)^2 / 8 * 25 = 1.25e-5 (the odd samples), and by 0 on the even ones
    cmp = compare.compare(da, db, ma, mb, signals=["lag.y"], interpolate=True, rtol=0,
                          atol=1.25e-5)
    assert cmp.passed, cmp.table
    row = cmp.table.iloc[0]
    assert 1e-6 < row["max_abs"] <= 1.25e-5
    assert row["t_max"] == pytest.approx(1e-3)  # where y'' = -25 exp(-5 t) is largest
    assert not compare.compare(da, db, ma, mb, signals=["lag.y"], interpolate=True, rtol=0,
                               atol=1e-6).passed


def test_failed_run_fails_the_comparison_and_is_named(runs, capsys):
    a, f = runs("a"), runs("f", "--set", "mon.tol=0.5")
    capsys.readouterr()
    assert main(["compare", a, f]) == 1
    out = capsys.readouterr().out
    assert f"B = {f}: failed at t = 0.139 s in block 'mon'" in out
    assert main(["compare", a, f, "--all"]) == 1
    out = capsys.readouterr().out
    assert "FAIL: run B did not finish: status 'failed' at t = 0.139 s in block 'mon'" in out
    assert main(["compare", f, f]) == 1
    # both ran to the same failure: their traces may be compared on request
    assert main(["compare", f, f, "--allow-failed", "--rtol", "0", "--atol", "0"]) == 0


def test_width_mismatch_fails(tmp_path, capsys):
    outs = []
    for w, val in (("2", "[1.0, 2.0]"), ("3", "[1.0, 2.0, 3.0]")):
        p = tmp_path / f"w{w}.yaml"
        p.write_text(CLOCK % val)
        outs.append(str(tmp_path / f"r{w}"))
        assert main(["run", str(p), "--out", outs[-1], "-q"]) == 0
    capsys.readouterr()
    assert main(["compare", *outs, "--all"]) == 1
    out = capsys.readouterr().out
    assert "v.y   False         -    -         -     -         -       - width 2 in A, 3 in B" in out
    assert "v.y[" not in out and "2 passed, 1 failed" in out  # c.t and g.y pass


def test_full_precision(runs, capsys):
    a, c = runs("a"), runs("c", "--set", "u.after=1.0000000000001")
    capsys.readouterr()
    assert main(["compare", a, c, "--json", "--rtol", "0", "--atol", "0"]) == 1
    rows = {r["signal"]: r for r in json.loads(capsys.readouterr().out)["signals"]}
    assert rows["u.y"]["max_abs"] == 1.0000000000001 - 1.0  # not rounded to 0 by to_json
    assert rows["zero.y"] == {"signal": "zero.y", "passed": True, "max_abs": 0.0,
                              "max_rel": 0.0, "t_max": None, "rms": 0.0, "t_first": None,
                              "note": ""}


def test_failures_first_and_time_of_the_largest_difference(runs, capsys):
    a = runs("a", "--set", "u.t0=0.25")
    c = runs("c", "--set", "u.t0=0.25", "--set", "u.after=1.5")
    capsys.readouterr()
    assert main(["compare", a, c, "--json"]) == 1
    rows = json.loads(capsys.readouterr().out)["signals"]
    # u.y differs by 0.5 from t0 = 0.25 s on, lag.y by 0.5 (1 - exp(-5 (t - t0))) < 0.5
    assert [(r["signal"], r["passed"]) for r in rows] == \
        [("u.y", False), ("lag.y", False), ("zero.y", True)]
    assert rows[0]["max_abs"] == 0.5 and rows[0]["t_max"] == 0.25
    assert rows[1]["t_max"] == 1.0 and rows[1]["max_abs"] < 0.5
    assert main(["compare", a, c, "--all", "--only-failed"]) == 1
    table = capsys.readouterr().out.split("passed,")[0]
    assert "u.y" in table and "lag.y" in table and "zero.y" not in table


def test_difference_plot(runs, tmp_path, capsys, monkeypatch):
    a, c = runs("a"), runs("c", "--set", "u.after=1.001")
    png = str(tmp_path / "new" / "d.png")
    assert main(["compare", a, c, "--plot", png]) == 1
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    figs = []
    monkeypatch.setattr(plot, "figure_out", lambda fig, out: figs.append(fig))
    clk = tmp_path / "clock.yaml"
    clk.write_text(CLOCK % "1.0")
    d, e = str(tmp_path / "d"), str(tmp_path / "e")
    assert main(["run", str(clk), "--out", d, "-q"]) == 0
    assert main(["run", str(clk), "--out", e, "-q", "--set", "g.K=2.5"]) == 0
    assert main(["compare", d, e, "--plot", png]) == 1
    fig = figs[0]
    assert fig._suptitle.get_text().startswith(f"A = {d}, B = {e}: |A - B| against")
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[0] == "|A - B| g.y" and "|A - B| c.t [s]" in labels  # clock time in s


def test_plot_formats_folders_units_and_per_run_lookup(tmp_path, capsys):
    p = tmp_path / "c.yaml"
    p.write_text(CLOCK % "1.0")
    a = str(tmp_path / "a")
    assert main(["run", str(p), "--out", a, "-q"]) == 0
    q = tmp_path / "c2.yaml"
    q.write_text((CLOCK % "1.0").replace("g: {type: gain", "h: {type: gain").replace(
        "-> g.u", "-> h.u"))
    b = str(tmp_path / "b")
    assert main(["run", str(q), "--out", b, "-q"]) == 0
    for ext, magic in ((".pdf", b"%PDF"), (".svg", b"<?xml"), (".png", b"\x89PNG")):
        out = str(tmp_path / "sub" / "dir" / ("fig" + ext))  # folders are created
        assert main(["plot", a, b, "--signals", "c.t", "g.y,h.y", "-o", out]) == 0
        with open(out, "rb") as f:
            assert f.read(len(magic)) == magic
    # g.y only in A and h.y only in B: each looked up in its own run
    runs = [(n, *store.read_run(r)) for n, r in (("a", a), ("b", b))]
    fig = plot.figure(runs, ["c.t", "g.y,h.y"])
    ax0, ax1 = fig.axes
    assert ax0.get_ylabel() == "c.t [s]"
    assert [ln.get_label() for ln in ax1.lines] == ["a: g.y", "b: h.y"]
    styles = [ln.get_linestyle() for ln in ax0.lines]
    colours = [ln.get_color() for ln in ax0.lines]
    assert styles[0] != styles[1] and colours[0] == colours[1]  # a run: a style
    capsys.readouterr()
    assert main(["plot", a, "--signals", "c.t", "-o", str(tmp_path / "x.jpeg")]) == 2
    assert capsys.readouterr().err.strip().endswith(
        "x.jpeg: cannot tell the format from the name: use one of .png, .pdf, .svg")
    assert main(["plot", a, b, "--signals", "g.yy", "-o", str(tmp_path / "x.png")]) == 2
    assert "unknown signal 'g.yy'; did you mean 'g.y'?" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("")
    assert main(["plot", a, "--signals", "c.t", "-o", str(f / "x.png")]) == 2
    assert "is not a folder" in capsys.readouterr().err
