"""dc_motor ``start: motion`` and the Case2 start (issue: a clean start).

Case2 walks at constant speed, so its plants start moving (Sec. 4.2); its motors start on the
reference at the reference's rate with the current that holds the first load. The block test
checks that this state is a steady motion of the exact motor model under a ramp reference and
a constant load; the diagram tests check that no motor starts with a current spike, that the
Case2 swing foot leaves the ground at rest (traj.swing: rest), and that with a foot doubling
the hip's x instead (swing: hip) the swing hip's larger start current is its demand, not a
spike."""

import functools

import numpy as np
import pytest

import legcosim
from legcosim.blocks.leg import dynamics
from legcosim.blocks.leg.motor import DCMotor
from legcosim.blocks.leg.trajectory import reference_joints

DT = 1e-4
Kt, b = 0.0302, 3.5077e-6


def _motor(start):
    m = DCMotor(dt=DT, ratio=1.0 / 34.2, start=start)
    m.setup()
    return m


def _run(m, x0, v, load, n, with_v=True):
    ys = []
    for k in range(n):
        u = (x0 + v * k * DT, load) + ((v,) if with_v else ())
        ys.append(m.outputs(k * DT, *u))
        m.update(k * DT, *u)
    return np.array(ys)


def test_start_in_motion_is_a_steady_motion_of_the_motor():
    # a joint reference moving at 1.03 rad/s (Case2's swing hip) under a constant 1.7 N m
    # load: the motor starts at the reference's speed, holding the load, and stays there
    ratio, v, load = 1.0 / 34.2, 1.03, -1.7
    ys = _run(_motor("motion"), 0.3, v, load, 500)
    om = v / ratio
    i_steady = (b * om - ratio * load) / Kt          # J om' = Kt i + tau_ex - b om = 0
    assert ys[0, 1] == v
    assert np.max(np.abs(ys[1:, 2] - i_steady)) < 1e-6 * abs(i_steady)
    assert np.max(np.abs(ys[:, 1] - v)) < 1e-9
    assert np.max(np.abs(ys[:, 0] - (0.3 + v * DT * np.arange(500)))) < 1e-9
    # started at rest instead (start: reference) the same motor jumps to its 5 A limit
    ys_rest = _run(_motor("reference"), 0.3, v, load, 500, with_v=False)
    assert np.max(np.abs(ys_rest[:, 2])) > 0.99 * 5.0


def test_start_in_motion_at_zero_speed_is_start_reference_bit_for_bit():
    a = _run(_motor("motion"), 0.2, 0.0, 0.8, 300)
    b_ = _run(_motor("reference"), 0.2, 0.0, 0.8, 300, with_v=False)
    assert np.array_equal(a, b_)


@functools.lru_cache(maxsize=None)
def _zero_force(diagram, swing="rest"):
    r = legcosim.run(diagram, set={"force.F": 0, "sim.log_step": 1e-4, "traj.swing": swing})
    assert r.status == "ok"
    return r.traces


def _currents(diagram, swing="rest"):
    tr = _zero_force(diagram, swing)
    t = tr.index.values
    cols = [c for c in tr.columns if c.startswith("m") and c.endswith(".i")]
    early = tr[cols].abs()[t <= 0.01].max()
    late = tr[cols].abs()[(t >= 0.1) & (t <= 0.3)].max()
    return tr, early, late


@pytest.mark.parametrize("diagram", ["case1_conventional", "case1_muscle", "case2_conventional",
                                     "case2_muscle"])
def test_no_current_spike_at_the_start(diagram):
    # the largest motor current over the first 10 ms is at most 1.5x the largest over
    # 0.1-0.3 s (before Case2 started in motion: every stance motor at its 5 A limit, 3.2x;
    # before its swing foot left the ground at rest: the conventional swing hip, 1.8x)
    _tr, early, late = _currents(diagram)
    assert early.max() <= 1.5 * late.max()
    assert early.max() < 0.9 * 5.0                  # no motor at its limit


@pytest.mark.parametrize("diagram", ["case2_conventional", "case2_muscle"])
def test_case2_swing_foot_leaves_the_ground_at_rest(diagram):
    # Sec. 4.2: the swing leg "lifts the ground": its foot starts at rest in the world while
    # the hip moves at constant speed, so relative to the hip it starts moving back at the
    # hip's speed, as the stance leg ends (the plant starts so: leg_plant start: reference)
    tr = _zero_force(diagram)
    hip_v, foot_v = tr["hip.v[0]"].iloc[0], tr["foot_sw.v[0]"].iloc[0]
    assert hip_v > 0.13
    assert abs(hip_v + foot_v) < 1e-12
    assert abs(tr["hip.v[1]"].iloc[0] + tr["foot_sw.v[1]"].iloc[0]) < 1e-12


def test_a_foot_doubling_the_hip_starts_the_swing_hip_on_the_legs_weight_not_a_spike():
    # swing: hip (the ankle's x twice the hip's at every instant) moves the Case2 swing leg at
    # constant speed from t = 0 instead of accelerating it forward from rest: the hip motor
    # holds the leg hanging 5 deg behind the hip, 90 % of the torque its inverse dynamics
    # demands, and carries that torque from the first sample (within 0.5 %) and follows it
    # (within 0.025 A, 1.5 % of the start), no more: 1.8x the largest current over 0.1-0.3 s
    # is the demand's own fall as the leg swings under the hip
    tr, early, late = _currents("case2_conventional", "hip")
    assert early.max() > 1.5 * late.max()
    assert early.idxmax() == "m_sw_hip.i"
    q, qd, qdd = reference_joints(0.0, 2, "swing", swing="hip")
    tau = dynamics.inverse_dynamics("swing", q, qd, qdd)[0]
    assert abs(dynamics.gravity("swing", q)[0]) > 0.9 * abs(tau)
    t = tr.index.values
    i_demand = (tr["id_sw.tau[0]"] / (Kt * 34.2)).abs()
    i = tr["m_sw_hip.i"].abs()
    for w in ((t > 0) & (t <= 0.01), (t >= 0.1) & (t <= 0.3)):
        assert np.max(np.abs(i[w] - i_demand[w])) < 0.025
    assert abs(i.iloc[1] - abs(tau) / (Kt * 34.2)) < 0.005 * abs(tau) / (Kt * 34.2)


def test_tracking_after_0p1s_conventional_better_than_muscle_in_both_cases():
    # results.json tracking_error_mm: max Euclidean hip error after 0.1 s (as the thesis'
    # figures read), never above the whole step's; the thesis: conventional tracks better
    from legcosim.repro.metrics import tracking_error_mm

    err = {}
    for d in ("case1_conventional", "case1_muscle", "case2_conventional", "case2_muscle"):
        full = _zero_force(d)
        tr = {"time": full.index.to_series()}
        tr.update({k: full[k] for k in ("hip.x", "hip.z", "ref.x", "ref.z")})
        err[d] = tracking_error_mm(tr, 0.1)
        assert 0.0 < err[d] <= tracking_error_mm(tr)
    assert err["case1_conventional"] < err["case1_muscle"]
    assert err["case2_conventional"] < err["case2_muscle"]


def test_start_in_motion_is_bit_identical_in_both_engines():
    kw = dict(set={"force.F": 60, "sim.t_end": 0.02, "sim.log_step": 1e-4})
    a = legcosim.run("case2_muscle", engine="python", **kw)
    b = legcosim.run("case2_muscle", engine="compiled", **kw)
    assert np.array_equal(a.traces.to_numpy(), b.traces.to_numpy())
