"""Tests of blocks.generic: analytic solutions, exact discretisations and the error messages.

The blocks are driven directly, in small loops that call ``outputs`` then ``update`` at each
sample instant as the fixed-step master does.
"""
import math

import numpy as np
import pytest

from legcosim.blocks import registry
from legcosim.blocks.base import BlockError
from legcosim.blocks.generic import (
    PID, ZOH, Clock, Constant, Demux, DiscreteStateSpace, Gain, Index, Integrator, Logger, Mux,
    Product, Ramp, Saturation, Sine, StateSpace, Step, Sum, TransferFunction, UnitDelay,
)


def ready(block, in_widths=None):
    """Resolve widths and set up, as the master does. ``in_widths``: the drivers' widths
    (default: what the block resolves by itself, 1 for an inherited width it leaves open); a
    block's widths are fixed from one setup to the next, as in a diagram."""
    if in_widths is None:
        in_widths = [None] * len(block.in_ports)
        ins, _outs = block.widths(in_widths)
        in_widths = [1 if w is None else w for w in ins]
    ins, outs = block.widths(in_widths)
    assert None not in ins and None not in outs
    block.in_widths, block.out_widths = list(ins), list(outs)
    block.setup()
    return block


def simulate_siso(block, u_of_t, n_steps):
    """Drive a one-input one-output block; returns times and outputs at the sample instants."""
    ts, ys = [], []
    dt = block.dt
    for k in range(n_steps):
        t = k * dt
        u = u_of_t(t)
        ts.append(t)
        ys.append(block.outputs(t, u)[0])
        block.update(t, u)
    return np.array(ts), np.array(ys)


# -- registry and kinds ----------------------------------------------------------------------------

def test_registry_has_every_generic_type():
    reg = registry()
    for name in ("constant", "step", "ramp", "sine", "gain", "sum", "product", "saturation", "mux",
                 "demux", "index", "pid", "integrator", "state_space", "discrete_state_space",
                 "transfer_function", "zoh", "unit_delay", "logger", "clock"):
        assert name in reg, name
    assert reg["pid"].kind == "function"
    assert reg["integrator"].kind == reg["unit_delay"].kind == reg["zoh"].kind == "stateful"
    assert reg["logger"].kind == "sink" and "scope" not in reg  # no alias types
    assert reg["clock"].kind == reg["sine"].kind == "source"


# -- linear systems: exact ZOH discretisation ------------------------------------------------------

@pytest.mark.parametrize("T,dt", [(0.05, 1e-3), (0.2, 1e-4), (1e-3, 1e-2)])
def test_first_order_lag_is_exact_at_the_samples(T, dt):
    ss = ready(StateSpace(dt=dt, A=[[-1 / T]], B=[[1 / T]], C=[[1.0]]))
    assert ss.kind == "stateful"
    t, y = simulate_siso(ss, lambda t: 1.0, 3000)
    assert isinstance(y[5].item(), float)
    np.testing.assert_allclose(y, 1.0 - np.exp(-t / T), rtol=0, atol=1e-12)
    tf = ready(TransferFunction(dt=dt, num=[1.0], den=[T, 1.0]))
    assert tf.kind == "stateful"
    _, y2 = simulate_siso(tf, lambda t: 1.0, 3000)
    np.testing.assert_allclose(y2, 1.0 - np.exp(-t / T), rtol=0, atol=1e-12)


def test_first_order_lag_with_piecewise_constant_input_matches_the_recursion():
    # exact solution over one sample: y+ = u + (y - u) exp(-dt/T), any held input sequence
    T, dt = 0.03, 1e-3
    ss = ready(StateSpace(dt=dt, A=-1 / T, B=1 / T, C=1.0, x0=[0.4]))
    rng = np.random.default_rng(1)
    u = rng.uniform(-2, 2, 500)
    y_ref = 0.4
    for k in range(500):
        assert abs(ss.outputs(k * dt, u[k])[0] - y_ref) < 1e-12
        ss.update(k * dt, float(u[k]))
        y_ref = u[k] + (y_ref - u[k]) * math.exp(-dt / T)


@pytest.mark.parametrize("C", [[1.0, 0.0], [[1.0, 0.0], [0.0, 1.0]]])
def test_harmonic_oscillator_equals_cos(C):
    w, dt, n = 7.0, 1e-3, 5000
    ss = ready(StateSpace(dt=dt, A=[[0, 1], [-w * w, 0]], B=[0, 1], C=C, x0=[1, 0]))
    t = np.arange(n) * dt
    ys = []
    for k in range(n):
        ys.append(ss.outputs(t[k], 0.0)[0])
        ss.update(t[k], 0.0)
    ys = np.array(ys)
    if ys.ndim == 1:
        np.testing.assert_allclose(ys, np.cos(w * t), rtol=0, atol=1e-10)
    else:  # full state: position and velocity
        np.testing.assert_allclose(ys[:, 0], np.cos(w * t), rtol=0, atol=1e-10)
        np.testing.assert_allclose(ys[:, 1], -w * np.sin(w * t), rtol=0, atol=1e-9)


