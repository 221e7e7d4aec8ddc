"""Whole-system tests of the master against analytic solutions (through YAML diagrams)."""
from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from legcosim.runner.loader import diagram

from ._loops import assert_same_result


def load(tmp_path, text, name="d.yaml", **kw):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return diagram.load(str(p), **kw)


def run(tmp_path, text, **kw):
    return load(tmp_path, text, **kw).system.run()


def test_first_order_lag_step_response_is_exponential(tmp_path):
    tau = 0.2
    res = run(tmp_path, f"""
        simulation: {{t_end: 1.0, step: 1.0e-3}}
        blocks:
          u: {{type: step, t0: 0.0, after: 2.0}}
          lag: {{type: state_space, A: [[{-1 / tau}]], B: [[{1 / tau}]], C: [[1.0]]}}
        connections: [u.y -> lag.u]
    """)
    assert res.ok
    t = res.traces["time"].to_numpy()
    y = res.traces["lag.y"].to_numpy()
    np.testing.assert_allclose(y, 2.0 * (1.0 - np.exp(-t / tau)), rtol=0, atol=1e-12)


def test_harmonic_oscillator_matches_closed_form(tmp_path):
    w = 2 * math.pi * 3.0
    res = run(tmp_path, f"""
        simulation: {{t_end: 2.0, step: 1.0e-3}}
        blocks:
          zero: {{type: constant, value: 0.0}}
          osc: {{type: state_space, A: [[0, 1], [{-w * w}, 0]], B: [[0], [1]], C: [[1, 0]],
                 x0: [1.0, 0.0]}}
        connections: [zero.y -> osc.u]
    """)
    t = res.traces["time"].to_numpy()
    np.testing.assert_allclose(res.traces["osc.y"], np.cos(w * t), atol=1e-10)


def test_pid_loop_reaches_reference_with_zero_steady_error(tmp_path):
    res = run(tmp_path, """
        simulation: {t_end: 10.0, step: 1.0e-3}
        blocks:
          r: {type: constant, value: 1.5}
          err: {type: sum, signs: "+-"}
          ctrl: {type: pid, Kp: 4.0, Ki: 8.0}
          plant: {type: state_space, A: [[-1.0]], B: [[2.0]], C: [[1.0]]}
        connections:
          - r.y -> err.u1
          - plant.y -> err.u2
          - err.y -> ctrl.e
          - ctrl.u -> plant.u
    """)
    y = res.traces["plant.y"].to_numpy()
    assert abs(y[-1] - 1.5) < 1e-6
    # the integral state equals the constant effort that holds the plant at 1.5: u = y/2
    assert abs(res.traces["ctrl.u"].to_numpy()[-1] - 0.75) < 1e-6


