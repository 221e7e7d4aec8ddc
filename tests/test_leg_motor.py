"""dc_motor: exact discretisation of Eq. 3.47/B.1, transfer function 3.49, steady speed,
disturbance observer, and the 24 V / 5 A limits."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import signal
from scipy.integrate import solve_ivp

from legcosim.blocks.leg.motor import DCMotor

DT = 1e-4
J, b, Kt, Ke, L, R = 1.34e-5, 3.5077e-6, 0.0302, 0.0302, 0.08e-3, 0.316
STALL = Kt * 5.0  # N m at the 5 A limit


def make(**kw):
    m = DCMotor(dt=DT, **kw)
    m.setup()
    return m


def run(m, ref, load, n):
    """Run n samples; ref/load are callables of k. Returns the outputs at k = 0..n."""
    ys = []
    for k in range(n):
        ys.append(m.outputs(k * DT, 0.0, 0.0))
        m.update(k * DT, ref(k), load(k))
    ys.append(m.outputs(n * DT, 0.0, 0.0))
    return np.array(ys)


def rhs(tau_ex, V):
    def f(t, z):
        th, om, i = z
        return [om, (-b * om + Kt * i + tau_ex) / J, (V - R * i - Ke * om) / L]
    return f


def test_table_4_2_defaults():
    m = make()
    assert (m.J, m.b, m.Kt, m.Ke, m.L, m.R) == (J, b, Kt, Ke, L, R)
    assert (m.V_max, m.i_max) == (24.0, 5.0)


def test_exact_zoh_matches_fine_rk45():
    # voltage mode, small voltages so that no limit acts; a voltage and a load change midway
    m = make(mode="voltage", ratio=1.0)
    n1, n2 = 200, 300
    Vs, taus = (0.8, -0.5), (-0.004, 0.006)
    ys = run(m, lambda k: Vs[k >= n1], lambda k: taus[k >= n1], n1 + n2)
    assert np.max(np.abs(ys[:, 2])) < 4.9  # the current limiter never acted
    z = [0.0, 0.0, 0.0]
    ref_traj = [np.array(z)]
    for seg, (n, V, tau) in enumerate([(n1, Vs[0], taus[0]), (n2, Vs[1], taus[1])]):
        t_eval = np.arange(1, n + 1) * DT
        sol = solve_ivp(rhs(tau, V), (0.0, n * DT), z, method="RK45", rtol=1e-11, atol=1e-13,
                        t_eval=t_eval)
        ref_traj.extend(sol.y.T)
        z = list(sol.y[:, -1])
    ref_traj = np.array(ref_traj)
    for col, scale in ((0, 1.0), (1, 1.0), (2, 1.0)):
        err = np.max(np.abs(ys[:, col] - ref_traj[:, col]))
        assert err < 1e-7 * max(1.0, np.max(np.abs(ref_traj[:, col]))) * scale


def test_step_response_equals_transfer_function_3_49():
    # ZOH is exact for a step, so the samples equal the continuous step response of 3.49
    V0 = 0.6
    m = make(mode="voltage")
    n = 400
    ys = run(m, lambda k: V0, lambda k: 0.0, n)
    t = np.arange(n + 1) * DT
    num = [Kt]
    den = [J * L, J * R + b * L, Ke * Kt + b * R, 0.0]
    _, th, _ = signal.lsim((num, den), V0 * np.ones_like(t), t)
    assert np.max(np.abs(ys[:, 0] - th)) < 1e-9 * np.max(np.abs(th)) + 1e-12
    # and its derivative, theta'/V = Kt / (J L s^2 + (J R + b L) s + Ke Kt + b R)
    _, om, _ = signal.lsim((num, den[:-1]), V0 * np.ones_like(t), t)
    assert np.max(np.abs(ys[:, 1] - om)) < 1e-9 * np.max(np.abs(om))


def test_discrete_frequency_response_equals_zoh_of_3_49():
    m = make()
    num = [Kt]
    den = [J * L, J * R + b * L, Ke * Kt + b * R, 0.0]
    numd, dend, _ = signal.cont2discrete((num, den), DT, method="zoh")
    w = np.array([1.0, 30.0, 300.0, 3000.0, 1.5e4]) * DT  # rad/sample
    _, Htf = signal.freqz(np.ravel(numd), dend, worN=w)
    zs = np.exp(1j * w)
    Hss = np.array([(np.linalg.solve(z * np.eye(3) - m.Phi, m.Gam[:, 0]))[0] for z in zs])
    assert np.allclose(Hss, Htf, rtol=1e-6, atol=0)
    # the low-frequency end is the continuous 3.49 (ZOH adds only a half-sample delay)
    s = 1j * 1.0
    Hc = Kt / (J * L * s**3 + (J * R + b * L) * s**2 + (Ke * Kt + b * R) * s)
    assert abs(Hss[0] / Hc - 1.0) < 1e-3


@pytest.mark.parametrize("V,ratio", [(12.0, 1.0), (-24.0, 0.01), (3.0, 0.5)])
def test_no_load_steady_speed(V, ratio):
    m = make(mode="voltage", ratio=ratio)
    ys = run(m, lambda k: V, lambda k: 0.0, 2500)
    w_ss = Kt * V / (Kt * Ke + b * R)
    assert ys[-1, 1] == pytest.approx(ratio * w_ss, rel=1e-7)
    assert ys[-1, 2] == pytest.approx(b * w_ss / Kt, rel=1e-5)  # friction current
    assert np.max(np.abs(ys[:, 2])) <= 5.0 + 1e-9              # the start is current-limited


def test_current_limiter_holds_exactly_5A_on_a_hard_start():
    m = make(mode="voltage")
    ys = run(m, lambda k: 24.0, lambda k: 0.0, 300)
    i = ys[:, 2]
    assert np.max(i) == pytest.approx(5.0, abs=1e-12)
    limited = np.abs(i[1:] - 5.0) < 1e-9
    assert limited[:20].all()                  # 24 V from rest would draw 76 A
    assert np.all(ys[1:21, 3] < 24.0)          # so the drive applies less than 24 V
    # while the current sits on the limit the motor accelerates at Kt i_max / J (minus b w)
    w = ys[:21, 1]
    acc = np.diff(w) / DT
    assert acc[5] == pytest.approx((Kt * 5.0 - b * w[5]) / J, rel=1e-3)


def test_dob_removes_the_steady_error_of_a_load_step_even_with_model_error():
    ratio, F = 1e-3, -100.0  # wire: 1 mm/rad, 100 N tension pulling back
    x_ref = 0.02
    for kw in ({}, {"Jn": 2.0 * J, "Ktn": 0.8 * Kt}, {"Jn": 0.5 * J, "Ktn": 1.25 * Kt}):
        m = make(ratio=ratio, x0=x_ref, **kw)
        ys = run(m, lambda k: x_ref, lambda k: F if k >= 1000 else 0.0, 3000)
        assert abs(ys[999, 0] - x_ref) < 1e-9
        assert abs(ys[-1, 0] - x_ref) < 1e-10
        # the observer estimate converges to the load torque at the motor, seen through the
        # nominal torque constant: at rest tau_hat = -Ktn i and Kt i = -tau_ex
        assert ys[-1, 4] == pytest.approx(ratio * F * m._Ktn / Kt, rel=1e-6)
        assert np.max(np.abs(ys[:, 2])) <= 5.0 + 1e-9


def test_without_dob_the_load_leaves_the_pd_steady_error():
    ratio, F = 1e-3, -100.0
    x_ref = 0.02
    for kw in ({}, {"Jn": 2.0 * J, "Ktn": 0.8 * Kt}):
        m = make(ratio=ratio, dob=False, x0=x_ref, **kw)
        ys = run(m, lambda k: x_ref, lambda k: F, 3000)
        Jn, Ktn, Kp = m._Jn, m._Ktn, m.wp**2
        # steady state: Kt i + tau_ex = 0 and i = i_ref = Jn Kp e / Ktn
        e_theta = -ratio * F * Ktn / (Kt * Jn * Kp)
        assert x_ref - ys[-1, 0] == pytest.approx(ratio * e_theta, rel=1e-6)
        assert abs(x_ref - ys[-1, 0]) > 1e-3 * x_ref


def test_position_loop_tracks_a_ramp_and_is_stateful():
    m = make(ratio=0.05)
    ys = run(m, lambda k: 0.05 * k * DT, lambda k: 0.0, 2000)  # 1 rad/s at the motor
    assert abs(ys[-1, 1] - 0.05) < 1e-6          # velocity tracked
    assert abs(ys[-1, 0] - 0.05 * 1999 * DT) < 1e-5
    # outputs depend on the state only
    assert m.outputs(0.0, 1.0, 2.0) == m.outputs(0.0, -3.0, 0.0)


@st.composite
def scenario(draw):
    mode = draw(st.sampled_from(["position", "position", "voltage"]))
    ratio = draw(st.sampled_from([1.0, 0.02, 1e-3]))
    amp = draw(st.floats(0.1, 200.0)) * ratio   # motor-side amplitude up to 200 rad
    if mode == "voltage":
        amp = draw(st.floats(1.0, 100.0))        # commands beyond the 24 V limit
    kind = draw(st.sampled_from(["steps", "sine"]))
    freq = draw(st.floats(1.0, 300.0))
    nsw = draw(st.integers(1, 6))
    sw = sorted(draw(st.lists(st.integers(1, 399), min_size=nsw, max_size=nsw)))
    levels = draw(st.lists(st.floats(-1.0, 1.0), min_size=nsw + 1, max_size=nsw + 1))
    lsw = draw(st.integers(0, 400))
    lv = draw(st.lists(st.floats(-0.8, 0.8), min_size=2, max_size=2))  # of the stall torque
    return dict(mode=mode, ratio=ratio, amp=amp, kind=kind, freq=freq, sw=sw, levels=levels,
                lsw=lsw, lv=lv, dob=draw(st.booleans()),
                jn=draw(st.sampled_from([0.5, 1.0, 3.0])))


@settings(max_examples=40, deadline=None)
@given(scenario())
def test_voltage_and_current_limits_hold_under_aggressive_inputs(sc):
    m = make(mode=sc["mode"], ratio=sc["ratio"], dob=sc["dob"], Jn=sc["jn"] * J)
    sw, levels = sc["sw"], sc["levels"]

    def ref(k):
        if sc["kind"] == "sine":
            return sc["amp"] * math.sin(2 * math.pi * sc["freq"] * k * DT)
        return sc["amp"] * levels[sum(1 for s in sw if k >= s)]

    def load(k):
        return sc["lv"][k >= sc["lsw"]] * STALL / sc["ratio"]

    ys = run(m, ref, load, 400)
    assert np.all(np.abs(ys[:, 3]) <= 24.0 + 1e-12)
    assert np.all(np.abs(ys[:, 2]) <= 5.0 + 1e-9)
