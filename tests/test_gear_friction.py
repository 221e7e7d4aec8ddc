"""Gear friction and efficiency of the DC motor (dc_motor gear_eff, tau_c, b_gear).

Facts checked against steady states derived by hand (voltage mode, constant load, the
current settles at i = (V - Ke w)/R and the mechanics at Kt i + tau_m - b w = 0, where tau_m is
the load torque as the motor feels it): a load that drives the motor delivers eta of its
torque, a load the motor drives costs 1/eta; Coulomb friction (tanh-smoothed) shifts the
balance by tau_c tanh(w/w_c), solved with brentq; with everything off the block is unchanged.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from legcosim.blocks.leg.motor import DCMotor

P = dict(J=1.34e-5, b=3.5077e-6, Kt=0.0302, Ke=0.0302, L=0.08e-3, R=0.316)


def _steady(V, load, n=6000, **kw):
    m = DCMotor("m", dt=1e-4, mode="voltage", **P, **kw)
    m.setup()
    for k in range(n):
        m.outputs(k * 1e-4, V, load)
        m.update(k * 1e-4, V, load)
    x, v, i, _V, _th = m.outputs(n * 1e-4, V, load)
    return v, i


def test_back_driven_motor_gets_eta_of_the_load_torque():
    eta, load = 0.72, 0.02               # load drives a shorted motor (V = 0)
    w, _i = _steady(0.0, load, gear_eff=eta, b_gear=2e-6)
    b = P["b"] + 2e-6
    want = eta * load / (P["Kt"] * P["Ke"] / P["R"] + b)   # Kt(-Ke w/R) + eta load - b w = 0
    assert w > 0 and abs(w - want) <= 1e-6 * want


def test_motor_driving_the_load_pays_one_over_eta():
    eta, V, load = 0.72, 2.0, -0.01      # the load opposes the motion
    w, i = _steady(V, load, gear_eff=eta)
    kk = P["Kt"] * P["Ke"] / P["R"]
    want = (P["Kt"] * V / P["R"] + load / eta) / (kk + P["b"])
    assert w > 0 and abs(w - want) <= 1e-6 * want
    w1, _ = _steady(V, load)              # an ideal gear: faster
    assert w1 > w


def test_coulomb_friction_balance():
    tc, wc, V = 0.004, 1.0, 1.0
    w, _ = _steady(V, 0.0, tau_c=tc, omega_c=wc)
    kk = P["Kt"] * P["Ke"] / P["R"]
    f = lambda x: P["Kt"] * V / P["R"] - (kk + P["b"]) * x - tc * math.tanh(x / wc)
    want = brentq(f, 0.0, 100.0, xtol=1e-14)
    assert abs(w - want) <= 1e-6 * want
    w0, _ = _steady(V, 0.0)
    assert w0 - w > 0.5 * tc / (kk + P["b"])  # friction slowed it by about tau_c/(kk + b)


def test_defaults_leave_the_motor_unchanged():
    a = DCMotor("a", dt=1e-4, **P)
    b = DCMotor("b", dt=1e-4, **P, gear_eff=1.0, tau_c=0.0, b_gear=0.0)
    for m in (a, b):
        m.setup()
    for k in range(500):
        ya, yb = a.outputs(k * 1e-4, 0.1, -3.0), b.outputs(k * 1e-4, 0.1, -3.0)
        assert ya == yb
        a.update(k * 1e-4, 0.1, -3.0)
        b.update(k * 1e-4, 0.1, -3.0)
    assert not a._gear


def test_bad_efficiency_is_refused():
    from legcosim.blocks.base import BlockError

    with pytest.raises(BlockError, match="gear_eff"):
        DCMotor("m", gear_eff=1.2)
