"""The rigid leg plant: energy, statics, accuracy against solve_ivp, closed-loop tracking."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from legcosim.blocks.leg import dynamics as Dy
from legcosim.blocks.leg import force as Fo
from legcosim.blocks.leg import kinematics as K
from legcosim.blocks.leg.plant import LegPlant, plant_constants, rk4_step
from legcosim.blocks.leg.trajectory import initial_state, reference_joints

LEGS = ("stance", "swing")
L0 = K.Links()


def run(leg, x, tau, F, dt, n, n_sub=1, damping=0.0, links=L0):
    c = plant_constants(leg, links, damping)
    for _ in range(n):
        x = rk4_step(c, x, tau, F, dt, n_sub)
    return np.array(x)


@pytest.mark.parametrize("leg", LEGS)
def test_passive_energy_drift_below_1e_6(leg):
    x0 = (1.4, 0.5, 1.5, -2.0) if leg == "stance" else (1.2, -0.6, 2.0, 1.0)
    c = plant_constants(leg, L0)
    E = lambda x: Dy.energy(leg, x[:2], x[2:], L0)  # noqa: E731
    E0 = E(x0)
    x, drift, kin = x0, 0.0, 0.0
    for k in range(10000):                          # 1 s at dt = 1e-4
        x = rk4_step(c, x, (0.0, 0.0), (0.0, 0.0), 1e-4)
        if k % 100 == 99:
            drift = max(drift, abs(E(x) - E0))
            kin = max(kin, Dy.kinetic_energy(leg, x[:2], x[2:], L0))
    assert kin > 1.0                                # it really moved
    assert drift / abs(E0) < 1e-6
    assert drift / kin < 1e-6


@pytest.mark.parametrize("leg", LEGS)
def test_damping_dissipates(leg):
    x0 = (1.4, 0.5, 1.5, -2.0)
    c = plant_constants(leg, L0, damping=0.5)
    E = lambda x: Dy.energy(leg, x[:2], x[2:], L0)  # noqa: E731
    x, prev = x0, E(x0)
    for _ in range(20):
        x1 = x
        for _ in range(50):
            x1 = rk4_step(c, x1, (0.0, 0.0), (0.0, 0.0), 1e-4)
        # dE/dt = -b |qd|^2 < 0
        assert E(x1) < prev
        x, prev = x1, E(x1)


def test_static_equilibrium_with_hip_force():
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = np.array([rng.uniform(1.2, 1.9), rng.uniform(0.1, 0.6)])
        F = np.array([rng.uniform(-20, 20), -rng.uniform(0, 80)])
        tau = Dy.gravity("stance", q, L0) + Fo.feedforward_torque(q, F)
        x = run("stance", (q[0], q[1], 0.0, 0.0), tau, F, 1e-4, 2000)
        assert x[:2] == pytest.approx(q, abs=1e-12)
        assert x[2:] == pytest.approx([0, 0], abs=1e-11)
        # without the feed-forward the force does move it
        x = run("stance", (q[0], q[1], 0.0, 0.0), Dy.gravity("stance", q, L0), F, 1e-4, 200)
        assert np.max(np.abs(x[:2] - q)) > 1e-5


def test_swing_ignores_the_force():
    x = (1.5, -0.2, 0.3, 0.1)
    a = run("swing", x, (0.4, -0.3), (50.0, -80.0), 1e-4, 10)
    b = run("swing", x, (0.4, -0.3), (0.0, 0.0), 1e-4, 10)
    assert np.array_equal(a, b)


def ode(leg, tau, F, b, links=L0):
    J = lambda q: K.jacobian(leg, q, links.l1, links.l2)  # noqa: E731

    def f(t, x):
        q, qd = x[:2], x[2:]
        gen = np.asarray(tau) - b * qd + (J(q).T @ F if leg == "stance" else 0.0)
        return np.concatenate([qd, Dy.forward_dynamics(leg, q, qd, gen, links)])
    return f


@pytest.mark.parametrize("leg", LEGS)
def test_one_step_matches_solve_ivp(leg):
    links = K.Links(m1=2.5, l1=0.22, lc2=0.08)
    x0 = np.array([1.3, 0.4 if leg == "stance" else -0.4, 0.8, -1.5])
    tau, F, b = (2.0, -1.0), np.array([10.0, -60.0]), 0.3
    ref = solve_ivp(ode(leg, tau, F, b, links), (0, 1e-4), x0, method="DOP853",
                    rtol=1e-13, atol=1e-15).y[:, -1]
    x = run(leg, x0, tau, F, 1e-4, 1, damping=b, links=links)
    assert x == pytest.approx(ref, abs=1e-13)
    # a long period: RK4's error shrinks ~16x per halving of the sub-step (4th order)
    dt = 0.05
    ref = solve_ivp(ode(leg, tau, F, b, links), (0, dt), x0, method="DOP853",
                    rtol=1e-13, atol=1e-15).y[:, -1]
    e1 = np.max(np.abs(run(leg, x0, tau, F, dt, 1, 4, b, links) - ref))
    e2 = np.max(np.abs(run(leg, x0, tau, F, dt, 1, 8, b, links) - ref))
    assert 1e-12 < e2 < e1 and 10 < e1 / e2 < 24


def _feedforward_error(dt, t_end=0.4):
    """Open loop: trajectory -> IK -> inverse dynamics + (-J^T F) drives the plant; the
    largest angle error from the reference over [0, t_end]."""
    q, qd = initial_state(1, "stance")
    x = (q[0], q[1], qd[0], qd[1])
    c = plant_constants("stance", L0)
    err = 0.0
    for k in range(int(round(t_end / dt))):
        t = k * dt
        qr, qdr, qddr = reference_joints(t + 0.5 * dt, 1, "stance")   # mid-period sample
        F = np.array(Fo.world_force(t, 60.0, 0.1))
        # both sampled mid-period (-J^T F at the measured start-of-period q lags by dt/2,
        # a first-order error that the unstable leg amplifies)
        tau = (Dy.inverse_dynamics("stance", qr, qdr, qddr, L0)
               + Fo.feedforward_torque(qr, F))
        x = rk4_step(c, x, tau, F, dt)
        qe = reference_joints(t + dt, 1, "stance")[0]
        err = max(err, abs(x[0] - qe[0]), abs(x[1] - qe[1]))
    return err


def test_feedforward_reproduces_the_reference_with_force():
    # the plant, the inverse dynamics and -J^T F describe the same leg: open-loop feed-forward
    # follows the reference (an unstable inverted pendulum) up to the hold error, which
    # shrinks with the sample period
    e1 = _feedforward_error(1e-4)
    e2 = _feedforward_error(2e-4)
    assert e1 < 5e-5                      # 1.1e-5 rad over 0.4 s with 60 N from t = 0.1 s
    assert 3.5 < e2 / e1 < 4.5            # second order in dt: nothing but the sampling


@pytest.mark.parametrize("leg", LEGS)
def test_block(leg):
    b = LegPlant(leg=leg, dt=1e-4, damping=0.1, n_sub=2)
    b.setup()
    q0, qd0 = initial_state(1, leg)
    q, qd = b.outputs(0.0)
    assert q == pytest.approx(q0, abs=1e-15) and qd == pytest.approx([0, 0])
    tau, F = np.array([1.0, -2.0]), np.array([0.0, -30.0])
    b.update(0.0, tau, F)
    expect = rk4_step(plant_constants(leg, L0, 0.1), (q0[0], q0[1], 0.0, 0.0), tau, F, 1e-4, 2)
    q, qd = b.outputs(1e-4, tau, F)
    assert np.concatenate([q, qd]) == pytest.approx(expect, abs=0)
    b.reset()
    assert b.outputs(0.0)[0] == pytest.approx(q0, abs=1e-15)
    c = LegPlant(leg=leg, q0=[1.0, 0.2], qd0=[0.5, 0.0])
    c.setup()
    assert list(c.state) == [1.0, 0.2, 0.5, 0.0, 0.0]   # q0, q1, qd0, qd1; nothing pending
    with pytest.raises(Exception):
        LegPlant(q0=[1.0, 2.0, 3.0])


@pytest.mark.parametrize("leg", LEGS)
def test_block_starts_on_the_q_init_qd_init_inputs(leg):
    b = LegPlant(leg=leg, dt=1e-4, start="reference")
    b.setup()
    assert b.state[4] == 1.0                                # pending until the first outputs
    tau, F = np.array([0.5, -0.2]), np.array([3.0, -20.0])
    qi, qdi = np.array([1.1, 0.3]), np.array([0.2, -0.4])
    q, qd = b.outputs(0.0, tau, F, qi, qdi)
    assert np.array_equal(q, qi) and np.array_equal(qd, qdi) and b.state[4] == 0.0
    b.update(0.0, tau, F, qi, qdi)
    expect = rk4_step(plant_constants(leg, L0), (*qi, *qdi), tau, F, 1e-4)
    q, qd = b.outputs(1e-4, tau, F, qi + 1.0, qdi + 1.0)    # read at t = 0 only
    assert np.array_equal(np.concatenate([q, qd]), expect)


def _leg_chain(leg, case):
    """Trajectory -> IK -> inverse dynamics -> plant (started on the reference), the hip
    force on the plant's posture and back into it, FK of the plant: every block of
    blocks/leg/{trajectory,kinematics,dynamics,force,plant}.py."""
    from legcosim.blocks.leg.dynamics import InverseDynamics
    from legcosim.blocks.leg.force import HipForce
    from legcosim.blocks.leg.kinematics import LegFK, LegIK
    from legcosim.blocks.leg.trajectory import Trajectory
    from legcosim.runner.engine.master import System

    s = System(step=1e-4)
    s.add("ref", Trajectory(case=case, T=0.5))
    s.add("ik", LegIK(leg=leg))
    s.add("id", InverseDynamics(leg=leg))
    s.add("plant", LegPlant(leg=leg, start="reference", n_sub=2, damping=0.05))
    s.add("force", HipForce(F=30.0, t_on=0.05))
    s.add("fk", LegFK(leg=leg))
    ports = ("p", "v", "a") if leg == "stance" else ("ps", "vs", "as_")
    for src, dst in zip(ports, ("p", "v", "a")):
        s.connect(f"ref.{src}", f"ik.{dst}")
    for x in ("q", "qd", "qdd"):
        s.connect(f"ik.{x}", f"id.{x}")
    s.connect("id.tau", "plant.tau")
    s.connect("ik.q", "plant.q_init")
    s.connect("ik.qd", "plant.qd_init")
    s.connect("plant.q", "force.q")
    s.connect("force.F", "plant.F")
    s.connect("plant.q", "fk.q")
    s.connect("plant.qd", "fk.qd")
    return s


@pytest.mark.parametrize("leg", LEGS)
@pytest.mark.parametrize("case", (1, 2))
def test_leg_chain_compiled_equals_interpreted_bit_for_bit(leg, case):
    from legcosim.runner.engine import jit

    assert jit.available()  # numba is a dependency: the compiled engine is always there
    a = _leg_chain(leg, case).run(t_end=0.2, engine="python")
    c = _leg_chain(leg, case).run(t_end=0.2, engine="compiled")
    assert a.ok and c.ok and c.info["interpreted"] == {}   # every block compiled
    assert a.columns == c.columns
    assert np.array_equal(a.table.view(np.int64), c.table.view(np.int64))
    col = {n: i for i, n in enumerate(c.columns)}
    T = c.table
    q = T[:, [col["plant.q[0]"], col["plant.q[1]"]]]
    # the plant started on the reference; the FK of its posture is the block's output
    q0, _ = initial_state(case, leg, T=0.5)
    assert np.array_equal(q[0], q0)
    k = len(T) // 2
    assert [T[k, col["fk.p[0]"]], T[k, col["fk.p[1]"]]] == pytest.approx(K.fk(leg, q[k]),
                                                                         abs=1e-15)
    assert np.ptp(q[:, 0]) > 1e-3                           # it moved
