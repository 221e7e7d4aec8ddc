"""Which way power flows through a lossy gear decides what the motor feels (dc_motor gear_eff).

A gear of efficiency eta loses power in the direction the power flows: the motor drives the
load (lifting) -> the joint gets eta of the motor's torque, the motor supplies tau/(eta N);
the load drives the motor (lowering, braking) -> the motor gets eta tau/N. In between (at
rest) friction may hold any motor torque in [eta tau/N, tau/(eta N)]. Checked here:
the steady currents of a position-controlled joint against the derivation (including the
rotor's viscous b omega), the gear's energy balance step by step (it never creates energy
in steady motion), and the Case1 leg's
ankle, which brakes the leg's fall at the end of the step: its current is eta times the
current an ideal gear needs, so the lossy gear carries more hip force there
(repro/future.py explains the future-work threshold with this).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legcosim.blocks.leg.motor import DCMotor
from legcosim.runner.loader import diagram

ROOT = Path(__file__).resolve().parents[1]
CONV = str(ROOT / "diagrams" / "case1_conventional.yaml")
N, KT, B, DT = 34.2, 0.0302, 3.5077e-6, 1e-4


def _joint(eta, load, speed, n=20000, i_max=5.0, om0=0.0):
    """A joint behind gear N (ratio 1/N) under a constant load, its reference moving at
    ``speed`` rad/s. Returns currents, joint angles and the energy the gear dissipates in
    each step, (tau - tau_m) * dtheta on the motor side (tau = load/N; tau_m, the torque the
    step held, read off the exact step: om1 = Phi11 om + Phi12 i + Gam10 V + Gam11 tau_m)."""
    m = DCMotor("m", dt=DT, ratio=1.0 / N, gear_eff=eta, i_max=i_max, start="reference")
    m.setup()
    m.outputs(0.0, 0.0, load)
    m._om = om0
    cur, x, loss = [], [], []
    x0, v0, i0, _V, _h = m.outputs(0.0, 0.0, load)
    for k in range(n):
        m.update(k * DT, speed * k * DT, load)
        x1, v1, i1, V, _h = m.outputs((k + 1) * DT, speed * (k + 1) * DT, load)
        tm = (v1 * N - m.Phi[1, 1] * v0 * N - m.Phi[1, 2] * i0 - m.Gam[1, 0] * V) / m.Gam[1, 1]
        loss.append((load / N - tm) * (x1 - x0) * N)
        cur.append(i0)
        x.append(x0)
        x0, v0, i0 = x1, v1, i1
    return np.array(cur), np.array(x), np.array(loss)


@pytest.mark.parametrize("eta", [1.0, 0.72])
@pytest.mark.parametrize("load", [-3.0, 3.0])
def test_lifting_costs_one_over_eta_lowering_pays_eta(eta, load):
    w = 0.2 * N                                   # motor speed [rad/s] of a 0.2 rad/s joint
    against, along = -np.sign(load) * 0.2, np.sign(load) * 0.2
    i_up, _, loss_up = _joint(eta, load, against)
    i_dn, _, loss_dn = _joint(eta, load, along)
    # steady motor balance Kt i + tau_m - b omega = 0 with tau_m = load/(eta N) (lifting),
    # eta load / N (lowering): |i| = |load|/(eta N Kt) + b w/Kt, resp. eta|load|/(N Kt) - b w/Kt
    want_up = abs(load) / (eta * N * KT) + B * w / KT
    want_dn = eta * abs(load) / (N * KT) - B * w / KT
    assert abs(abs(i_up[-1]) - want_up) <= 1e-4 * want_up
    assert abs(abs(i_dn[-1]) - want_dn) <= 1e-4 * want_dn
    # the gear's energy balance: what it dissipates per step is never negative, and in steady
    # motion it is the loss fraction of the load's power, (1/eta - 1) lifting, (1 - eta) lowering
    for loss in (loss_up, loss_dn):
        assert loss[10:].min() >= -1e-15 and (loss.sum() > 0.0) == (eta < 1.0)
        # starting from rest the held torque of a step that ends at rest (stuck) may return
        # a trace of energy while the current settles within the step: at most 1e-6 of the loss
        assert -loss[loss < 0].sum() <= 1e-6 * abs(loss.sum()) + 1e-12
    dth = 0.2 * DT * N
    assert abs(loss_up[-1] - (1 / eta - 1) * abs(load) / N * dth) <= 1e-9
    assert abs(loss_dn[-1] - (1 - eta) * abs(load) / N * dth) <= 1e-9


def test_a_back_driven_joint_holds_up_to_kt_imax_n_over_eta():
    """At rest the gear's friction helps the motor hold: a load that would back-drive it is
    held at the current limit, without creeping, up to Kt i_max N / eta (a static band, not
    a lock: above it the joint gives way, and with an ideal gear above Kt i_max N)."""
    cap = KT * 5.0 * N                             # ideal gear: 5.16 N m at 5 A
    for eta, load, held in ((0.72, 0.97 * cap / 0.72, True), (0.72, 1.03 * cap / 0.72, False),
                            (1.0, 1.03 * cap, False), (1.0, 0.97 * cap, True)):
        i, x, loss = _joint(eta, -load, 0.0, n=5000)
        if held:
            assert np.abs(x).max() < 1e-12, (eta, load)
        else:                                      # gives way: runs off, back-driven
            assert x[-1] < -0.5, (eta, load)
        assert np.abs(i).max() <= 5.0 + 1e-9
        assert loss.min() >= -1e-15                # holding or giving way: never creates energy


def test_the_step_is_continuous_in_the_speed_through_rest():
    """Whether a slowly moving joint goes on or sticks depends continuously on its speed:
    no jump of the next state between omega = -d and +d (a gear switching between eta tau
    and tau/eta by the sign of the speed alone jumps by Gam11 tau (1/eta - eta) there)."""
    load, eta = -4.0, 0.72                         # in the band: the motor holds it at rest
    nxt = []
    for om0 in (-1e-7, 0.0, 1e-7):
        _i, x, _l = _joint(eta, load, 0.0, n=2, om0=om0)
        nxt.append(x[1])
    assert abs(nxt[2] - nxt[0]) <= 2e-7 * DT / N * 10


def test_an_almost_ideal_gear_is_almost_the_ideal_gear():
    """gear_eff -> 1 goes continuously to the ideal gear's path, current limit included."""
    runs = []
    for eta in (1.0, 1.0 - 1e-9):
        i, x, _l = _joint(eta, -6.0, 0.5, n=3000)  # above the ideal capacity: i at its limit
        runs.append((i, x))
    assert np.abs(runs[0][0]).max() == pytest.approx(5.0)
    assert np.abs(runs[0][0] - runs[1][0]).max() <= 1e-6
    assert np.abs(runs[0][1] - runs[1][1]).max() <= 1e-7 * np.abs(runs[0][1]).max()


