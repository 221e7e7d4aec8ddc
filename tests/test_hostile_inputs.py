"""Inputs that used to hang, exhaust memory or end in a traceback: each gives one line and
exit status 2 within seconds (FIFOs, devices, stdin, oversized YAML, deep nesting, huge
integers, numeric limits, sweep grids, Dask scheduler addresses, transfer-function orders).
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from legcosim.runner.core import expr
from legcosim.runner.cli.commands import main

from ._cli import EXE, one_line
from ._texts import LAG_BLOCKS as LAG

SIM = "simulation: {t_end: 1.0, step: 1.0e-3}\n"


def quick(argv, capsys, limit=10.0):
    t0 = time.monotonic()
    rc = main(argv)
    assert time.monotonic() - t0 < limit
    return rc, one_line(capsys)


def test_fifo_is_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "d.yaml"
    os.mkfifo(fifo)  # nobody ever writes to it: opening it for reading would block
    for cmd in ("validate", "run"):
        rc, msg = quick([cmd, str(fifo)], capsys)
        assert rc == 2 and msg.startswith(f"{fifo}: ") and "not a regular file" in msg, msg


def test_an_include_of_a_fifo_is_refused(tmp_path, capsys):
    os.mkfifo(tmp_path / "part.yaml")
    d = tmp_path / "d.yaml"
    d.write_text("include: [part.yaml]\n" + SIM + LAG)
    rc, msg = quick(["validate", str(d)], capsys)
    assert rc == 2 and "not a regular file" in msg, msg


@pytest.mark.parametrize("dev", ["/dev/zero", "/dev/stdin"])
def test_devices_and_stdin_are_refused(dev, capsys):
    if not os.path.exists(dev):
        pytest.skip(f"{dev} is not on this system")
    r = subprocess.run([EXE, "validate", dev], stdin=subprocess.PIPE, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "not a regular file" in r.stderr


def test_large_yaml_is_refused_by_size_at_once(tmp_path, capsys):
    d = tmp_path / "big.yaml"
    d.write_text(SIM + LAG + "params:\n" + "".join(f"  p{i}: {i}\n" for i in range(400_000)))
    assert d.stat().st_size > 4_900_000
    rc, msg = quick(["validate", str(d)], capsys, limit=5)
    assert rc == 2 and "file too large" in msg


def test_a_5000_deep_list_is_refused(tmp_path, capsys):
    d = tmp_path / "deep.yaml"
    d.write_text(SIM + LAG + "params:\n  x: " + "[" * 5000 + "]" * 5000 + "\n")
    rc, msg = quick(["validate", str(d)], capsys)
    assert rc == 2 and "nests too deeply" in msg


@pytest.mark.parametrize("text,fragment", [
    ("-" * 1990 + "1", "nests too deeply"),
    ("+".join(["1"] * 995), "nests too deeply"),
    ("999999999999**64", "integer too large"),
    ("1e308 * 10", "not finite"),
])
def test_expression_bounds(text, fragment):
    with pytest.raises(expr.ExprError, match=fragment):
        expr.evaluate(text, lambda name: 0.0)


def test_expression_bounds_keep_ordinary_arithmetic():
    assert expr.evaluate("2**64", lambda n: 0) == 2 ** 64
    assert expr.evaluate("+".join(["1"] * 90), lambda n: 0) == 90
    assert expr.evaluate("-(-(-2.5))", lambda n: 0) == -2.5


@pytest.mark.parametrize("sim,line,fragment", [
    ('{t_end: "= 999999999999**64", step: 1.0e-3}', 1, "integer too large"),
    ("{t_end: 1.0, step: 1.0e-320}", 1, "ticks; at most 1e+12"),
    ("{t_end: 1.0, step: 1.0e-3, log_step: 1.5e-3}", 1,
     "simulation.log_step 0.0015 s is not an integer multiple of the step 0.001 s"),
])
def test_numeric_limits_name_their_line_in_validate_and_run(tmp_path, capsys, sim, line,
                                                            fragment):
    d = tmp_path / "d.yaml"
    d.write_text(f"simulation: {sim}\n" + LAG)
    for cmd in ("validate", "run"):
        rc, msg = quick([cmd, str(d)], capsys)
        assert rc == 2 and msg.startswith(f"{d}:{line}: ") and fragment in msg, msg


def test_huge_sample_time_is_refused_at_its_line(tmp_path, capsys):
    d = tmp_path / "d.yaml"
    d.write_text(SIM + LAG.replace("C: [[1.0]]}", "C: [[1.0]],\n        sample_time: 1.0e308}"))
    for cmd in ("validate", "run"):
        rc, msg = quick([cmd, str(d)], capsys)
        assert rc == 2 and msg.startswith(f"{d}:5: ") and "sample_time 1e+308 s" in msg, msg


def test_sweep_grid_is_capped_before_expansion(tmp_path, capsys):
    (tmp_path / "lag.yaml").write_text(SIM + LAG)
    s = tmp_path / "s.yaml"
    s.write_text("diagrams: [lag.yaml]\ngrid:\n" +
                 "".join(f"  u.after{i}: [{', '.join(str(k) for k in range(10))}]\n"
                         for i in range(8)))  # 10^8 points
    rc, msg = quick(["sweep", str(s)], capsys)
    assert rc == 2 and msg.startswith(f"{s}:2: the grid has 100,000,000 points") and \
        "at most 100,000 runs" in msg


def test_bad_scheduler_address_is_one_line(tmp_path, capsys):
    (tmp_path / "lag.yaml").write_text(SIM + LAG)
    s = tmp_path / "s.yaml"
    s.write_text("diagrams: [lag.yaml]\n")
    rc, msg = quick(["sweep", str(s), "--scheduler", "tcp://127.0.0.1:1"], capsys, limit=30)
    assert rc == 2 and msg.startswith("<command line>: --scheduler tcp://127.0.0.1:1: cannot "
                                      "connect")


def test_scheduler_without_dask_is_one_line(tmp_path, capsys, monkeypatch):
    (tmp_path / "lag.yaml").write_text(SIM + LAG)
    s = tmp_path / "s.yaml"
    s.write_text("diagrams: [lag.yaml]\n")
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if dask were missing
    rc, msg = quick(["sweep", str(s), "--scheduler", "tcp://127.0.0.1:8786"], capsys)
    assert rc == 2 and msg == ("<command line>: --scheduler needs dask's distributed package "
                               "(pip install 'legcosim[dask]')")


def test_threshold_stops_at_float_spacing(tmp_path):
    import math

    from legcosim.runner.study import bracket

    from ._texts import LAG_MONITOR

    d = tmp_path / "lag.yaml"
    d.write_text(LAG_MONITOR % {"tol": 1.0})
    t0 = time.monotonic()
    r = bracket.threshold(str(d), "u.after", 0.5, 3.0, tol=1e-300, workers=2)
    assert time.monotonic() - t0 < 240
    # the bracket cannot shrink below one float spacing: it ends as two adjacent floats
    assert math.nextafter(r.threshold, math.inf) == r.lowest_failure
    assert r.threshold <= 1.0 / (1.0 - math.exp(-5.0)) <= r.lowest_failure * (1 + 1e-12)


def test_transfer_function_order_is_capped(tmp_path, capsys):
    d = tmp_path / "d.yaml"
    den = ", ".join(["1.0"] * 6001)
    d.write_text(SIM + "blocks:\n  u: {type: step, t0: 0.0, after: 1.0}\n"
                 f"  g: {{type: transfer_function, num: [1.0], den: [{den}]}}\n"
                 "connections: [u.y -> g.u]\n")
    rc, msg = quick(["validate", str(d)], capsys)
    assert rc == 2 and msg.startswith(f"{d}:4: ") and "denominator degree 6000: at most 100" \
        in msg, msg


@pytest.mark.parametrize("width", [1, 2])
def test_unlogged_unstable_block_fails_at_the_overflow(tmp_path, capsys, width):
    """x' = 50 x + 1 from x = 0 (exact zero-order hold), not logged: x(t) = (e^(50 t) - 1) / 50
    passes the largest float at t* = (ln(max) + ln 50) / 50 = 14.27 s; the run fails there in
    one line naming the port, with no numpy warning on stderr."""
    import math

    import numpy as np

    A = "[[50.0]]" if width == 1 else "[[50.0, 0.0], [0.0, 50.0]]"
    B = "[[1.0]]" if width == 1 else "[[1.0], [1.0]]"
    C = "[[1.0]]" if width == 1 else "[[1.0, 0.0], [0.0, 1.0]]"
    d = tmp_path / "unstable.yaml"
    d.write_text("simulation: {t_end: 100.0, step: 1.0e-3}\nblocks:\n  u: {type: step}\n"
                 f"  bad: {{type: state_space, A: {A}, B: {B}, C: {C}}}\n"
                 "connections: [u.y -> bad.u]\nlog: [u.y]\n")
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc = main(["run", str(d), "--out", str(tmp_path / "o"), "-q"])
    assert [w for w in caught if issubclass(w.category, RuntimeWarning)] == []
    err = one_line(capsys)
    assert rc == 1
    port = "bad.y" if width == 1 else "bad.y[0]"
    assert f"in block 'bad': non-finite value in '{port}'" in err
    t_star = (math.log(np.finfo(float).max) + math.log(50.0)) / 50.0
    t_fail = float(err.split("run failed at t = ")[1].split(" s")[0])
    assert abs(t_fail - t_star) <= 2e-3
