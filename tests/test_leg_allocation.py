"""Muscle torque allocation against independent optimisation, and Table 4.3; the block's
kernel (one function over p and s for every config) compiled, bit for bit the interpreted
run and the block's own outputs, and the QP's scratch in s carrying nothing between calls."""
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import minimize

from legcosim.blocks.base import Block, BlockError, Port
from legcosim.blocks.kernel import Kernel, KernelBlock
from legcosim.blocks.leg import allocation as Al
from legcosim.blocks.leg.allocation import Allocation
from legcosim.blocks.leg.qp import qp_workspace
from legcosim.runner.engine import jit
from legcosim.runner.engine.master import System

RNG = np.random.default_rng(5)
A = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])   # tau = A T, T = [fixed mono, knee mono, bi]


def kkt(tau, M):
    """min sum (T_i/M_i)^2 s.t. A T = tau, by solving the KKT system."""
    H = np.diag(2.0 / np.asarray(M) ** 2)
    K = np.block([[H, A.T], [A, np.zeros((2, 2))]])
    return scipy.linalg.solve(K, np.concatenate([np.zeros(3), tau]))[:3]


def test_2norm_allocation_is_the_kkt_optimum():
    for _ in range(200):
        tau = RNG.uniform(-20, 20, 2)
        M = RNG.uniform(0.5, 10, 3)
        T = Al.allocate_2norm(tau, M)
        assert T == pytest.approx(kkt(tau, M), rel=1e-9, abs=1e-9)
        assert A @ T == pytest.approx(tau, abs=1e-12)
        assert Al.allocation_matrix(M) @ tau == pytest.approx(T, abs=1e-12)


def test_2norm_allocation_against_slsqp():
    for _ in range(5):
        tau = RNG.uniform(-20, 20, 2)
        M = RNG.uniform(0.5, 10, 3)
        res = minimize(lambda T: np.sum((T / M) ** 2), np.zeros(3), method="SLSQP",
                       constraints={"type": "eq", "fun": lambda T: A @ T - tau},
                       options={"ftol": 1e-15, "maxiter": 200})
        assert Al.allocate_2norm(tau, M) == pytest.approx(res.x, abs=1e-6)


def test_printed_eq_3_19_to_3_21_swap_tau2_and_tau3():
    # stance: tau = [tau3, tau2], T = [T4, T2, T5], maxima M4, M2, M5
    tau3, tau2 = 4.0, -1.5
    M4, M2, M5 = 2.0, 3.0, 5.0
    T4, T2, T5 = Al.allocate_2norm((tau3, tau2), (M4, M2, M5))

    def printed(t2, t3):   # Eq. 3.19-3.21 as printed
        S = M2**2 * M5**2 + M2**2 * M4**2 + M4**2 * M5**2
        return ((((t3 - t2) * M2**2 * M5**2 + t3 * M2**2 * M4**2) / S),
                ((t2 * M2**2 * M4**2 + (t2 - t3) * M4**2 * M5**2) / S),
                ((t3 * M4**2 * M5**2 + t2 * M2**2 * M5**2) / S))

    p2, p4, p5 = printed(tau2, tau3)
    assert abs(p2 + p5 - tau2) > 1e-3                  # as printed: T2 + T5 != tau2
    s2, s4, s5 = printed(tau3, tau2)                   # with tau2 <-> tau3 swapped
    assert (s2, s4, s5) == pytest.approx((T2, T4, T5), abs=1e-12)


def test_equal_maxima_is_eq_3_22_and_3_25():
    for _ in range(20):
        tau = RNG.uniform(-20, 20, 2)
        m = RNG.uniform(0.5, 10)
        T = Al.allocate_2norm(tau, (m, m, m))
        tau3, tau2 = tau
        assert T == pytest.approx([2 / 3 * tau3 - 1 / 3 * tau2, -1 / 3 * tau3 + 2 / 3 * tau2,
                                   1 / 3 * tau3 + 1 / 3 * tau2], abs=1e-12)
        assert Al.allocate_equal(tau) == pytest.approx(T, abs=1e-12)
        T2, T4, T5 = Al.allocate_legon(tau3, tau2)
        assert (T4, T2, T5) == pytest.approx(tuple(T), abs=1e-12)
        T1, T2s, T3 = Al.allocate_legoff(*tau)      # Eq. 3.25 with tau = [tau1, tau2]
        assert (T1, T2s, T3) == pytest.approx(tuple(T), abs=1e-12)
        assert sum(T) == pytest.approx(2 / 3 * (tau[0] + tau[1]))   # Eq. 4.6


def test_unilateral_correction_keeps_joint_torques_and_is_optimal():
    for i in range(40):
        tau = RNG.uniform(-20, 20, 2)
        M = RNG.uniform(0.5, 10, 3)
        T = Al.unilateral(Al.allocate_2norm(tau, M))
        assert A @ T == pytest.approx(tau, abs=1e-12)
        assert T[2] >= 0
        if i < 8:   # the optimum with the bound T_bi >= 0
            res = minimize(lambda x: np.sum((x / M) ** 2), np.zeros(3), method="SLSQP",
                           bounds=[(None, None), (None, None), (0, None)],
                           constraints={"type": "eq", "fun": lambda x: A @ x - tau},
                           options={"ftol": 1e-15, "maxiter": 200})
            assert T == pytest.approx(res.x, abs=1e-6)