def _ankle(F, extra):
    ov = [f"force.F={F!r}", "fail.stop=false"] + list(extra)
    res = diagram.load(CONV, overrides=ov).system.run()
    tr = res.traces
    return res.status, tr["time"].to_numpy(), tr["m_st_ank.i"].to_numpy(), \
        (tr["drv_st.load[0]"] * tr["m_st_ank.v"]).to_numpy()


def test_case1_ankle_brakes_the_fall_so_the_lossy_gear_needs_eta_of_the_current():
    F = 50.0                                       # between the ideal (43 N) and lossy limits
    ideal, _, _, _ = _ankle(F, [])
    lossy, t, i_l, p_l = _ankle(F, ["m_st_ank.gear_eff=0.72"])
    strong, _, i_s, p_s = _ankle(F, ["m_st_ank.i_max== motor.i_max / 0.72"])
    assert ideal == "failed" and lossy == "ok" and strong == "ok"
    late = t >= 0.6                                # the leg past the ankle, falling forward
    assert (p_l[late] > 0).all() and (p_s[late] > 0).all()   # the joint back-drives the motor
    assert np.abs(i_s[late]).max() > 5.0           # an ideal gear would need more than i_max
    r = i_l[late] / i_s[late]
    assert np.all(np.abs(r - 0.72) <= 0.005)       # the lossy gear passes eta of the torque


def test_the_lossy_gear_compiled_equals_interpreted_bit_for_bit():
    # numba is a dependency (pyproject.toml): without it this fails, it does not skip
    from ._loops import run_file_both

    over = [f"{m}.gear_eff=0.72" for m in ("m_st_ank", "m_st_kne", "m_sw_hip", "m_sw_kne")]
    over += ["m_sw_hip.tau_c=0.002", "force.F=60", "force.t_on=0.02"]
    run_file_both(CONV, over, 0.12)