def test_second_order_transfer_function_equals_state_space_and_the_closed_form():
    w, z, dt, n = 10.0, 0.3, 1e-3, 2000
    tf = ready(TransferFunction(dt=dt, num=[w * w], den=[1.0, 2 * z * w, w * w]))
    ss = ready(StateSpace(dt=dt, A=[[0, 1], [-w * w, -2 * z * w]], B=[[0], [w * w]], C=[[1, 0]]))
    assert tf.kind == ss.kind == "stateful"
    t, y_tf = simulate_siso(tf, lambda t: 1.0, n)
    _, y_ss = simulate_siso(ss, lambda t: 1.0, n)
    np.testing.assert_allclose(y_tf, y_ss, rtol=0, atol=1e-12)
    wd = w * math.sqrt(1 - z * z)
    exact = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    np.testing.assert_allclose(y_tf, exact, rtol=0, atol=1e-10)


def test_third_order_numpy_path_matches_cascade_of_lags():
    # (1/(s+1))^3 as a tf (numpy path, n = 3) against three chained exact lags (n = 1 paths)
    dt, n = 1e-3, 3000
    tf = ready(TransferFunction(dt=dt, num=[1.0], den=[1.0, 3.0, 3.0, 1.0]))
    lags = [ready(StateSpace(dt=dt, A=-1.0, B=1.0, C=1.0)) for _ in range(3)]
    t = np.arange(n) * dt
    y_tf, y_c = [], []
    for k in range(n):
        y_tf.append(tf.outputs(t[k], 1.0)[0])
        sig = [1.0]
        for lag in lags:
            sig.append(lag.outputs(t[k], sig[-1])[0])
        y_c.append(sig[-1])
        tf.update(t[k], 1.0)
        for lag, uin in zip(lags, sig[:-1]):
            lag.update(t[k], uin)
    # the cascade of held lags is not the ZOH of the whole chain, but both converge; compare
    # the tf with the closed-form step response of 1/(s+1)^3 instead (exact at the samples)
    exact = 1 - np.exp(-t) * (1 + t + t * t / 2)
    np.testing.assert_allclose(y_tf, exact, rtol=0, atol=1e-12)
    # and the chain lags the exact response by O(dt) only
    assert np.max(np.abs(np.array(y_c) - exact)) < 3 * dt


def test_biproper_transfer_function_has_feedthrough():
    # G = (s + 2)/(s + 1) = 1 + 1/(s + 1): step response 2 - exp(-t), feedthrough at t = 0
    dt = 1e-3
    tf = ready(TransferFunction(dt=dt, num=[1.0, 2.0], den=[1.0, 1.0]))
    assert tf.kind == "function"
    t, y = simulate_siso(tf, lambda t: 1.0, 1000)
    np.testing.assert_allclose(y, 2 - np.exp(-t), rtol=0, atol=1e-12)
    g = ready(TransferFunction(dt=dt, num=[3.0], den=[2.0]))
    assert g.kind == "function" and g.outputs(0.0, 2.0) == (3.0,)


def test_state_space_with_feedthrough_and_vector_input():
    dt = 1e-3
    ss = ready(StateSpace(dt=dt, A=[[-2.0]], B=[[1.0, 3.0]], C=[[1.0], [2.0]],
                          D=[[0.5, 0.0], [0.0, -1.0]], x0=[1.0]))
    assert ss.kind == "function"
    u = np.array([2.0, 1.0])
    y0 = ss.outputs(0.0, u)[0]
    np.testing.assert_allclose(y0, [1.0 + 1.0, 2.0 - 1.0], atol=1e-15)
    ss.update(0.0, u)
    # x(dt) for dx = -2x + 5 from x = 1: 2.5 + (1 - 2.5) e^{-2 dt}
    x1 = 2.5 - 1.5 * math.exp(-2 * dt)
    np.testing.assert_allclose(ss.outputs(dt, u)[0], [x1 + 1.0, 2 * x1 - 1.0], atol=1e-13)
    np.testing.assert_allclose(ss.x, [x1], atol=1e-13)
    ss.reset()
    np.testing.assert_allclose(ss.outputs(0.0, u)[0], y0, atol=0)


def test_discrete_state_space_recursion_and_equivalence_to_state_space():
    ds = ready(DiscreteStateSpace(dt=0.1, Ad=[[0.5]], Bd=[[1.0]], Cd=[[1.0]], x0=[0.0]))
    assert ds.kind == "stateful"
    _, y = simulate_siso(ds, lambda t: 1.0, 30)
    np.testing.assert_allclose(y, 2.0 * (1.0 - 0.5 ** np.arange(30)), atol=1e-14)
    # Ad, Bd = the exact ZOH of an oscillator reproduces the continuous block
    w, dt = 3.0, 0.01
    from scipy.linalg import expm
    E = expm(np.array([[0, 1, 0], [-w * w, 0, 1], [0, 0, 0]]) * dt)
    ds2 = ready(DiscreteStateSpace(dt=dt, Ad=E[:2, :2], Bd=E[:2, 2], Cd=[1, 0], Dd=0.0,
                                   x0=[0.2, 0.0]))
    ss = ready(StateSpace(dt=dt, A=[[0, 1], [-w * w, 0]], B=[0, 1], C=[1, 0], x0=[0.2, 0.0]))
    _, a = simulate_siso(ds2, lambda t: math.sin(t), 500)
    _, b = simulate_siso(ss, lambda t: math.sin(t), 500)
    np.testing.assert_allclose(a, b, atol=1e-13)


