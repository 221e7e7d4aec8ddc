"""muscle_reference / muscle_force: the round trip T -> tensions -> wire references -> joint
torques (Eq. 3.1-3.3, 3.35-3.46), passive stiffness, biarticular coupling, virtual work, and
the wires driven by dc_motor blocks."""
import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from scipy.integrate import solve_ivp

from legcosim.blocks.base import Block, Param, Port
from legcosim.blocks.kernel import Kernel, KernelBlock
from legcosim.blocks.leg.motor import DCMotor
from legcosim.blocks.leg.muscle import MuscleForce, MuscleReference, wire_layout, wire_positions

DT = 1e-4
RJ, K, B = 0.03, 2.0e5, 3.0e3

# Moment-arm signs written out independently of the module (extensor pulls toward +q):
# rows = wires, columns = [fixed joint, knee]
ARMS = {
    ("stance", True): [[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1]],        # e4 f4 e2 f2 e5
    ("stance", False): [[1, 0], [-1, 0], [0, 1], [0, -1]],
    ("swing", True): [[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [-1, -1]],  # e1 f1 e2 f2 e3 f3
    ("swing", False): [[1, 0], [-1, 0], [0, 1], [0, -1]],
}


def pair(leg="stance", bi=True, **kw):
    ref = MuscleReference(dt=DT, leg=leg, bi=bi, **kw)
    frc = MuscleForce(dt=DT, leg=leg, bi=bi, **{k: v for k, v in kw.items()
                                                 if k not in ("m", "f_pre", "steady_start")})
    ref.setup()
    frc.setup()
    return ref, frc


def joint_torques(T):
    """Eq. 3.2/3.3 (3.18): tau = [T0 + T2, T1 + T2]."""
    return np.array([T[0] + T[2], T[1] + T[2]])


def test_layout_and_eq_3_1():
    names, S, _, _ = wire_layout("stance")
    assert names == ("e4", "f4", "e2", "f2", "e5")
    assert np.array_equal(S, ARMS[("stance", True)])
    names, S, _, _ = wire_layout("swing")
    assert names == ("e1", "f1", "e2", "f2", "e3", "f3")
    assert np.array_equal(S, ARMS[("swing", True)])
    # tau = sum a_w f_w is Eq. 3.1 summed per joint: T4 = (e4 - f4) r_j, T5 = e5 r_j, ...
    _, frc = pair("stance", K=K, B=0.0, q_zero=[0.0, 0.0])
    e4, f4, e2, f2, e5 = 30.0, 5.0, 2.0, 40.0, 10.0
    x = np.array([e4, f4, e2, f2, e5]) / K
    f, tau, load = frc.outputs(0.0, x, np.zeros(5), np.zeros(2), np.zeros(2))
    assert np.allclose(f, [e4, f4, e2, f2, e5], rtol=1e-12)
    T4, T2, T5 = (e4 - f4) * RJ, (e2 - f2) * RJ, e5 * RJ
    assert np.allclose(tau, [T4 + T5, T2 + T5], rtol=1e-12)
    assert np.array_equal(load, -f)


@settings(max_examples=60, deadline=None)
@given(leg=st.sampled_from(["stance", "swing"]), bi=st.booleans(),
       T=st.lists(st.floats(-8.0, 8.0), min_size=3, max_size=3),
       q=st.lists(st.floats(0.1, 2.0), min_size=2, max_size=2),
       f_pre=st.sampled_from([0.0, 5.0, 20.0]), es=st.sampled_from([1, -1]))
def test_static_round_trip_reproduces_the_allocation_torques(leg, bi, T, q, f_pre, es):
    T = np.array(T)
    q = np.array(q)
    qz = [1.4, 0.2]
    ref, frc = pair(leg, bi, r_j=RJ, K=K, B=B, f_pre=f_pre, q_zero=qz, extensor_sign=es)
    for _ in range(5):  # constant inputs: the filter stays at its fixed point dx = f_ref/K
        x_ref, v_ref, f_ref = ref.outputs(0.0, T, q, np.zeros(2))
        ref.update(0.0, T, q, np.zeros(2))
    f, tau, load = frc.outputs(0.0, x_ref, v_ref, q, np.zeros(2))
    # without the biarticular wire its torque is carried by the monoarticular ones (3.23 fold)
    expected = joint_torques(T)
    assert np.allclose(tau, expected, rtol=1e-9, atol=1e-9)
    assert np.allclose(f, f_ref, rtol=1e-9, atol=1e-9)
    assert np.all(f >= 0.0) and np.all(f_ref >= f_pre - 1e-12)
    # the antagonist of each pair carries just the pretension (one wire of a pair pulls)
    n = len(f)
    for w in range(0, n - (n % 2), 2):
        assert min(f_ref[w], f_ref[w + 1]) == pytest.approx(f_pre, abs=1e-9)


def test_unilateral_e5_never_pushes_and_keeps_the_joint_torques():
    ref, frc = pair("stance", r_j=RJ, K=K, B=B, f_pre=0.0)
    T = np.array([1.0, -2.0, -1.5])  # a negative T5 that e5 cannot produce
    q = np.array([1.5, 0.2])
    x_ref, v_ref, f_ref = ref.outputs(0.0, T, q, np.zeros(2))
    assert f_ref[4] == 0.0
    _, tau, _ = frc.outputs(0.0, x_ref, v_ref, q, np.zeros(2))
    assert np.allclose(tau, joint_torques(T), atol=1e-12)


def test_reference_filter_is_the_exact_solution_of_eq_3_44():
    m = 0.5
    ref = MuscleReference(dt=DT, leg="swing", r_j=RJ, K=K, B=B, m=m, f_pre=0.0,
                          steady_start=False)
    ref.setup()
    T = np.array([0.9, -0.6, 0.3])
    q = np.zeros(2)
    n = 400
    xs = []
    for k in range(n + 1):
        x, v, f_ref = ref.outputs(k * DT, T, q, np.zeros(2))
        xs.append((x.copy(), v.copy()))
        ref.update(k * DT, T, q, np.zeros(2))
    t = np.arange(n + 1) * DT
    for w in range(6):
        fw = f_ref[w]
        sol = solve_ivp(lambda t, z: [z[1], (fw - K * z[0] - B * z[1]) / m], (0, t[-1]),
                        [0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-15, method="RK45")
        dx = np.array([xx[0][w] for xx in xs])
        dxd = np.array([xx[1][w] for xx in xs])
        assert np.max(np.abs(dx - sol.y[0])) < 1e-7 * max(fw / K, 1e-12) + 1e-15
        assert np.max(np.abs(dxd - sol.y[1])) < 1e-6 * max(np.max(np.abs(sol.y[1])), 1e-12)
    # the filter ends at the static stretch: the wire force K dx + B dx' tends to f_ref
    ref2 = MuscleReference(dt=DT, leg="swing", r_j=RJ, K=K, B=B, m=m, f_pre=0.0,
                           steady_start=False)
    ref2.setup()
    for k in range(3000):
        ref2.update(k * DT, T, q, np.zeros(2))
    x, v, f_ref = ref2.outputs(0.0, T, q, np.zeros(2))
    assert np.allclose(K * x + B * v, f_ref, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("leg,bi,Smat", [
    ("stance", True, [[3, 1], [1, 3]]),   # e4 f4 e5 | e2 f2 e5 ; e5 couples
    ("stance", False, [[2, 0], [0, 2]]),
    ("swing", True, [[4, 2], [2, 4]]),    # e1 f1 e3 f3 | e2 f2 e3 f3 ; e3, f3 couple
    ("swing", False, [[2, 0], [0, 2]]),
])
def test_passive_joint_stiffness_and_damping_are_sum_K_rj2_of_the_engaged_wires(leg, bi, Smat):
    # all wires engaged (pretension), motors holding the reference positions
    ref, frc = pair(leg, bi, r_j=RJ, K=K, B=B, f_pre=20.0)
    T = np.array([0.2, -0.1, 0.15])
    q0 = np.array([1.45, 0.25])
    x, v, _ = ref.outputs(0.0, T, q0, np.zeros(2))
    h = 1e-6

    def tau(q, qd):
        return frc.outputs(0.0, x, v, q, qd)[1]

    Kq = np.zeros((2, 2))
    Bq = np.zeros((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        Kq[:, j] = -(tau(q0 + e, np.zeros(2)) - tau(q0 - e, np.zeros(2))) / (2 * h)
        Bq[:, j] = -(tau(q0, e) - tau(q0, -e)) / (2 * h)
    # independent count: every engaged wire adds K r_j^2 s s^T
    S = np.array(ARMS[(leg, bi)], float)
    assert np.allclose(Kq, K * RJ**2 * S.T @ S, rtol=1e-6)
    assert np.allclose(Kq, K * RJ**2 * np.array(Smat, float), rtol=1e-6)
    assert np.allclose(Bq, B * RJ**2 * np.array(Smat, float), rtol=1e-6)
    assert np.all(np.linalg.eigvalsh(Kq) > 0)  # restoring in every direction


@pytest.mark.parametrize("leg,with_bi", [("stance", [1, 3]), ("swing", [2, 4])])
def test_biarticular_wire_couples_a_knee_deflection_into_the_fixed_joint(leg, with_bi):
    # no pretension: the antagonists sit exactly at the slack edge (dx = 0)
    dq = 1e-3  # r_j dq = 0.03 mm, less than the stretch of any pulling wire below
    T = np.array([1.0, 0.5, 0.8])
    q0 = np.array([1.5, 0.17])
    res = {}
    for bi in (True, False):
        ref, frc = pair(leg, bi, r_j=RJ, K=K, B=B, f_pre=0.0)
        x, v, f_ref = ref.outputs(0.0, T, q0, np.zeros(2))
        assert np.all((f_ref == 0.0) | (f_ref / K > RJ * dq))
        t0 = frc.outputs(0.0, x, v, q0, np.zeros(2))[1]
        t1 = frc.outputs(0.0, x, v, q0 + [0.0, dq], np.zeros(2))[1]
        res[bi] = (t1 - t0) / (-K * RJ**2 * dq)
    # without the biarticular wire the fixed joint (ankle/hip) does not feel the knee at all
    assert np.allclose(res[False], [0.0, 2.0], rtol=1e-9, atol=0)
    # with it, a knee flexion unloads the pulling biarticular wire by K r_j dq (and, in the
    # swing leg, stretches its slack antagonist f3 by as much): the fixed joint's torque
    # changes with the knee, the self-stability coupling of Sec. 4.3.2
    assert np.allclose(res[True], with_bi, rtol=1e-9, atol=0)


@settings(max_examples=30, deadline=None)
@given(leg=st.sampled_from(["stance", "swing"]),
       x=st.lists(st.floats(-2e-3, 2e-3), min_size=6, max_size=6),
       q=st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2))
def test_torques_and_motor_loads_are_gradients_of_the_elastic_energy(leg, x, q):
    S = np.array(ARMS[(leg, True)], float)
    n = S.shape[0]
    x = np.array(x[:n])
    q = np.array(q)
    assume(np.all(np.abs(x - RJ * S @ q) > 1e-6))  # away from the slack kinks
    _, frc = pair(leg, True, r_j=RJ, K=K, B=0.0)

    def U(x, q):
        dx = x - RJ * S @ q
        return 0.5 * K * np.sum(np.maximum(dx, 0.0) ** 2)

    f, tau, load = frc.outputs(0.0, x, np.zeros(n), q, np.zeros(2))
    h = 1e-8
    gq = [(U(x, q + h * e) - U(x, q - h * e)) / (2 * h) for e in np.eye(2)]
    gx = [(U(x + h * e, q) - U(x - h * e, q)) / (2 * h) for e in np.eye(n)]
    assert np.allclose(tau, -np.array(gq), rtol=1e-5, atol=1e-6)
    assert np.allclose(load, -np.array(gx), rtol=1e-5, atol=1e-6)


def test_motors_hold_the_wire_references_and_deliver_the_allocation_torques():
    """Five dc_motor blocks (1 mm/rad wire drives) wind the stance wires against their
    tensions with the joints locked at q_ref; after a step of T the joint torques settle on
    the allocation's, and each motor pulls with Kt i = ratio f."""
    ratio, Kt = 1e-3, 0.0302
    q = np.array([1.5, 0.17])
    qz = q.copy()
    ref, frc = pair("stance", True, r_j=RJ, K=K, B=B, f_pre=5.0, q_zero=qz)
    T_a = np.array([2.0, -0.5, 1.0])
    T_b = np.array([3.0, 0.8, 0.4])
    x0 = wire_positions("stance", q, ref.tensions(T_a) / K, r_j=RJ, q_zero=qz)
    motors = []
    for w in range(5):
        mt = DCMotor(dt=DT, ratio=ratio, x0=float(x0[w]))
        mt.setup()
        motors.append(mt)
    zero2 = np.zeros(2)
    for k in range(2500):
        T = T_a if k < 500 else T_b
        ys = [mt.outputs(k * DT) for mt in motors]
        x = np.array([y[0] for y in ys])
        v = np.array([y[1] for y in ys])
        x_ref, v_ref, f_ref = ref.outputs(k * DT, T, q, zero2)
        f, tau, load = frc.outputs(k * DT, x, v, q, zero2)
        if k == 499:
            assert np.allclose(tau, joint_torques(T_a), rtol=1e-6)
        ref.update(k * DT, T, q, zero2)
        for w, mt in enumerate(motors):
            mt.update(k * DT, float(x_ref[w]), float(load[w]))
        assert max(abs(y[2]) for y in ys) <= 5.0 + 1e-9
    assert np.allclose(tau, joint_torques(T_b), rtol=1e-6)
    assert np.allclose(f, f_ref, rtol=1e-6)
    i = np.array([y[2] for y in ys])
    assert np.allclose(Kt * i, ratio * f, rtol=1e-4)   # the motors pull (i > 0)
    tau_hat = np.array([y[4] for y in ys])
    assert np.allclose(tau_hat, -ratio * f, rtol=1e-4)  # the observer sees the wire tension


# -- the kernels: one function per block type, compiled == interpreted bit for bit ----------

def _table_outputs(p, s, u, y, t):
    """Row round(t / step) of the table in p = [width, step, rows...]."""
    n = int(p[0])
    k = int(t / p[1] + 0.5)
    for e in range(n):
        y[e] = p[2 + k * n + e]


class _Table(KernelBlock, Block):
    """A source of random rows (a kernel block of the test's own): ``n`` wide, from ``seed``;
    every ninth row is made negative (negative torques, slack wires)."""

    type_name = "test_random_table"
    kind = "source"
    out_ports = (Port("y", "n"),)
    params = (Param("n", 1, kind="int"), Param("seed", 0, kind="int"), Param("scale", 1.0),
              Param("mean", 0.0))
    KERNEL = Kernel(outputs=_table_outputs)

    def pack(self):
        rng = np.random.default_rng(self.seed)
        tab = self.mean + self.scale * rng.standard_normal((402, self.n))
        tab[::9] = self.mean - np.abs(tab[::9])
        return [float(self.n), DT] + tab.reshape(-1).tolist(), []


def _table(n, seed, scale=1.0, mean=0.0):
    return _Table(n=n, seed=seed, scale=scale, mean=mean)


def _ref_configs():
    for leg, bi, hip in (("stance", True, False), ("stance", False, False),
                         ("swing", True, False), ("swing", False, False),
                         ("stance", True, True), ("stance", False, True)):
        for es in (1, -1):
            for steady in (True, False):
                for cc in (False, True):
                    yield dict(leg=leg, bi=bi, hip=hip, extensor_sign=es,
                               steady_start=steady), cc


def _force_configs():
    for leg, bi, hip in (("stance", True, False), ("stance", False, False),
                         ("swing", True, False), ("swing", False, False),
                         ("stance", True, True), ("stance", False, True)):
        for Bw in (B, 0.0):
            for es in (1, -1):
                yield dict(leg=leg, bi=bi, hip=hip, B=Bw, extensor_sign=es)


def _both_engines(build, t_end=0.04):
    from legcosim.runner.engine import jit

    assert jit.available()  # numba is a dependency: the compiled engine is always there
    a = build().run(t_end=t_end, engine="python")
    c = build().run(t_end=t_end, engine="compiled")
    assert a.ok and c.ok, (a.reason, c.reason)
    assert c.info["engine"] == "compiled" and c.info["interpreted"] == {}
    x, y = a.traces.to_numpy(), c.traces.to_numpy()
    assert list(a.traces.columns) == list(c.traces.columns) and x.shape == y.shape
    assert np.array_equal(x.view(np.int64), y.view(np.int64))
    return c


def test_reference_kernels_compiled_equal_interpreted_for_every_configuration():
    from legcosim.blocks.leg.cocontraction import CoContractedReference
    from legcosim.runner.engine.master import System

    for i, (cfg, cc) in enumerate(_ref_configs()):
        def build():
            s = System(step=DT)
            s.add("T", _table(5 if cfg["hip"] else 3, 10 * i, 3.0))
            s.add("q", _table(2, 10 * i + 1, 0.5, 0.4))
            s.add("qd", _table(2, 10 * i + 2, 2.0))
            s.add("m", (CoContractedReference if cc else MuscleReference)(
                q_zero=[0.3, -0.1], **cfg))
            for src, dst in (("T", "T"), ("q", "q_ref"), ("qd", "qd_ref")):
                s.connect(f"{src}.y", f"m.{dst}")
            if cc:
                s.add("c", _table(1, 10 * i + 3, 10.0, 3.0))
                s.connect("c.y", "m.c")
            return s
        c = _both_engines(build)
        f_ref = c.traces[[k for k in c.traces.columns if k.startswith("m.f_ref")]].to_numpy()
        assert f_ref.min() >= 5.0 - 1e-12       # no wire pushes, every one keeps f_pre


def test_force_kernels_compiled_equal_interpreted_for_every_configuration():
    from legcosim.runner.engine.master import System

    for i, cfg in enumerate(_force_configs()):
        n = len(wire_layout(cfg["leg"], cfg["bi"], hip=cfg["hip"])[0])

        def build():
            s = System(step=DT)
            s.add("x", _table(n, 10 * i, 4e-4, 2e-4))
            s.add("v", _table(n, 10 * i + 1, 0.01))
            s.add("q", _table(2, 10 * i + 2, 0.01))
            s.add("qd", _table(2, 10 * i + 3, 0.5))
            s.add("m", MuscleForce(**cfg))
            for p in ("x", "v", "q", "qd"):
                s.connect(f"{p}.y", f"m.{p}")
            return s
        c = _both_engines(build)
        f = c.traces[[k for k in c.traces.columns if k.startswith("m.f[")]].to_numpy()
        assert (f == 0.0).any() and (f > 0.0).any()      # slack and pulling wires both ran
        if cfg["hip"]:   # the pelvis balance held at every tick
            hb = np.array([1.0, -1.0, 1.0, -1.0])
            assert np.abs(f[:, -4:] @ hb).max() <= 1e-9 * np.abs(f[:, -4:]).sum(axis=1).max()


def test_drive_kernels_compiled_equal_interpreted_and_follow_their_equations():
    from legcosim.blocks.leg.drive import DriveForce, DriveReference
    from legcosim.runner.engine.master import System

    def build():
        s = System(step=DT)
        for i, p in enumerate(("a", "b", "c", "d", "e", "g")):
            s.add(p, _table(2, 300 + i, 2.0))
        s.add("dr", DriveReference(k_g=3.3e3))
        s.add("df", DriveForce(k_g=7.7e3, b_g=1.3))
        s.connect("a.y", "dr.T")
        s.connect("b.y", "dr.q_ref")
        for p, q in zip(("c", "d", "e", "g"), ("x", "xd", "q", "qd")):
            s.connect(f"{p}.y", f"df.{q}")
        return s
    c = _both_engines(build)
    tr = c.traces
    for e in range(2):
        col = lambda n: tr[f"{n}.y[{e}]"].to_numpy()   # noqa: E731
        assert np.array_equal(tr[f"dr.x_ref[{e}]"], col("b") + col("a") * (1.0 / 3.3e3))
        tau = 7.7e3 * (col("c") - col("e")) + 1.3 * (col("d") - col("g"))
        assert np.array_equal(tr[f"df.tau[{e}]"], tau)
        assert np.array_equal(tr[f"df.load[{e}]"], -tau)
