"""The compiled step loop (numba) against the interpreted loop: the same kernels' statements,
so the traces must be bit-identical; plus what the user sees (fallback, NaN, state)."""
from __future__ import annotations

import numpy as np
import pytest

from legcosim.blocks.generic import (Clock, Constant, DiscreteStateSpace, Gain, Ramp, Sine,
                                     StateSpace, Sum, TransferFunction)
from legcosim.runner import compiled, engine
from legcosim.runner.engine import System, WiringError

from ._loops import assert_same_result, pd_loop, run_both

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is a dependency")

# Table 4.2 motor (theta, omega, i) under a PD on the angle, as in bench/motor_loop.py
J, b, Kt, Ke, L, R = 1.34e-5, 3.5077e-6, 0.0302, 0.0302, 0.08e-3, 0.316
A = [[0.0, 1.0, 0.0], [0.0, -b / J, Kt / J], [0.0, -Ke / L, -R / L]]


def motor_loop(pid=None, sample_time=None):
    return pd_loop(StateSpace(A=A, B=[[0.0], [0.0], [1.0 / L]], C=[[1.0, 0.0, 0.0]]),
                   pid=pid, sample_time=sample_time)


@pytest.mark.parametrize("pid", [
    dict(Kp=10.0, Kd=0.02, Tf=2e-4),
    dict(Kp=10.0, Ki=50.0, Kd=0.02, Tf=2e-4, lower=-5.0, upper=5.0),                   # clamp
    dict(Kp=10.0, Ki=50.0, Kd=0.02, lower=-5.0, upper=5.0, antiwindup="backcalc"),
    dict(Kp=10.0, Ki=50.0, lower=-5.0, upper=5.0, antiwindup="none"),
])
def test_motor_loop_compiled_equals_interpreted_bit_for_bit(pid):
    a, c, sc = run_both(lambda: motor_loop(pid), 0.1)
    assert a.ok
    # the loop settles on the reference (a physical check that both paths ran the loop)
    assert abs(c.traces["motor.y"].iloc[-1] - 1.0) < 0.05
    # the PID's integral is written back to the block after a compiled run
    if pid.get("Ki"):
        assert sc.blocks["pd"].integral != 0.0


def test_multirate_sources_and_linear_blocks_compiled_equal_interpreted():
    def build():
        s = System(step=1e-3)
        s.add("clk", Clock())
        s.add("sin", Sine(amplitude=2.0, freq=3.0, phase=0.1, offset=0.5))
        s.add("ramp", Ramp(t0=0.2, slope=-1.5, offset=0.3))
        s.add("c", Constant(value=0.25))
        s.add("sum", Sum(signs="+-+-"))
        s.add("g", Gain(K=1.5), sample_time=5e-3)
        s.add("lag", StateSpace(A=[[-3.0]], B=[[3.0]], C=[[1.0]], D=[[0.1]]))
        s.add("osc", DiscreteStateSpace(Ad=[[0.9, 0.1], [-0.1, 0.9]], Bd=[[0.0], [1.0]],
                                        Cd=[[1.0, 0.0]]), sample_time=2e-3)
        s.add("tf", TransferFunction(num=[1.0], den=[1.0, 2.0, 5.0]))
        s.connect("clk.t", "sum.u1")
        s.connect("sin.y", "sum.u2")
        s.connect("ramp.y", "sum.u3")
        s.connect("c.y", "sum.u4")
        s.connect("sum.y", "g.u")
        s.connect("g.y", "lag.u")
        s.connect("lag.y", "osc.u")
        s.connect("osc.y", "tf.u")
        return s
    a, c, _ = run_both(build, 1.0)
    assert a.ok
    # the first-order lag y = x + 0.1 u: a finite, non-trivial response
    assert np.ptp(c.traces["tf.y"]) > 0.0


def test_a_non_finite_output_fails_the_compiled_run_like_the_interpreted_one():
    def build():
        s = System(step=1e-3)
        s.add("r", Ramp(t0=0.0, slope=1.0, offset=0.0))
        s.add("big", Gain(K=1e308))
        s.add("over", Gain(K=4.0))
        s.connect("r.y", "big.u")
        s.connect("big.y", "over.u")
        return s
    a, c, _ = run_both(build, 1.0, log=["r.y"])
    assert c.status == "failed" and c.failed_block == "over" and c.failed_port == "y"