# -- PID ---------------------------------------------------------------------------------------------

def run_loop(pid, plant, r_of_t, n, d=0.0):
    """Unity feedback: e = r - y, plant input u + d. Returns arrays t, e, u, I."""
    dt = pid.dt
    out = np.empty((n, 4))
    for k in range(n):
        t = k * dt
        y = plant.outputs(t, 0.0)[0]  # stateful plant: input not needed for the output
        e = r_of_t(t) - y
        u = pid.outputs(t, e)[0]
        out[k] = (t, e, u, pid.integral)
        plant.update(t, u + d)
        pid.update(t, e)
    return out.T


def lag_plant(K, T, dt):
    return ready(StateSpace(dt=dt, A=-1 / T, B=K / T, C=1.0))


def test_pid_integral_action_removes_the_steady_state_error():
    K, T, dt, d = 2.0, 0.1, 1e-3, 0.5
    pid = ready(PID(dt=dt, Kp=1.5, Ki=20.0, Kd=0.02, Tf=0.005))
    _, e, u, _ = run_loop(pid, lag_plant(K, T, dt), lambda t: 1.0, 5000, d=d)
    assert abs(e[-1]) < 1e-9
    # the controller supplies r/K - d in steady state
    assert abs(u[-1] - (1.0 / K - d)) < 1e-8
    # without integral action the error is the static (r - K d) / (1 + K Kp)
    p = ready(PID(dt=dt, Kp=1.5))
    _, e_p, _, _ = run_loop(p, lag_plant(K, T, dt), lambda t: 1.0, 5000, d=d)
    assert abs(e_p[-1] - (1.0 - K * d) / (1 + K * 1.5)) < 1e-9


def test_pid_discrete_terms():
    dt = 1e-3
    # P and I: constant error -> u_k = Kp e + Ki dt k e (exact integral of the held error)
    pid = ready(PID(dt=dt, Kp=2.0, Ki=5.0))
    _, u = simulate_siso(pid, lambda t: 0.3, 200)
    np.testing.assert_allclose(u, 2.0 * 0.3 + 5.0 * dt * np.arange(200) * 0.3, atol=1e-13)
    # D with filter: response to an error step of size 1 at k = 10
    Kd, Tf = 0.04, 0.01
    pid = ready(PID(dt=dt, Kp=0.0, Kd=Kd, Tf=Tf))
    _, u = simulate_siso(pid, lambda t: 1.0 if t >= 10 * dt - 1e-12 else 0.0, 3000)
    assert np.all(u[:10] == 0.0)
    assert abs(u[10] - Kd / (Tf + dt)) < 1e-12
    np.testing.assert_allclose(u[10:20], Kd / (Tf + dt) * (Tf / (Tf + dt)) ** np.arange(10),
                               rtol=1e-12)
    # the derivative's impulse has area Kd * (jump), as in continuous time
    assert abs(u.sum() * dt - Kd) < 1e-12
    # Tf = 0: plain difference quotient
    pid = ready(PID(dt=dt, Kp=0.0, Kd=Kd))
    _, u = simulate_siso(pid, lambda t: t * t, 50)
    t = np.arange(50) * dt
    np.testing.assert_allclose(u[1:], Kd * (t[1:] ** 2 - t[:-1] ** 2) / dt, rtol=1e-12)
    assert u[0] == 0.0  # no derivative kick on the first sample


@pytest.mark.parametrize("aw", ["clamp", "backcalc"])
def test_pid_anti_windup(aw):
    K, T, dt = 1.0, 0.1, 1e-3
    Kp, Ki, lo, hi = 2.0, 10.0, -1.0, 1.0

    def r(t):
        return 3.0 if t < 4.0 else 0.5  # unreachable (y <= 1) for 4 s, then reachable

    runs = {}
    for mode in (aw, "none"):
        pid = ready(PID(dt=dt, Kp=Kp, Ki=Ki, lower=lo, upper=hi, antiwindup=mode))
        runs[mode] = run_loop(pid, lag_plant(K, T, dt), r, 12000)
    t, e, u, I = runs[aw]
    assert np.all(u <= hi) and np.all(u >= lo)
    k2 = int(round(4.0 / dt))
    # the integral stays bounded while saturated ...
    if aw == "clamp":
        assert abs(I[k2 - 1]) <= hi
    else:  # back-calculation equilibrium: Ki e + (u - v)/Tt = 0 with Tt = Kp/Ki gives I = u
        assert abs(I[k2 - 1] - hi) < 1e-6
    # ... so the output leaves the limit at once when the reference becomes reachable
    leave = np.argmax(u[k2:] < hi)
    assert u[k2 + leave] < hi and leave <= 2
    # whereas the plain integrator winds up and stays saturated for a long time
    t_n, e_n, u_n, I_n = runs["none"]
    assert I_n[k2 - 1] > 70.0
    assert np.all(u_n[k2:k2 + 1000] == hi)
    # both end at zero error
    assert abs(e[-1]) < 1e-9


