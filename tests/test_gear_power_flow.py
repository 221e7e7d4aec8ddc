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
from legcosim.runner import diagram

ROOT = Path(__file__).resolve().parents[1]
CONV = str(ROOT / "diagrams" / "case1_conventional.yaml")
N, KT, B, DT = 34.2, 0.0302, 3.5077e-6, 1e-4


def _joint(eta, load, speed, n=20000, i_max=5.0):
    """A joint behind gear N (ratio 1/N) under a constant load, its reference moving at
    ``speed`` rad/s. Returns currents, joint angles and the energy the gear dissipates
    in each step, (tau - tau_motor) * dtheta on the motor side, tau = load/N."""
    m = DCMotor("m", dt=DT, ratio=1.0 / N, gear_eff=eta, i_max=i_max, start="reference")
    m.setup()
    cur, x, loss = [], [], []
    for k in range(n):
        x0, v0, i, _V, _h = m.outputs(k * DT, speed * k * DT, load)
        m.update(k * DT, speed * k * DT, load)
        x1 = m.outputs((k + 1) * DT, speed * (k + 1) * DT, load)[0]
        tau = load / N
        loss.append((tau - m.gear_torque(tau, v0 * N)) * (x1 - x0) * N)
        cur.append(i)
        x.append(x0)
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
    for loss in (loss_up, loss_dn):               # (after the start from rest)
        assert loss[100:].min() >= 0.0 and (loss.sum() > 0.0) == (eta < 1.0)
    dth = 0.2 * DT * N
    assert abs(loss_up[-1] - (1 / eta - 1) * abs(load) / N * dth) <= 1e-9
    assert abs(loss_dn[-1] - (1 - eta) * abs(load) / N * dth) <= 1e-9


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