def test_a_block_without_kernel_runs_interpreted_or_is_refused_when_compiled_is_asked():
    from legcosim.blocks.base import Block, Port

    class Twice(Block):  # a user's block: plain outputs, no kernel
        type_name = "twice"
        in_ports = (Port("u", 2),)
        out_ports = (Port("y", 2),)

        def outputs(self, t, u):
            return (2.0 * u,)

    def build():
        s = System(step=1e-3)
        s.add("v", Constant(value=[1.0, 2.0]))
        s.add("g", Twice())
        s.connect("v.y", "g.u")
        return s
    r = build().run(t_end=0.01)
    assert r.ok and r.info["engine"] == "python"
    assert list(r.traces["g.y[1]"].unique()) == [4.0]
    with pytest.raises(WiringError, match="block 'g' \\(twice\\) has no kernel"):
        build().run(t_end=0.01, engine="compiled")


def test_the_compiled_loop_is_cached_on_disk_and_reused_for_other_parameter_values(
        tmp_path, monkeypatch):
    monkeypatch.setenv("LEGCOSIM_CACHE_DIR", str(tmp_path))
    heard = []
    first = motor_loop().run(t_end=0.01, engine="compiled", notify=heard.append)
    assert first.info["compiled_now"] and len(heard) == 1 and "compiling" in heard[0]
    files = list((tmp_path / "loops").glob("loop_*.py"))
    assert len(files) == 1
    # another gain: the same loop (values are read at run time), no compilation
    heard.clear()
    again = motor_loop(dict(Kp=20.0, Kd=0.01)).run(t_end=0.01, engine="compiled",
                                                    notify=heard.append)
    assert not again.info["compiled_now"] and heard == []
    assert list((tmp_path / "loops").glob("loop_*.py")) == files
    # auto uses a cached loop for a run that is long enough (here: any)
    monkeypatch.setattr(engine, "AUTO_CACHED_WORK", 1)
    auto = motor_loop().run(t_end=0.01)
    assert auto.info["engine"] == "compiled"
    assert_same_result(first, auto)


def test_auto_compiles_a_run_long_enough_to_pay_once_says_so_and_python_never_does(
        tmp_path, monkeypatch):
    monkeypatch.setenv("LEGCOSIM_CACHE_DIR", str(tmp_path))
    # the rule in blocks x ticks: here a 10 ms run of the 5-block loop (101 ticks at 0.1 ms)
    monkeypatch.setattr(engine, "AUTO_CACHED_WORK", 5 * 101)
    monkeypatch.setattr(engine, "AUTO_COMPILE_WORK", 5 * 101)
    heard = []
    short = motor_loop().run(t_end=0.005, notify=heard.append)  # too short: interpreted
    assert short.info["engine"] == "python" and heard == []
    assert not list(tmp_path.glob("loops/loop_*.py"))
    py = motor_loop().run(t_end=0.01, engine="python", notify=heard.append)
    assert py.info["engine"] == "python" and heard == []  # the escape hatch never compiles
    first = motor_loop().run(t_end=0.01, notify=heard.append)  # long enough: compiles
    assert first.info["engine"] == "compiled" and first.info["compiled_now"]
    assert len(heard) == 1 and "compiling the step loop" in heard[0] and \
        heard[0].endswith("engine python skips it")
    assert len(list(tmp_path.glob("loops/loop_*.py"))) == 1
    heard.clear()
    again = motor_loop(dict(Kp=20.0, Kd=0.01)).run(t_end=0.02, notify=heard.append)
    assert again.info["engine"] == "compiled" and not again.info["compiled_now"]
    assert heard == []  # the cached loop serves other values and lengths
    assert_same_result(py, first)
    monkeypatch.setattr(engine, "AUTO_COMPILE_WORK", 10**12)  # cached loops are still used
    assert motor_loop().run(t_end=0.01).info["engine"] == "compiled"