def test_pid_follows_parameters_changed_between_setups():
    """A block's parameter and state arrays are packed once per setup: an anti-windup mode
    changed before the next setup is the one that runs (the clamped integral stays at the
    limit, the plain one winds up), equal to a fresh block's run bit for bit."""
    K, T, dt, n = 1.0, 0.1, 1e-3, 2000
    pid = ready(PID(dt=dt, Kp=2.0, Ki=10.0, lower=-1.0, upper=1.0, antiwindup="clamp"))
    clamped = run_loop(pid, lag_plant(K, T, dt), lambda t: 3.0, n)
    pid.antiwindup = "none"
    pid.setup()
    plain = run_loop(pid, lag_plant(K, T, dt), lambda t: 3.0, n)
    fresh = run_loop(ready(PID(dt=dt, Kp=2.0, Ki=10.0, lower=-1.0, upper=1.0,
                               antiwindup="none")), lag_plant(K, T, dt), lambda t: 3.0, n)
    assert abs(clamped[3, -1]) <= 1.0
    # the unclamped integral of an error that stays >= 2 (y <= 1) grows by >= Ki dt 2 a step
    assert plain[3, -1] >= 10.0 * dt * 2.0 * n
    np.testing.assert_array_equal(plain, fresh)


def test_pid_parameter_errors():
    with pytest.raises(BlockError, match="lower = 1.0 must be smaller than upper = -1.0"):
        PID(lower=1.0, upper=-1.0)
    with pytest.raises(BlockError, match="'Tf' must be >= 0"):
        PID(Tf=-0.1)
    with pytest.raises(BlockError, match="antiwindup"):
        PID(antiwindup="reset")
    p = PID(dt=1e-3, Kp=1, Ki=1, upper=1.0, antiwindup="backcalc", Tt=1e-4)
    with pytest.raises(BlockError, match="Tt = 0.0001 s is shorter than dt"):
        p.setup()


# -- integrator, delay, hold -----------------------------------------------------------------------

def test_integrator_of_constant_and_of_ramp_is_exact():
    dt, n = 1e-3, 1000
    it = ready(Integrator(dt=dt, x0=0.5))
    assert it.kind == "stateful"
    t, x = simulate_siso(it, lambda t: 2.0, n)
    np.testing.assert_allclose(x, 0.5 + 2.0 * t, rtol=1e-13, atol=0)
    # a ramp source (held between samples): x_k = sum_{j<k} dt * slope * t_j
    ramp = ready(Ramp(slope=3.0))
    it = ready(Integrator(dt=dt))
    xs = []
    for k in range(n):
        tk = k * dt
        xs.append(it.outputs(tk, 0.0)[0])
        it.update(tk, ramp.outputs(tk)[0])
    k = np.arange(n)
    np.testing.assert_allclose(xs, 3.0 * dt * dt * k * (k - 1) / 2, rtol=1e-12, atol=1e-15)
    # = the continuous integral of the ramp minus the ZOH half-step term slope * dt * t / 2
    np.testing.assert_allclose(xs, 3.0 * t ** 2 / 2 - 3.0 * dt * t / 2, rtol=0, atol=1e-13)
    # vector integrator
    iv = ready(Integrator(dt=0.5, x0=[1.0, -1.0]))
    iv.update(0.0, np.array([2.0, 4.0]))
    np.testing.assert_allclose(iv.outputs(0.5, np.zeros(2))[0], [2.0, 1.0])
    iv.reset()
    np.testing.assert_allclose(iv.outputs(0.0, np.zeros(2))[0], [1.0, -1.0])


def multirate(block, u_of_i, n_base, every):
    """Base-step loop: the block is called only every ``every`` base steps, its output held."""
    ys, y = [], None
    for i in range(n_base):
        if i % every == 0:
            y = block.outputs(i, u_of_i(i))[0]
            block.update(i, u_of_i(i))
        ys.append(y)
    return ys


