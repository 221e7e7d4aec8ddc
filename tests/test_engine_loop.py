"""The step loop as a user debugging a diagram sees it (a block's exception with its own source
line in the traceback), the iterative scheduler and the per-tick check that every block
output is finite (logged or not)."""
from __future__ import annotations

import inspect
import math
import traceback

import numpy as np
import pytest

from legcosim.blocks.base import Block, Port
from legcosim.blocks.generic import Constant, Gain, Mux, Product, Ramp, Step, Sum
from legcosim.runner.engine.master import System


class Breaks(Block):
    """y = u until t >= 0.25, then raises (stands for a user's buggy block)."""

    type_name = "breaks"
    kind = "function"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)

    def outputs(self, t, u):
        if t >= 0.25:
            raise ValueError(f"cannot handle t = {t}")  # BREAKS-HERE
        return (u,)


def _raise_line() -> int:
    src, first = inspect.getsourcelines(Breaks.outputs)
    return first + next(i for i, s in enumerate(src) if "BREAKS-HERE" in s)


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_raising_block_shows_its_own_line_in_the_traceback(engine):
    s = System(step=0.01)
    s.label = "buggy.yaml"
    s.add("src", Constant(value=2.0))
    s.add("my_block", Breaks())
    s.connect("src.y", "my_block.u")
    res = s.run(t_end=1.0, engine=engine)
    assert res.status == "failed" and res.failed_block == "my_block"
    assert res.failed_at == pytest.approx(0.25)
    assert isinstance(res.exception, ValueError)
    frames = traceback.extract_tb(res.exception.__traceback__)
    # the innermost frame is the block's own source line
    assert frames[-1].filename == __file__ and frames[-1].lineno == _raise_line()
    # the formatted traceback kept on the result shows it
    assert "BREAKS-HERE" in res.traceback
    # the traces are kept up to the failure (rows for t < 0.25)
    assert res.traces["time"].iloc[-1] == pytest.approx(0.24)


def test_schedule_of_a_reversed_1200_gain_chain_without_recursion():
    n = 1200
    s = System(step=0.1)
    # listed last block first: every block depends on one declared after it
    for i in reversed(range(n)):
        s.add(f"g{i}", Gain(K=1.0 + 1.0 / (i + 1)))
    s.add("src", Constant(value=1.0))
    s.connect("src.y", "g0.u")
    for i in range(1, n):
        s.connect(f"g{i - 1}.y", f"g{i}.u")
    comp = s.compile()
    order = comp["order"]
    assert order.index("src") < order.index("g0")
    assert all(order.index(f"g{i - 1}") < order.index(f"g{i}") for i in range(1, n))
    res = s.run(t_end=0.2, log=[f"g{n - 1}.y"])
    # prod_{i=1..n} (1 + 1/i) = n + 1 (telescoping), to rounding
    assert res.ok
    np.testing.assert_allclose(res.traces[f"g{n - 1}.y"], n + 1.0, rtol=1e-12)


def test_an_unlogged_output_that_turns_infinite_fails_the_run_naming_block_port_and_time():
    h = 1e-3
    s = System(step=h)
    s.add("r", Ramp(t0=0.0, slope=1.0, offset=0.0))
    s.add("big", Gain(K=1e308))
    s.add("over", Gain(K=4.0))  # 4e308 t overflows once t > 0.449...; not logged
    s.add("ok", Sum(signs="++"))
    s.connect("r.y", "big.u")
    s.connect("big.y", "over.u")
    s.connect("r.y", "ok.u1")
    s.connect("r.y", "ok.u2")
    res = s.run(t_end=1.0, log=["ok.y"])
    k_bad = next(k for k in range(1001) if not math.isfinite(4.0 * (1e308 * (1.0 * (k * h)))))
    assert res.status == "failed" and res.failed_block == "over" and res.failed_port == "y"
    assert res.failed_at == pytest.approx(k_bad * h, abs=1e-15)
    assert "over.y" in res.reason
    # traces up to and including the tick of the failure, all finite (ok.y is logged)
    t = res.traces["time"].to_numpy()
    assert t[-1] == pytest.approx(k_bad * h) and np.all(np.isfinite(res.traces["ok.y"]))


@pytest.mark.parametrize("logged", [False, True])
def test_a_non_finite_element_of_a_vector_output_is_named(logged):
    h = 0.25
    s = System(step=h)
    s.add("v", Constant(value=[1.0, 0.0, 3.0]))
    s.add("r", Step(t0=2.5, before=1.0, after=0.0))
    s.add("rrr", Mux(n=3))
    s.add("g", Product(ops="*/"))  # v / [r, r, r]: 1/0 = inf and 0/0 = nan from t = 2.5 on
    for i in (1, 2, 3):
        s.connect("r.y", f"rrr.u{i}")
    s.connect("v.y", "g.u1")
    s.connect("rrr.y", "g.u2")
    res = s.run(t_end=10.0, log=["r.y", "g.y"] if logged else ["r.y"])
    assert res.status == "failed" and res.failed_block == "g"
    assert res.failed_port == "y[0]"  # the first element that is not finite
    k_bad = 10  # 10 * 0.25 = 2.5 exactly
    assert res.failed_at == k_bad * h  # logged or not: found at its exact tick
    assert res.traces["time"].iloc[-1] == res.failed_at