def test_saturation():
    M = np.array([1.0, 2.0, 3.0])
    assert Al.saturate([5, -5, -5], M) == pytest.approx([1, -2, -3])
    assert Al.saturate([5, -5, -5], M, unilateral_bi=True) == pytest.approx([1, -2, 0])
    assert Al.saturate([0.5, 1.5, 2.5], M) == pytest.approx([0.5, 1.5, 2.5])


@pytest.mark.parametrize("tau_max", (1.0, 7.5))
def test_table_4_3(tau_max):
    t = Al.table_4_3(tau_max)
    a, b = t["a"], t["b"]
    # 4.3a: same total actuator torque 2 tau_max
    assert a["conventional"]["max_joint_torque"] == pytest.approx(tau_max, rel=1e-12)
    assert a["mono-mono"]["max_joint_torque"] == pytest.approx(tau_max, rel=1e-12)
    assert a["mono-bi"]["max_joint_torque"] == pytest.approx(4 / 3 * tau_max, rel=1e-12)
    for row in a.values():
        assert row["total_actuator_torque"] == pytest.approx(2 * tau_max, rel=1e-12)
    # 4.3b: same maximum joint torque tau_max
    assert b["conventional"]["total_actuator_torque"] == pytest.approx(2 * tau_max, rel=1e-12)
    assert b["mono-mono"]["total_actuator_torque"] == pytest.approx(2 * tau_max, rel=1e-12)
    assert b["mono-bi"]["total_actuator_torque"] == pytest.approx(1.5 * tau_max, rel=1e-12)
    # the 2-norm allocation followed by saturation reaches only tau_max (needs 2 tau_max)
    assert a["mono-bi"]["max_joint_torque_2norm"] == pytest.approx(tau_max, rel=1e-12)
    assert b["mono-bi"]["total_actuator_torque_2norm"] == pytest.approx(2 * tau_max, rel=1e-12)


def test_table_corner_is_reachable():
    # the mono-bi corner (4/3, 4/3) with each actuator at 2/3: T = (2/3, 2/3, 2/3)
    m = 2 / 3
    T = np.array([m, m, m])
    assert A @ T == pytest.approx([4 / 3, 4 / 3])
    assert Al.max_equal_joint_torque(A, [m, m, m]) == pytest.approx(4 / 3, rel=1e-12)


def test_block_mono_bi_stance_and_swing():
    M = [3.0, 4.0, 5.0]
    st = Allocation(leg="stance", config="mono_bi", T_max=M)
    sw = Allocation(leg="swing", config="mono_bi", T_max=M, saturate=False)
    st.setup()
    sw.setup()
    assert st.unilateral_bi is True and sw.unilateral_bi is False
    assert st.widths([2])[1] == [3]
    for _ in range(50):
        tau = RNG.uniform(-10, 10, 2)
        (T,) = st.outputs(0.0, tau)
        assert T == pytest.approx(Al.allocate(tau, M, "mono_bi", True, True), abs=1e-12)
        assert np.all(np.abs(T) <= np.array(M) + 1e-15) and T[2] >= 0
        (T,) = sw.outputs(0.0, tau)
        assert T == pytest.approx(Al.allocate_2norm(tau, M), abs=1e-12)


def test_block_conventional_and_mono_only():
    conv = Allocation(config="conventional", T_max=[2.0, 3.0])
    mono = Allocation(config="mono_only", T_max=[2.0, 3.0, 9.0])
    conv.setup()
    mono.setup()
    assert conv.widths([2])[1] == [2]
    assert conv.outputs(0.0, np.array([5.0, -5.0]))[0] == pytest.approx([2.0, -3.0])
    assert conv.outputs(0.0, np.array([1.0, -1.0]))[0] == pytest.approx([1.0, -1.0])
    assert mono.outputs(0.0, np.array([5.0, -1.0]))[0] == pytest.approx([2.0, -1.0, 0.0])
    with pytest.raises(BlockError):
        Allocation(config="mono_bi", T_max=[1.0, 2.0])
    with pytest.raises(BlockError):
        Allocation(config="conventional")


# --- the kernel (allocation_outputs over p and s) -------------------------------------------

def table_outputs(p, s, u, y, t):
    """Row k = round(t / dt) of the table in p[1:] (p[0] = 1/dt), len(y) values a row."""
    k = int(t * p[0] + 0.5)
    w = len(y)
    for i in range(w):
        y[i] = p[1 + k * w + i]


class Table(KernelBlock, Block):
    """A source replaying rows of (tau, tau_par): a kernel of its own, so the diagram below is
    compiled whole."""

    type_name = "table"
    kind = "source"
    out_ports = (Port("tau", 2), Port("tau_par", 2))
    KERNEL = Kernel(table_outputs)

    def __init__(self, rows, dt):
        super().__init__("src", dt)
        self.rows = np.asarray(rows, float)

    def pack(self):
        return [1.0 / self.dt] + [float(v) for v in self.rows.ravel()], []