def test_unit_delay_and_zoh_at_three_base_steps():
    h, m, n = 1e-3, 3, 30

    def u(i):
        return float(10 + i)  # distinct value at every base step

    # unit_delay (and zoh without period) with its own dt = 3 base steps: y_k = u_{k-1}
    for blk in (UnitDelay(dt=m * h, x0=-1.0), ZOH(dt=m * h, x0=-1.0)):
        ready(blk)
        ys = multirate(blk, u, n, m)
        expect = [-1.0 if i < m else u(m * (i // m - 1)) for i in range(n)]
        assert ys == expect, blk.type_name
    # zoh at the base step holding for period = 3 base steps
    z = ready(ZOH(dt=h, x0=-1.0, period=m * h))
    ys = multirate(z, u, n, 1)
    expect = [-1.0] + [u(m * ((i - 1) // m)) for i in range(1, n)]
    assert ys == expect
    # the held value changes only every 3 samples, one sample after it was taken
    changes = [i for i in range(1, n) if ys[i] != ys[i - 1]]
    assert changes == list(range(1, n, m))
    # reset restores x0 and the phase of the hold
    z.reset()
    assert multirate(z, u, n, 1) == expect
    # unit delay of a vector copies it
    d = ready(UnitDelay(x0=[0.0, 0.0]))
    v = np.array([1.0, 2.0])
    d.update(0.0, v)
    v[0] = 99.0
    np.testing.assert_array_equal(d.outputs(1e-3, v)[0], [1.0, 2.0])


def test_memory_block_errors():
    with pytest.raises(BlockError, match="not an integer multiple"):
        ready(ZOH(dt=1e-3, period=2.5e-3))
    with pytest.raises(BlockError, match="input has width 3 but x0 has 2 element"):
        UnitDelay(x0=[0, 0]).widths([3])
    with pytest.raises(BlockError, match="'x0' must be a number or a flat list"):
        Integrator(x0=[[1, 2], [3, 4]])
    # stateful blocks give their output width even when the driver's width is unknown
    assert UnitDelay(x0=[0, 0, 0]).widths([None])[1] == [3]


# -- routing ---------------------------------------------------------------------------------------

def test_mux_demux_round_trip():
    mux = ready(Mux(widths=[1, 2, 1]))
    assert [p.width for p in mux.in_ports] == [1, 2, 1]
    assert mux.widths([1, 2, 1]) == ([1, 2, 1], [4])
    y = mux.outputs(0.0, 1.5, np.array([2.5, 3.5]), 4.5)[0]
    np.testing.assert_array_equal(y, [1.5, 2.5, 3.5, 4.5])
    dem = ready(Demux(widths=[1, 2, 1]), [4])
    a, b, c = dem.outputs(0.0, y)
    assert type(a) is float and type(c) is float and (a, c) == (1.5, 4.5)
    np.testing.assert_array_equal(b, [2.5, 3.5])
    # the output slice is a copy: changing it does not change the mux output
    b[0] = 0.0
    assert y[1] == 2.5
    # scalar-only mux / demux, inherited widths
    m2 = Mux(n=3)
    assert m2.widths([1, 1, 1]) == ([1, 1, 1], [3])
    ready(m2, [1, 1, 1])
    yy = m2.outputs(0.0, 1.0, 2.0, 3.0)[0]
    d2 = ready(Demux(widths=[1, 1, 1]), [3])
    assert d2.outputs(0.0, yy) == (1.0, 2.0, 3.0)
    with pytest.raises(BlockError, match=r"input has width 3 but the output widths \[2, 2\]"):
        Demux(widths=[2, 2]).widths([3])
    with pytest.raises(BlockError, match="input 'u2' has width 2 but its driver gives 1"):
        Mux(widths=[1, 2]).widths([1, 1])
    with pytest.raises(BlockError, match="'widths' entries must be >= 1"):
        Mux(widths=[1, 0])


def test_index_and_slice():
    u = np.array([1.0, 2.0, 3.0, 4.0])
    i1 = ready(Index(select=2), [4])
    assert i1.widths([4]) == ([4], [1])
    y = i1.outputs(0.0, u)[0]
    assert type(y) is float and y == 3.0
    assert ready(Index(select=-1), [4]).outputs(0.0, u) == (4.0,)
    s = ready(Index(select=[1, 3]), [4])
    assert s.widths([4]) == ([4], [2])
    np.testing.assert_array_equal(s.outputs(0.0, u)[0], [2.0, 3.0])
    assert ready(Index(select=[3, 4]), [4]).outputs(0.0, u) == (4.0,)
    with pytest.raises(BlockError, match="index 4 is outside an input of width 4"):
        Index(select=4).widths([4])
    with pytest.raises(BlockError, match=r"slice \[2, 6\] is empty or outside"):
        Index(select=[2, 6]).widths([4])
    with pytest.raises(BlockError, match="'select' must be an integer or a list"):
        Index(select="x")


def test_sum_signs_and_width_errors():
    s = ready(Sum(signs="+-"))
    assert [p.name for p in s.in_ports] == ["u1", "u2"]
    assert s.outputs(0.0, 5.0, 2.0) == (3.0,)
    s3 = ready(Sum(signs=["-", "+", "-"]))
    assert [p.name for p in s3.in_ports] == ["u1", "u2", "u3"]
    assert s3.outputs(0.0, 1.0, 10.0, 100.0) == (-91.0,)
    s4 = ready(Sum(signs=[1, -1, 1, 1]), [2, 2, 2, 2])
    np.testing.assert_array_equal(
        s4.outputs(0.0, np.ones(2), np.array([2.0, 0.0]), np.ones(2), np.ones(2))[0], [1.0, 3.0])
    assert ready(Sum(signs="-")).outputs(0.0, 2.0) == (-2.0,)
    assert s.widths([2, None]) == ([2, 2], [2])
    with pytest.raises(BlockError, match="input 'u2' has width 1 but 'u1' has width 2.*not "
                                         "broadcast") as ei:
        s.widths([2, 1])
    assert str(ei.value).startswith("input 'u2'")  # the loader names the block, not the block
    with pytest.raises(BlockError, match="'signs' entries must be '\\+' or '-'"):
        Sum(signs="+*")
    with pytest.raises(BlockError, match="'signs' must be a string"):
        Sum(signs=3)


def test_product():
    p = ready(Product(ops="*/"))
    assert p.outputs(0.0, 6.0, 4.0) == (1.5,)
    p3 = ready(Product(ops="/**"))
    assert p3.outputs(0.0, 4.0, 2.0, 3.0) == (1.5,)
    np.testing.assert_array_equal(
        ready(Product(), [2, 2]).outputs(0.0, np.array([1.0, 2.0]), np.array([3.0, 4.0]))[0],
        [3.0, 8.0])
    # division by zero is IEEE (inf, nan for 0/0) ...
    with np.errstate(divide="ignore", invalid="ignore"):
        assert p.outputs(0.0, 1.0, 0.0) == (math.inf,)
        assert math.isnan(p.outputs(0.0, 0.0, 0.0)[0])
    # ... which fails a run at that sample, naming the product's output
    from legcosim.runner.engine.master import System

    for engine in ("python", "compiled"):
        sy = System(step=0.1)
        sy.add("one", Constant(value=1.0))
        sy.add("den", Step(t0=0.3, before=2.0, after=0.0))
        sy.add("q", Product(ops="*/"))
        sy.connect("one.y", "q.u1")
        sy.connect("den.y", "q.u2")
        res = sy.run(t_end=1.0, engine=engine)
        assert (res.status, res.failed_block, res.failed_port) == ("failed", "q", "y"), engine
        assert res.failed_at == pytest.approx(0.3) and "non-finite value in 'q.y'" in res.reason
    with pytest.raises(BlockError, match="'ops' must be a string of"):
        Product(ops="*+")
    with pytest.raises(BlockError, match="product needs equal widths"):
        p.widths([2, 3])


def test_saturation_bounds():
    s = ready(Saturation(lower=-1.0, upper=2.0))
    for x in np.linspace(-5, 5, 41):
        y = s.outputs(0.0, float(x))[0]
        assert y == min(max(x, -1.0), 2.0)
        assert type(y) is float
    sv = ready(Saturation(lower=-1.0, upper=2.0), [3])
    np.testing.assert_array_equal(sv.outputs(0.0, np.array([-3.0, 0.5, 9.0]))[0], [-1.0, 0.5, 2.0])
    assert ready(Saturation(lower=0.0)).outputs(0.0, 1e9) == (1e9,)
    with pytest.raises(BlockError, match="lower = 3.0 is greater than upper = 2.0"):
        Saturation(lower=3.0, upper=2.0)


def test_gain_forms_and_widths():
    g = ready(Gain(K=2.5))
    assert g.outputs(0.0, 2.0) == (5.0,)
    assert g.widths([3]) == ([3], [3])
    ge = ready(Gain(K=[1.0, -2.0]))
    np.testing.assert_array_equal(ge.outputs(0.0, np.array([3.0, 4.0]))[0], [3.0, -8.0])
    M = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    gm = ready(Gain(K=M.tolist()))
    assert gm.widths([2]) == ([2], [3])
    np.testing.assert_allclose(gm.outputs(0.0, np.array([1.0, -1.0]))[0], M @ [1.0, -1.0])
    row = ready(Gain(K=[[1.0, 2.0]]))
    y = row.outputs(0.0, np.array([3.0, 4.0]))[0]
    assert type(y) is float and y == 11.0
    col = ready(Gain(K=[[1.0], [2.0]]))
    assert col.widths([1]) == ([1], [2])
    np.testing.assert_array_equal(col.outputs(0.0, 3.0)[0], [3.0, 6.0])
    with pytest.raises(BlockError, match="input has width 3 but K is 3x2"):
        gm.widths([3])
    with pytest.raises(BlockError, match="'K' must be a number or a list of rows"):
        Gain(K="big")
    with pytest.raises(BlockError, match="missing required parameter 'K'"):
        Gain()


# -- sources and sinks -----------------------------------------------------------------------------

def test_sources():
    c = ready(Constant(value=2.0))
    assert c.outputs(0.0) == (2.0,) and c.out_ports[0].width == 1
    cv = ready(Constant(value=[1, 2, 3]))
    assert cv.out_ports[0].width == 3 and cv.widths([]) == ([], [3])
    v = cv.outputs(0.0)[0]
    v[0] = 5.0  # a value handed downstream: changing it does not change the constant
    np.testing.assert_array_equal(cv.outputs(0.0)[0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        cv.value[0] = 5.0  # and the parameter itself is read-only
    st = ready(Step(t0=0.3, before=1.0, after=-2.0))
    dt = 1e-4
    ys = [st.outputs(k * dt)[0] for k in range(6000)]
    assert ys.index(-2.0) == 3000 and set(ys[3000:]) == {-2.0} and set(ys[:3000]) == {1.0}
    r = ready(Ramp(t0=1.0, slope=2.0, offset=0.5))
    assert r.outputs(0.5) == (0.5,) and r.outputs(2.0) == (2.5,)
    s = ready(Sine(amplitude=2.0, freq=5.0, phase=0.3, offset=1.0))
    for t in (0.0, 0.01, 0.123):
        assert abs(s.outputs(t)[0] - (1.0 + 2.0 * math.sin(2 * math.pi * 5.0 * t + 0.3))) < 1e-15
    assert ready(Clock()).outputs(0.25) == (0.25,)
    with pytest.raises(BlockError, match="parameter 't0' must be a number"):
        Step(t0="soon")
    with pytest.raises(BlockError, match="'freq' must be >= 0"):
        Sine(freq=-1.0)
    with pytest.raises(BlockError, match="unknown parameter 'amp'"):
        Sine(amp=1.0)


def test_logger_ports():
    lg = Logger(signals=["hip.x", "hip.z", "tau"])
    assert [p.name for p in lg.in_ports] == ["u1", "u2", "u3"]
    assert lg.in_ports[0].doc == "hip.x"
    assert lg.widths([1, 1, 2]) == ([1, 1, 2], [])
    assert ready(Logger(n=2), [1, 3]).outputs(0.0, 1.0, np.zeros(3)) == ()
    assert len(Logger(n=4).in_ports) == 4
    with pytest.raises(BlockError, match="n = 2 disagrees with 3 signals"):
        Logger(n=2, signals=["a", "b", "c"])
    with pytest.raises(BlockError, match="'signals' must be a non-empty list of names"):
        Logger(signals=[1, 2])


# -- parameter validation of the linear systems ----------------------------------------------------

def test_state_space_shape_errors_name_the_shapes():
    A = [[0, 1], [-1, 0]]
    with pytest.raises(BlockError, match="A must be a square n x n matrix, got shape 2x3") as ei:
        StateSpace(A=[[0, 1, 2], [3, 4, 5]], B=[0, 1], C=[1, 0])
    assert ei.value.param == "A"
    with pytest.raises(BlockError, match=r"B must have n = 2 rows \(A is 2x2\), got shape 3x1") \
            as ei:
        StateSpace(A=A, B=[[0], [1], [2]], C=[1, 0])
    assert ei.value.param == "B"
    with pytest.raises(BlockError, match=r"C must have n = 2 columns \(A is 2x2\), got shape 1x3"):
        StateSpace(A=A, B=[0, 1], C=[1, 0, 0])
    with pytest.raises(BlockError, match=r"D must be p x m = 1x1 .* got shape 1x2"):
        StateSpace(A=A, B=[0, 1], C=[1, 0], D=[[1, 2]])
    with pytest.raises(BlockError, match="x0 must have n = 2 entries"):
        StateSpace(A=A, B=[0, 1], C=[1, 0], x0=[1, 2, 3])
    with pytest.raises(BlockError, match="'A' must be a number or a list of rows"):
        StateSpace(A=[[0, 1], [2]], B=[0, 1], C=[1, 0])
    with pytest.raises(BlockError, match="'A' must be finite"):
        StateSpace(A=[[float("nan")]], B=[1], C=[1])
    with pytest.raises(BlockError, match=r"Bd must have n = 1 rows \(Ad is 1x1\)"):
        DiscreteStateSpace(Ad=0.5, Bd=[[1], [2]], Cd=1)
    with pytest.raises(BlockError, match="system has m = 1 input"):
        StateSpace(A=A, B=[0, 1], C=[1, 0]).widths([2])
    with pytest.raises(BlockError, match="improper transfer function: numerator degree 2 > "
                                         "denominator degree 1"):
        TransferFunction(num=[1, 2, 3], den=[1, 1])
    with pytest.raises(BlockError, match="denominator is zero"):
        TransferFunction(num=[1], den=[0, 0])


# -- error messages through the loader: the block is named once -----------------------------------

@pytest.mark.parametrize("block,fragment", [
    ("g: {type: gain, K: []}", "parameter 'K' must not be empty"),
    ("m: {type: mux, widths: [1, 0]}", "parameter 'widths' entries must be >= 1, got [1, 0]"),
    ("d: {type: demux, widths: 3}", "parameter 'widths' must be a list of integers, got 3"),
    ("p: {type: pid, lower: 2, upper: 1}", "lower = 2.0 must be smaller than upper = 1.0"),
    ("a: {type: state_space, A: [[1, 2]], B: [1], C: [1]}", "A must be a square n x n matrix"),
    ("u: {type: unit_delay, x0: true}", "parameter 'x0' must be a number or a list of numbers"),
    ("z: {type: zoh, period: -1}", "parameter 'period' must be > 0"),
    ("s: {type: sum, signs: '+*'}", "parameter 'signs' entries must be '+' or '-'"),
    ("k: {type: constant, vlaue: 1}", "unknown parameter 'vlaue'; did you mean 'value'?"),
])
def test_loader_names_the_block_once(tmp_path, block, fragment):
    from legcosim.runner.loader import diagram
    from legcosim.runner.core.errors import DiagramError

    f = tmp_path / "d.yaml"
    f.write_text("simulation: {t_end: 0.01, step: 1.0e-3}\nblocks:\n  " + block + "\n")
    name, tname = block.split(":")[0], block.split("type: ")[1].split(",")[0].rstrip("}")
    with pytest.raises(DiagramError) as ei:
        diagram.load(str(f))
    msg = str(ei.value)
    assert f"d.yaml:3: block '{name}'" in msg and fragment in msg, msg
    assert msg.count(f"'{name}'") == 1 and f"{tname} '{name}'" not in msg, msg


def test_describe_reports_the_kind_rule_of_parameter_dependent_kinds():
    reg = registry()
    for t, rule in (("state_space", "D == 0"), ("discrete_state_space", "Dd == 0"),
                    ("transfer_function", "strictly proper")):
        assert reg[t].describe()["kind"] == f"function; stateful when {rule}"
    assert reg["gain"].describe()["kind"] == "function"
    assert StateSpace(A=[[-1.0]], B=[1.0], C=[1.0]).kind == "stateful"
    assert StateSpace(A=[[-1.0]], B=[1.0], C=[1.0], D=[[0.5]]).kind == "function"


# -- the block form: every generic block compiles; compiled == interpreted ----------------------

def _every_block_diagram():
    from legcosim.blocks.monitor import BoundMonitor
    from legcosim.runner.engine.master import System

    s = System(step=1e-3)
    blocks = dict(
        sin=Sine(freq=3.0, amplitude=2.0), clk=Clock(), st=Step(t0=0.05, after=-1.5),
        rmp=Ramp(t0=0.02, slope=2.0), c3=Constant(value=[1.0, -2.0, 0.5]),
        mux=Mux(n=3), sum3=Sum(signs="+-"), g_s=Gain(K=0.5),
        g_m=Gain(K=[[1.0, 2.0, 3.0], [0.5, -1.0, 2.0]]), g_v=Gain(K=[1.0, -1.0]),
        prod=Product(ops="**"), quot=Product(ops="/*"), sat=Saturation(lower=-1.0, upper=1.0),
        dem=Demux(widths=[1, 1]), idx=Index(select=[0, 2]), ud=UnitDelay(x0=[0.0, 0.5]),
        integ=Integrator(x0=[0.0, 0.0]), zoh=ZOH(x0=0.0, period=3e-3),
        pid=PID(Kp=2.0, Ki=5.0, Kd=0.01, Tf=0.01, lower=-1.0, upper=1.0,
                antiwindup="backcalc"),
        pid2=PID(Kp=1.0, Ki=20.0, upper=0.2),
        ss=StateSpace(A=[[0.0, 1.0], [-49.0, -1.0]], B=[[0.0, 0.0], [1.0, 2.0]],
                      C=[[1.0, 0.0], [0.0, 1.0]], D=[[0.1, 0.0], [0.0, 0.2]]),
        dss=DiscreteStateSpace(Ad=0.9, Bd=1.0, Cd=1.0), tf=TransferFunction(num=[1.0],
                                                                             den=[0.1, 1.0]),
        tfg=TransferFunction(num=[2.0], den=[1.0]), log=Logger(n=2),
        mon=BoundMonitor(tol=100.0, norm="euclid"), mon1=BoundMonitor(tol=50.0, stop=False))
    for n, b in blocks.items():
        s.add(n, b)
    for src, dst in [("sin.y", "mux.u1"), ("clk.t", "mux.u2"), ("st.y", "mux.u3"),
                     ("c3.y", "sum3.u1"), ("mux.y", "sum3.u2"), ("sum3.y", "g_s.u"),
                     ("g_s.y", "g_m.u"), ("g_m.y", "g_v.u"), ("g_v.y", "prod.u1"),
                     ("g_m.y", "prod.u2"), ("c3.y", "quot.u1"), ("sum3.y", "quot.u2"),
                     ("prod.y", "sat.u"), ("sat.y", "dem.u"), ("mux.y", "idx.u"),
                     ("idx.y", "ud.u"), ("ud.y", "integ.u"), ("dem.y1", "zoh.u"),
                     ("zoh.y", "pid.e"), ("rmp.y", "pid2.e"), ("integ.y", "ss.u"),
                     ("pid.u", "dss.u"), ("dem.y2", "tf.u"), ("tf.y", "tfg.u"),
                     ("ss.y", "log.u1"), ("tfg.y", "log.u2"), ("ss.y", "mon.u"),
                     ("idx.y", "mon.ref"), ("dss.y", "mon1.u"), ("pid2.u", "mon1.ref")]:
        s.connect(src, dst)
    return s


def test_every_generic_block_runs_compiled_bit_identical_to_the_interpreted_run():
    from ._loops import run_both

    a, c, _s = run_both(_every_block_diagram, 0.3)
    assert a.ok and c.info["interpreted"] == {}  # every block compiled
    assert len(c.traces) == 301 and np.all(np.isfinite(c.traces.to_numpy()))
    # the blocks did what they state: the PID saturates, the delay delays, the integrator
    # adds dt u each step
    assert c.traces["pid2.u"].max() == 0.2
    for i in (0, 1):
        ud, x = c.traces[f"ud.y[{i}]"].to_numpy(), c.traces[f"integ.y[{i}]"].to_numpy()
        np.testing.assert_array_equal(ud[1:], c.traces[f"idx.y[{i}]"].to_numpy()[:-1])
        np.testing.assert_array_equal(x[1:], x[:-1] + 1e-3 * ud[:-1])
        assert np.any(x != 0.0)