def test_multirate_block_holds_its_output_between_its_samples(tmp_path):
    res = run(tmp_path, """
        simulation: {t_end: 0.1, step: 1.0e-3}
        blocks:
          clk: {type: clock}
          slow: {type: gain, K: 1.0, sample_time: 5.0e-3}
          d: {type: unit_delay, sample_time: 1.0e-2}
        connections: [clk.t -> slow.u, clk.t -> d.u]
    """)
    k = np.arange(101)
    t = k * 1e-3
    np.testing.assert_array_equal(res.traces["time"].to_numpy(), t)
    # the slow gain samples every 5 ticks and holds
    np.testing.assert_array_equal(res.traces["slow.y"].to_numpy(), (k // 5) * 5 * 1e-3)
    # the delay at 10 ms outputs the previous 10 ms sample
    expect = np.where(k >= 10, (k // 10 - 1) * 10 * 1e-3, 0.0)
    np.testing.assert_allclose(res.traces["d.y"].to_numpy(), expect, atol=1e-15)


def test_time_is_counted_in_integer_ticks(tmp_path):
    res = run(tmp_path, """
        simulation: {t_end: 1.0, step: 1.0e-4}
        blocks: {clk: {type: clock}}
    """)
    t = res.traces["time"].to_numpy()
    assert len(t) == 10001
    np.testing.assert_array_equal(t, np.arange(10001) * 1e-4)  # no accumulated rounding
    assert t[-1] == 1.0


def test_same_diagram_gives_bit_identical_traces(tmp_path):
    text = """
        simulation: {t_end: 1.0, step: 1.0e-3}
        blocks:
          s: {type: sine, amplitude: 1.0, freq: 2.0}
          ctrl: {type: pid, Kp: 2.0, Ki: 1.0, Kd: 0.01, Tf: 0.01, lower: -1, upper: 1}
          plant: {type: transfer_function, num: [1.0], den: [0.1, 1.0, 1.0]}
          err: {type: sum, signs: "+-"}
        connections: [s.y -> err.u1, plant.y -> err.u2, err.y -> ctrl.e, ctrl.u -> plant.u]
    """
    a, b = run(tmp_path, text), run(tmp_path, text)
    assert a.ok and len(a.traces) == 1001
    assert_same_result(a, b)


def loop(closing: str) -> str:
    """The loop src -> a (sum) -> b (gain 0.5) -> c -> a, closed by the block ``c``."""
    return f"""
        simulation: {{t_end: 0.2, step: 1.0e-3}}
        blocks:
          src: {{type: constant, value: 1.0}}
          a: {{type: sum, signs: "++"}}
          b: {{type: gain, K: 0.5}}
          c: {closing}
        connections: [src.y -> a.u1, a.y -> b.u, b.y -> c.u, c.y -> a.u2]
    """


def test_algebraic_loop_names_every_block_on_the_cycle(tmp_path):
    from legcosim.runner.core.errors import DiagramError

    with pytest.raises(DiagramError) as e:
        load(tmp_path, loop("{type: gain, K: 0.5}"))  # c: a function block
    msg = str(e.value)
    assert "algebraic loop" in msg
    for blk in ("a", "b", "c"):
        assert f" {blk} " in msg.replace("->", " ").replace(":", " ") + " "
    assert "src" not in msg


def test_a_stateful_block_breaks_the_loop(tmp_path):
    # the same loop closed by a unit delay: y_k = 0.5 * (1 + y_{k-1}) -> 1
    res = run(tmp_path, loop("{type: unit_delay}"))
    y = res.traces["b.y"].to_numpy()
    np.testing.assert_allclose(y, 1.0 - 0.5 ** (np.arange(len(y)) + 1), atol=1e-15)


def test_nan_stops_the_run_naming_the_first_block(tmp_path):
    res = run(tmp_path, """
        simulation: {t_end: 1.0, step: 1.0e-3}
        blocks:
          one: {type: constant, value: 1.0}
          r: {type: ramp, t0: 0.0, slope: -1.0, offset: 0.5}
          q: {type: product, ops: "*/"}
          g: {type: gain, K: 0.0}
          z: {type: product, ops: "**"}
        connections: [one.y -> q.u1, r.y -> q.u2, q.y -> g.u, g.y -> z.u1, g.y -> z.u2]
    """)
    # r crosses zero at t = 0.5: q = 1/0 (inf or an error) first, then g = 0*inf = nan
    assert res.status == "failed"
    assert res.failed_block == "q"
    assert res.failed_at == pytest.approx(0.5)
    # the traces stop at the failure: every row before t = 0.5 is kept and finite
    t = res.traces["time"].to_numpy()
    assert 0.499 - 1e-12 <= t[-1] <= 0.5 + 1e-12
    assert np.all(np.isfinite(res.traces[res.traces["time"] < 0.5].to_numpy()))


@pytest.mark.parametrize("stop, last_row", [("true", 0.250), ("false", 1.0)])
def test_monitor_fails_the_run_at_the_first_violation(tmp_path, stop, last_row):
    # stop: true (the default) ends the run there; stop: false runs on and still reports
    res = run(tmp_path, f"""
        simulation: {{t_end: 1.0, step: 1.0e-3}}
        blocks:
          r: {{type: ramp, slope: 1.0}}
          zero: {{type: constant, value: 0.0}}
          mon: {{type: bound_monitor, tol: 0.25, what: "ramp above 0.25", stop: {stop}}}
        connections: [r.y -> mon.u, zero.y -> mon.ref]
    """)
    assert res.status == "failed"
    assert res.failed_block == "mon"
    assert res.failed_at == pytest.approx(0.251)
    assert "ramp above 0.25" in res.reason
    assert res.traces["time"].iloc[-1] == pytest.approx(last_row)


def test_vector_ports_slices_and_columns(tmp_path):
    res = run(tmp_path, """
        simulation: {t_end: 0.01, step: 1.0e-3}
        blocks:
          v: {type: constant, value: [1.0, 2.0, 3.0]}
          g: {type: gain, K: 2.0}
          h: {type: gain, K: 10.0}
        connections: ["v.y[1:3] -> g.u", "v.y[0] -> h.u"]
    """)
    df = res.traces
    assert list(df.columns) == ["time", "v.y[0]", "v.y[1]", "v.y[2]", "g.y[0]", "g.y[1]", "h.y"]
    assert df["g.y[0]"].iloc[-1] == 4.0 and df["g.y[1]"].iloc[-1] == 6.0
    assert df["h.y"].iloc[0] == 10.0


def test_log_step_decimates_the_traces(tmp_path):
    res = run(tmp_path, """
        simulation: {t_end: 1.0, step: 1.0e-3, log_step: 1.0e-2}
        blocks: {clk: {type: clock}}
        log: [clk.t]
    """)
    np.testing.assert_array_equal(res.traces["time"], np.arange(0, 1001, 10) * 1e-3)
    np.testing.assert_array_equal(res.traces["clk.t"], res.traces["time"])