#: every config with its variants (saturate, unilateral_bi, the hip pair, T_max sizes)
SAT = (True, False)
KERNEL_CONFIGS = (
    [dict(config="conventional", T_max=[2.0, 3.0], saturate=s) for s in SAT]
    + [dict(config=c, leg=leg, T_max=M, saturate=s, unilateral_bi=uni)
       for c in ("mono_bi", "qp") for leg in ("stance", "swing") for uni in (True, False)
       for M in ([3.0, 4.0, 5.0], [0.7, 3.1, 1.9]) for s in SAT]
    + [dict(config="mono_only", leg=leg, T_max=M, saturate=s) for leg in ("stance", "swing")
       for M in ([2.0, 3.0], [2.0, 3.0, 9.0]) for s in SAT]
    + [dict(config=c, leg="stance", hip_pair=True, T_max=M, saturate=s, unilateral_bi=uni)
       for c in ("mono_bi", "mono_only", "qp") for uni in (True, False) for s in SAT
       for M in ([3.0, 1.5, 2.0, 1.8, 2.2], [0.6, 2.7, 1.1, 2.9, 0.8])])


def _demands(M, n=200, seed=0):
    """Joint torques 0.3 to 5 times the maxima (inside, saturated and out of reach), every
    7th with a biarticular muscle pulling the wrong way, and F_parallel's torques."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        tau = rng.normal(0.0, [0.3, 1.0, 2.0, 5.0][k % 4] * np.mean(M), 2)
        if k % 7 == 0:
            tau[1] = -tau[0]
        rows.append([tau[0], tau[1], 0.0 if k % 3 else rng.normal(0.0, 0.3),
                     rng.normal(0.0, np.mean(M))])
    return np.array(rows)


def test_kernel_layout():
    """One outputs function for every config; p has its fixed layout, s is the QP's scratch
    (empty for the other configs)."""
    for kw in KERNEL_CONFIGS:
        b = Allocation(**kw)
        b.setup()
        assert b.kernel() is Allocation.KERNEL and b.kernel().update is None
        p, s = b.arrays()
        assert p.size == Al.P_SIZE and p[Al.CFG] == Al.CONFIGS.index(kw["config"])
        assert list(p[Al.MX:Al.MX + len(kw["T_max"])]) == kw["T_max"]
        n = len(kw["T_max"])
        m = 3 if kw.get("hip_pair") else 2
        assert s.size == (n + m + qp_workspace(n, m) if kw["config"] == "qp" else 0)


def test_qp_scratch_carries_nothing_between_calls():
    """The solver writes its scratch (s) before it reads it: garbage left in s does not
    change a result, bit for bit."""
    rng = np.random.default_rng(2)
    for kw in KERNEL_CONFIGS:
        if kw["config"] != "qp":
            continue
        b = Allocation(**kw)
        b.setup()
        fresh = Allocation(**kw)
        for row in _demands(kw["T_max"], n=60):
            b.state[:] = rng.choice([np.nan, np.inf, -1e300, 7.0, 2.0], b.state.size)
            fresh.setup()
            u = (row[:2], row[2:]) if kw.get("hip_pair") else (row[:2],)
            (T,) = b.outputs(0.0, *u)
            (F,) = fresh.outputs(0.0, *u)
            assert np.array_equal(T.view(np.int64), F.view(np.int64)), kw


@pytest.mark.skipif(not jit.available(), reason="numba is a dependency")
def test_every_config_compiled_equals_interpreted_bit_for_bit():
    """Each config in a diagram: the compiled kernel (no block left to Python) gives the
    interpreted run's traces, and both the block's own outputs, to the bit."""
    dt = 1e-3
    for kw in KERNEL_CONFIGS:
        rows = _demands(kw["T_max"])

        def build():
            s = System(step=dt)
            s.add("src", Table(rows, dt))
            s.add("alloc", Allocation(**kw))
            s.connect("src.tau", "alloc.tau")
            if kw.get("hip_pair"):
                s.connect("src.tau_par", "alloc.tau_par")
            return s

        t_end = (len(rows) - 1) * dt
        a = build().run(t_end=t_end, engine="python", log=["alloc.T"])
        c = build().run(t_end=t_end, engine="compiled", log=["alloc.T"])
        assert a.ok and c.ok and c.info["engine"] == "compiled" and c.info["interpreted"] == {}
        x, y = a.traces.to_numpy(), c.traces.to_numpy()
        assert np.array_equal(x.view(np.int64), y.view(np.int64)), kw
        b = Allocation(**kw)
        b.setup()
        own = np.array([b.outputs(0.0, r[:2], r[2:])[0] if kw.get("hip_pair") else
                        b.outputs(0.0, r[:2])[0] for r in rows])
        assert np.array_equal(own.view(np.int64), x[:, 1:].view(np.int64)), kw