@pytest.mark.parametrize("logged", [False, True])
@pytest.mark.parametrize("log_step", [None, 0.75])
@pytest.mark.parametrize("width", [1, 3])
def test_a_non_finite_output_that_lasts_one_tick_is_caught(logged, log_step, width):
    """r = 1 except r(2.5) = 10 (two steps summed), so 1e308 * r overflows to inf at that
    one tick only (between logged rows when log_step is 3 steps): the run fails there."""
    h = 0.25
    s = System(step=h, log_step=log_step)
    s.add("v", Constant(value=[1e308, 0.0, 3.0][:width] if width > 1 else 1e308))
    s.add("r1", Step(t0=2.5, before=1.0, after=10.0))
    s.add("r2", Step(t0=2.75, before=0.0, after=-9.0))
    s.add("r", Sum(signs="++"))
    s.connect("r1.y", "r.u1")
    s.connect("r2.y", "r.u2")
    if width > 1:
        s.add("rr", Mux(n=width))
        for i in range(1, width + 1):
            s.connect("r.y", f"rr.u{i}")
    s.add("g", Product(ops="**"))
    s.connect("v.y", "g.u1")
    s.connect("rr.y" if width > 1 else "r.y", "g.u2")
    res = s.run(t_end=10.0, log=["r.y", "g.y"] if logged else ["r.y"])
    assert res.status == "failed" and res.failed_block == "g", res.reason
    assert res.failed_port == ("y[0]" if width > 1 else "y")
    assert res.failed_at == 2.5


DIV0 = """
simulation: {t_end: 1.0, step: 1.0e-3}
python: [breaking.py]
blocks:
  one: {type: constant, value: 1.0}
  r: {type: ramp, t0: 0.0, slope: -1.0, offset: 0.5}
  q: {type: product, ops: "*/"}
  slow: {type: gain, K: 2.0, sample_time: 0.01}
  brk: {type: breaking}
connections: [one.y -> q.u1, r.y -> q.u2, q.y -> slow.u, r.y -> brk.u]
"""

BREAKING = """
from legcosim.blocks import Block, Kernel, KernelBlock, Port


def breaking_outputs(p, s, u, y, t):
    if u[0] < 0.1505:
        raise ValueError("input below 0.1505")  # BREAKING-LINE
    y[0] = u[0]


class Breaking(KernelBlock, Block):
    type_name = "breaking"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    KERNEL = Kernel(breaking_outputs)
"""


def test_cli_debug_prints_the_failing_blocks_traceback_and_validate_the_schedule(tmp_path,
                                                                                 capsys):
    from legcosim.runner.cli import commands as cli

    p = tmp_path / "div0.yaml"
    p.write_text(DIV0)
    (tmp_path / "breaking.py").write_text(BREAKING)
    # the ramp 0.5 - t: the kernel raises from t = 0.35 s on (0.5 - t < 0.1505), before the
    # division by zero at t = 0.5 s
    for engine in ("python", "compiled"):
        assert cli.main(["run", str(p), "-q", "--engine", engine]) == 1
        err = capsys.readouterr().err
        assert "block 'brk'" in err and "input below 0.1505" in err and "t = 0.35 s" in err
        assert "Traceback" not in err  # one line without --debug
    assert cli.main(["run", str(p), "-q", "--debug", "--engine", "python"]) == 1
    err = capsys.readouterr().err
    # the kernel function's own line, interpreted
    assert "Traceback" in err and "BREAKING-LINE" in err and "breaking.py" in err
    # without the breaking block: the division by zero is inf, a non-finite output
    p.write_text(DIV0.replace(", r.y -> brk.u", "").replace("  brk: {type: breaking}\n", ""))
    assert cli.main(["run", str(p), "-q"]) == 1
    err = capsys.readouterr().err
    assert "t = 0.5 s" in err and "non-finite value in 'q.y'" in err
    assert cli.main(["validate", str(p), "--schedule"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [ln.split() for ln in out if ln.strip()[:1].isdigit()]
    assert [r[1] for r in rows] == ["one", "r", "q", "slow"]
    slow = next(ln for ln in out if " slow " in ln)
    assert "every 10 steps (0.01 s)" in slow and "kernel" in slow
    # every block has a kernel: the schedule says so
    assert out[-1] == "compiled loop: every block has a kernel"
