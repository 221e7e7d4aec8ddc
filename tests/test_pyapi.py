"""The Python API (``legcosim.run``, ``load``, ``read``, ``compare``, ``sweep``,
``__version__``) and the generated diagram reference."""
from __future__ import annotations

import doctest
import os
from importlib.metadata import version

import numpy as np
import pytest

import legcosim
from legcosim.runner.api import python as pyapi
from legcosim.runner.loader import reference

from ._runs import leg_pair
from ._texts import LAG_MONITOR

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_version_is_the_package_metadata():
    assert legcosim.__version__ == version("legcosim") != "unknown"
    assert set(legcosim.__all__) <= set(dir(legcosim))
    with pytest.raises(AttributeError):
        legcosim.nothing_here  # noqa: B018


def test_set_values_become_set_items():
    assert pyapi.set_items({"force.F": 50, "m.L": "0.08 mH", "fail.stop": False,
                            "a.K": [1.5, 2], "b.x": np.float64(0.25), "c.n": np.int64(3)}) == \
        ["force.F=50", "m.L=0.08 mH", "fail.stop=false", "a.K=[1.5, 2]", "b.x=0.25", "c.n=3"]


def test_load_takes_set():
    ld = legcosim.load("case1_muscle", set={"force.F": 60, "m_e4.L": "0.1 mH"})
    assert ld.params["force"]["F"] == 60.0 and ld.params["m_e4"]["L"] == pytest.approx(1e-4)
    with pytest.raises(legcosim.DiagramError,
                       match="--set forse.F=60: no block or parameter group 'forse'"):
        legcosim.load("case1_muscle", set={"forse.F": 60})


def test_run_gives_traces_indexed_by_time(tmp_path):
    p = tmp_path / "lag.yaml"
    p.write_text(LAG_MONITOR % {"tol": 0.5})
    r = legcosim.run(str(p), t_end=0.5, out=str(tmp_path / "run"))
    assert r.status == "failed" and r.failed_block == "mon" and r.failed_at == \
        pytest.approx(0.139)
    tr = r.traces
    assert tr.index.name == "time" and tr.index[0] == 0.0 and tr.index.is_monotonic_increasing
    assert "time" not in tr.columns and tr.attrs["units"]["u.y"] == ""
    # y = 1 - exp(-5 t) of the lag, up to the failure
    t = tr.index.to_numpy()
    assert np.allclose(tr["lag.y"].to_numpy(), 1 - np.exp(-5 * t), atol=2e-3)
    back = legcosim.read(str(tmp_path / "run"))
    assert back.status == "failed" and back.traces.equals(tr)
    assert legcosim.compare(r, back, rtol=0, atol=0).passed is False  # failed runs
    assert legcosim.compare(r, back, rtol=0, atol=0, allow_failed=True).passed


def test_the_muscle_leg_from_python():
    r = legcosim.run("case1_muscle", set={"force.F": 50})
    assert r.ok and r.failed_at is None and r.traces.index.name == "time"
    assert r.traces.index[-1] == pytest.approx(1.0)
    assert r.traces.attrs["units"]["hip.x"] == "m" and r.units["m_e4.x"] == "m"
    assert "|" not in repr(r.meta["units"])


def test_compare_and_figure_of_stored_runs(tmp_path):
    conv, musc = leg_pair(tmp_path)
    c, m = legcosim.read(conv), legcosim.read(musc)
    cmp = legcosim.compare(c, m, rtol=0, atol=1e-4)
    lines = cmp.summary()
    assert lines[0].startswith("A = conv: failed at t = 0.41 s") and len(lines) <= 15
    assert cmp.first["signal"] == "m.i" and cmp.first["t"] == pytest.approx(0.002)
    assert legcosim.compare(conv, musc).names == (conv, musc)
    fig = c.figure("hip.x - ref.x", unit="mm")
    assert fig.axes[0].get_ylabel() == "hip.x - ref.x [mm]"
    assert repr(c) == "<Run conv: failed at t = 0.41 s, 411 samples, 5 signals>"


def test_sweep_from_arguments(tmp_path):
    p = tmp_path / "lag.yaml"
    p.write_text(LAG_MONITOR % {"tol": 2.0})
    rows = legcosim.sweep(str(p), grid={"u.after": [1.0, 3.0]}, workers=1,
                          set={"mon.stop": True})
    assert list(rows["u.after"]) == [1.0, 3.0] and list(rows["status"]) == ["ok", "failed"]


def test_the_package_docstring_runs():
    res = doctest.testmod(legcosim, optionflags=doctest.ELLIPSIS)
    assert res.attempted >= 3 and res.failed == 0


def test_the_reference_page_is_current():
    with open(os.path.join(ROOT, "REFERENCE.md"), encoding="utf-8") as f:
        assert f.read() == reference.text(), \
            "REFERENCE.md is stale: regenerate it with `legcosim reference -o REFERENCE.md`"
    text = reference.text()
    for key in ("include", "python", "params", "simulation", "blocks", "connections", "log",
                "t_end", "step", "log_step", "sample_times", "from", "sample_time"):
        assert f"| `{key}` |" in text, key
    assert "| `stop` | `True` | - | end the run at the first violation |" in text
    assert "| `fail` | [`bound_monitor`](#bound_monitor) |" in text
