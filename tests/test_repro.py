"""The reproduction report: force polytopes (Sec. 2.4) against independent LPs and derived
containment facts, the static capacity against a brute-force check, and the report writer on
a shortened, real configuration."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from legcosim.blocks.leg import allocation as al
from legcosim.blocks.leg.kinematics import jacobian_stance
from legcosim.repro import polytope as P
from legcosim.repro import report

DEG = math.pi / 180.0
POSTURES = [(95 * DEG, 10 * DEG), (85 * DEG, 10 * DEG), (75 * DEG, 10 * DEG),
            (90 * DEG, 22.4 * DEG), (60 * DEG, 70 * DEG)]
TAU, TM = 4.3035, 2.0 / 3.0 * 4.3035


def lp_support(q, A, lo, hi, d):
    """max d.F subject to J^T F = A T, lo <= T <= hi, F free (an LP over (F, T))."""
    J = jacobian_stance(q)
    A = np.asarray(A, float)
    n = A.shape[1]
    c = -np.concatenate([d, np.zeros(n)])
    A_eq = np.hstack([J.T, -A])
    bounds = [(None, None)] * 2 + list(zip(lo, hi))
    r = linprog(c, A_eq=A_eq, b_eq=np.zeros(2), bounds=bounds, method="highs")
    assert r.success
    return -r.fun


def assert_support_is_lp(q, A, lo, hi, seed):
    """The support function of the force polygon at ``q`` equals ``lp_support`` along 12
    random directions."""
    rng = np.random.default_rng(seed)
    V = P.force_polygon(q, A, lo, hi)
    for _ in range(12):
        d = rng.normal(size=2)
        d /= np.linalg.norm(d)
        assert P.support(V, d) == pytest.approx(lp_support(q, A, lo, hi, d), rel=1e-9, abs=1e-9)


def lp_capacity(A, lo, hi, g, tau0):
    """The ideal static capacity: max F >= 0 subject to tau0 + F g = A T, lo <= T <= hi (an LP
    over (T, F))."""
    n = A.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    r = linprog(c, A_eq=np.hstack([A, -g[:, None]]), b_eq=tau0,
                bounds=list(zip(lo, hi)) + [(0, None)], method="highs")
    assert r.success
    return -r.fun


@pytest.mark.parametrize("q", POSTURES)
@pytest.mark.parametrize("config,one_way", [("conventional", False), ("mono_bi", False),
                                            ("mono_bi", True)])
def test_force_polygon_support_equals_lp(q, config, one_way):
    A, lo, hi = P.limits_box(config, TAU if config == "conventional" else TM, one_way)
    assert_support_is_lp(q, A, lo, hi, seed=1)


@pytest.mark.parametrize("q", POSTURES)
def test_conventional_polygon_is_J_inverse_transpose_of_the_box(q):
    # a parallelogram whose vertices are exactly J^-T (+-tau, +-tau)
    V = P.force_polygon(q, *P.limits_box("conventional", TAU))
    assert len(V) == 4
    J = jacobian_stance(q)
    corners = np.array([[s0 * TAU, s1 * TAU] for s0 in (1, -1) for s1 in (1, -1)])
    expect = np.linalg.solve(J.T, corners.T).T
    for v in expect:
        assert np.min(np.linalg.norm(V - v, axis=1)) < 1e-9
    # closed-form support function: tau (|(J^-1 d)_0| + |(J^-1 d)_1|)
    for ang in np.linspace(0, 2 * math.pi, 17):
        d = np.array([math.cos(ang), math.sin(ang)])
        assert P.support(V, d) == pytest.approx(TAU * np.abs(np.linalg.solve(J, d)).sum())


@pytest.mark.parametrize("q", POSTURES)
def test_mono_bi_hexagon_and_its_containment_of_the_conventional_leg(q):
    conv = P.force_polygon(q, *P.limits_box("conventional", TAU))
    hexa = P.force_polygon(q, *P.limits_box("mono_bi", TM))
    one = P.force_polygon(q, *P.limits_box("mono_bi", TM, True))
    assert len(hexa) == 6 and len(one) == 6
    # the largest scaling of the conventional set inside the hexagon is exactly 2/3 (tight
    # at the opposite-sign corners), and the hexagon fits in the conventional set x 4/3
    assert P.max_scale_inside(hexa, conv) == pytest.approx(2.0 / 3.0, rel=1e-9)
    assert P.max_scale_inside(conv, hexa) == pytest.approx(3.0 / 4.0, rel=1e-9)
    assert P.contains(hexa, 2.0 / 3.0 * conv)
    assert not P.contains(hexa, 0.67 * conv)
    assert P.contains(4.0 / 3.0 * conv, hexa)
    assert not P.contains(1.33 * conv, hexa)
    # the one-way e5 set is inside the bilateral hexagon and contains the mono box image
    assert P.contains(hexa, one)
    mono_box = P.force_polygon(q, np.eye(2), [-TM, -TM], [TM, TM])
    assert P.contains(one, mono_box)


def test_joint_torque_hexagons_have_the_derived_vertices():
    V = P.torque_polygon(*P.limits_box("mono_bi", 1.0))
    expect = {(2, 2), (0, 2), (-2, 0), (-2, -2), (0, -2), (2, 0)}
    assert {tuple(np.round(v, 12)) for v in V} == expect
    V1 = P.torque_polygon(*P.limits_box("mono_bi", 1.0, True))
    assert {tuple(np.round(v, 12)) for v in V1} == {(2, 2), (0, 2), (-1, 1), (-1, -1),
                                                     (1, -1), (2, 0)}
    # Table 4.3a from the polygon: equal joint torques reach 2 T_max = 4/3 tau_max
    assert P.ray_exit(V, [0, 0], [1, 1]) * (2 / 3) == pytest.approx(4 / 3)


def test_delivered_matches_the_allocation_block_function():
    rng = np.random.default_rng(3)
    M = np.array([TM, TM, TM])
    tau = rng.uniform(-3 * TM, 3 * TM, size=(400, 2))
    got = P.delivered(tau, "mono_bi", M, True)
    for t, g in zip(tau, got):
        T = al.allocate(t, M, "mono_bi", unilateral_bi=True, saturate_=True)
        reproduced = np.allclose(al.TABLE_CONFIGS["mono-bi"] @ T, t, atol=1e-9)
        assert g == reproduced
    # the delivered set is inside the one-way hexagon; along equal torques it reaches only
    # 3/2 T_max = tau_max (the thesis' allocation, Table 4.3a's 2-norm entry), the hexagon
    # 2 T_max; with both torques negative both are the monoarticular corner (-T_max, -T_max)
    D = P.delivered_polygon("mono_bi", M, True, n=720)
    H = P.torque_polygon(*P.limits_box("mono_bi", TM, True))
    assert P.contains(H, D, tol=1e-8)
    assert D[90] == pytest.approx([1.5 * TM, 1.5 * TM], rel=1e-9)
    assert P.ray_exit(H, [0, 0], [1, 1]) == pytest.approx(2 * TM)
    assert D[450] == pytest.approx([-TM, -TM], rel=1e-9)
    assert P.ray_exit(H, [0, 0], [-1, -1]) == pytest.approx(TM)


def test_static_capacity_against_brute_force():
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(70, 100, 30) * DEG, rng.uniform(5, 30, 30) * DEG])
    tau0 = rng.uniform(-1.0, 1.0, size=(30, 2))
    g = P.load_direction_torque(q)
    # g = J^T (0, 1)
    for qi, gi in zip(q, g):
        assert np.allclose(jacobian_stance(qi).T @ [0.0, 1.0], gi)
    for cfg, M in (("conventional", [TAU, TAU]), ("mono_bi", [TM, TM, TM])):
        cap = P.static_capacity(q, tau0, cfg, M, dF=0.01)
        for k in range(len(q)):
            # ideal: LP max F s.t. tau0 + F g = A T, T in the limits
            A, lo, hi = P.limits_box("conventional" if cfg == "conventional" else "mono_bi",
                                     M[0], cfg == "mono_bi")
            assert cap["ideal"][k] == pytest.approx(lp_capacity(A, lo, hi, g[k], tau0[k]),
                                                    abs=1e-7)
            # allocation: just below the capacity delivered, just above (within the scan) not
            Fa = cap["allocation"][k]
            if Fa >= 300.0:                      # the scan's end: no exit found
                continue
            assert P.delivered(tau0[k] + Fa * g[k], cfg, M)[0]
            assert not P.delivered(tau0[k] + (Fa + 0.011) * g[k], cfg, M)[0]
            assert Fa <= cap["ideal"][k] + 1e-6


TH = 0.4 * TM          # a hip-pair capacity M13 different from T_max, so that it shows


@pytest.mark.parametrize("q", POSTURES)
def test_hip_pair_force_polygon_support_equals_lp(q):
    # the stance leg of the diagrams: [T4, T2, T5, T3], tau = (T4 + T5, T2 + T5 + T3)
    A, lo, hi = P.limits_box("mono_bi_hip", TM, True, TH)
    assert A.shape == (2, 4) and lo[3] == -TH and hi[3] == TH and lo[2] == 0.0
    assert_support_is_lp(q, A, lo, hi, seed=11)


def test_hip_pair_sweeps_the_one_way_hexagon_along_the_knee():
    # Minkowski sum with {0} x [-M13, M13]: h(d) = h_hexagon(d) + M13 |d_knee|
    H = P.torque_polygon(*P.limits_box("mono_bi", TM, True))
    W = P.torque_polygon(*P.limits_box("mono_bi_hip", TM, True, TH))
    for ang in np.linspace(0.0, 2.0 * math.pi, 25):
        d = np.array([math.cos(ang), math.sin(ang)])
        assert P.support(W, d) == pytest.approx(P.support(H, d) + TH * abs(d[1]), abs=1e-12)
    # the ankle range is unchanged, the knee range grows by M13 each way
    assert P.ray_exit(W, [0, 0], [1, 0]) == pytest.approx(P.ray_exit(H, [0, 0], [1, 0]))
    assert P.ray_exit(W, [0, 0], [0, -1]) == pytest.approx(TM + TH)


def test_hip_pair_delivered_matches_the_allocation_block_function():
    rng = np.random.default_rng(5)
    M = np.array([TM, TM, TM, TH, 1.5 * TH])           # M13 = min(M1, M3) = TH
    A5 = np.array([[1.0, 0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 1.0, 0.0, 1.0]])
    tau = rng.uniform(-3 * TM, 3 * TM, size=(400, 2))
    tp = np.column_stack([np.zeros(400), rng.uniform(-2 * TM, 2 * TM, 400)])
    for cfg, alloc_cfg in (("mono_bi_hip", "mono_bi"), ("mono_only_hip", "mono_only")):
        got = P.delivered(tau, cfg, M, True, tau_par=tp)
        for t, p, g in zip(tau, tp, got):
            T = al.allocate(t, M, alloc_cfg, unilateral_bi=True, saturate_=True, tau_par=p)
            assert T[3] == -T[4]                          # no net torque on the pelvis
            assert g == bool(np.allclose(A5 @ T, t, atol=1e-9))
        assert 0 < got.sum() < len(got)                   # both outcomes occur


def test_hip_pair_static_capacity_against_brute_force():
    rng = np.random.default_rng(9)
    q = np.column_stack([rng.uniform(70, 100, 12) * DEG, rng.uniform(5, 30, 12) * DEG])
    tau0 = rng.uniform(-1.0, 1.0, size=(12, 2))
    M = [TM, TM, TM, TH, TH]
    g = P.load_direction_torque(q)
    gp = P.parallel_torque_per_newton(q)
    assert np.allclose(gp[:, 0], 0.0)                      # F_parallel passes the ankle
    cap = P.static_capacity(q, tau0, "mono_bi_hip", M, dF=0.01)
    A, lo, hi = P.limits_box("mono_bi_hip", TM, True, TH)
    for k in range(len(q)):
        assert cap["ideal"][k] == pytest.approx(lp_capacity(A, lo, hi, g[k], tau0[k]), abs=1e-7)
        Fa = cap["allocation"][k]
        if 0.0 < Fa < 300.0:
            for F, ok in ((Fa, True), (Fa + 0.011, False)):
                T = al.allocate(tau0[k] + F * g[k], M, "mono_bi", True, saturate_=False,
                                tau_par=F * gp[k])
                fits = abs(T[0]) <= TM + 1e-9 and abs(T[1]) <= TM + TH + 1e-9 \
                    and T[2] <= TM + 1e-9
                assert fits == ok
        assert Fa <= cap["ideal"][k] + 1e-6


@pytest.mark.parametrize("name", sorted(report.READINGS))
def test_capacity_readings_give_each_wire_motor_the_allocation_maximum(name):
    # a reading sets the allocation's maxima and the wire motors' gear together: for every
    # stance muscle the maximum the allocation uses equals what its motor delivers at the
    # current limit, Kt i_max r_j / ratio (ratio = wire metres per motor radian)
    from legcosim.repro import experiments as E
    from legcosim.runner.loader import diagram

    lim = E.read_limits()
    base = diagram.load(E.diagram_path("case1_muscle")).params
    ov = E.reading_overrides(name, lim, float(base["m_e4"]["ratio"]))
    prm = diagram.load(E.diagram_path("case1_muscle"), overrides=ov).params
    _, m_rest, m_hip = report.READINGS[name]
    M = [float(v) for v in prm["alloc_st"]["T_max"]]
    tau = lim["tau_conv"]
    assert M == pytest.approx([m_rest * tau] * 3 + [m_hip * tau] * 2, rel=1e-12)
    r_j = float(prm["mus_st"]["r_j"])
    wires = {"m_e4": 0, "m_f4": 0, "m_e2": 1, "m_f2": 1, "m_e5": 2, "m_st_e1": 3,
             "m_st_f1": 3, "m_st_e3": 4, "m_st_f3": 4}
    for b, k in wires.items():
        m = prm[b]
        cap = float(m["Kt"]) * float(m["i_max"]) * r_j / float(m["ratio"])
        assert cap == pytest.approx(M[k], rel=1e-12), b


def test_table_4_3_reported_matches_the_thesis():
    t = al.table_4_3(1.0)
    for part in ("a", "b"):
        for name, row in report.THESIS["table_4_3"][part].items():
            assert t[part][name]["max_joint_torque"] == pytest.approx(row["max_joint_torque"])
            assert t[part][name]["total_actuator_torque"] == pytest.approx(
                row["total_actuator_torque"])


def test_report_writes_exactly_the_required_keys(tmp_path):
    # the real machinery on runs shortened to 0.05 s (before the force's onset): every run
    # passes, so every threshold is the bracket's top, and the tracking errors are real
    cfg = report.Config(lo=10.0, hi=20.0, tol=5.0, t_end=0.05, groups=("torques",),
                        figures=False, calibrate=False, mono_threshold=False)
    readme = report.reproduce(str(tmp_path), workers=1, config=cfg)
    res = json.loads((tmp_path / "results.json").read_text())
    assert set(res) == {"threshold_N", "tracking_error_mm", "tracking_error_whole_step_mm",
                        "fail_200N", "fail_75N_case2", "biarticular", "table_4_3", "thesis",
                        "calibration", "wall_s"}
    assert set(res["biarticular"]) == {"80", "90"}        # no 80/90 N runs in this config
    four = {"case1_conventional", "case1_muscle", "case2_conventional", "case2_muscle"}
    assert set(res["threshold_N"]) == four and set(res["tracking_error_mm"]) == four
    assert set(res["fail_200N"]) == {"conventional", "muscle"}
    assert set(res["fail_75N_case2"]) == {"conventional", "muscle"}
    assert all(v == 20.0 for v in res["threshold_N"].values())     # nothing failed by 0.05 s
    assert all(v is False for v in res["fail_200N"].values())
    assert all(0.0 <= v < 5.0 for v in res["tracking_error_whole_step_mm"].values())
    # tracking_error_mm is read after 0.1 s: a 0.05 s run has no such sample
    assert all(v is None for v in res["tracking_error_mm"].values())
    assert res["calibration"]["parameter"] == "gear.N_conv"
    assert res["calibration"]["value"] == pytest.approx(34.2)
    assert res["thesis"]["threshold_N"]["case2_muscle"] == 70.0
    assert res["table_4_3"]["a"]["mono-bi"]["max_joint_torque"] == pytest.approx(4 / 3)
    text = open(readme).read()
    assert "| case2_muscle | 70 |" in text
    with pytest.raises(ValueError):
        report.write_results(str(tmp_path / "x.json"), dict(res, extra=1))


def test_biarticular_metric_over_the_common_window_and_the_whole_step():
    import pandas as pd

    from legcosim.repro import metrics

    t = np.linspace(0.0, 1.0, 1001)
    ref = 0.05 * t
    runs = {}
    # without e5: x runs off linearly after the onset (fails at 0.61 s), z sags half as much;
    # with e5: a bump of 4 mm, 2 mm in z, no failure
    for model, dx, dz, fail in (
            ("case1_mono_only", 0.02 * np.clip(t - 0.3, 0, None), 0.01 * np.clip(t - 0.3, 0, None),
             0.61),
            ("case1_muscle", 0.004 * np.sin(np.pi * t), 0.002 * np.sin(np.pi * t), None)):
        tr = pd.DataFrame({"time": t, "ref.x": ref, "hip.x": ref - dx, "ref.z": 0.39 + 0 * t,
                           "hip.z": 0.39 - dz})
        runs[(model, 80.0)] = dict(traces=tr, failed_at=fail)
    out = metrics.biarticular(runs)
    cw = out["80"]["common_window"]
    assert cw["window_s"] == [0.3, 0.61]
    assert cw["mono_only"]["max_abs_dx_mm"] == pytest.approx(0.02 * 0.31 * 1e3)
    assert cw["mono_only"]["max_abs_dz_mm"] == pytest.approx(0.01 * 0.31 * 1e3)
    assert cw["mono_bi"]["max_abs_dx_mm"] == pytest.approx(4.0)       # sin peaks at 0.5 s
    assert cw["mono_bi"]["max_abs_dz_mm"] == pytest.approx(2.0)
    assert cw["mono_only"]["failed_at_s"] == 0.61 and cw["mono_bi"]["failed_at_s"] is None
    whole = out["80"]["whole_step"]
    assert whole["mono_only"]["max_abs_dx_mm"] == pytest.approx(0.02 * 0.7 * 1e3)
    assert whole["mono_bi"]["max_abs_dx_mm"] == pytest.approx(4.0)
    assert out["90"] == {}


def test_e5_at_least_halves_the_x_deflection_over_the_common_window():
    # Sec. 4.3.2 on the shipped diagrams: Case1 at 80 and 90 N without (case1_mono_only) and
    # with e5, from the onset to the first failure of either leg (the one without e5)
    from legcosim.repro import experiments, metrics

    runs = {(m, F): experiments.run_model(m, F) for m in ("case1_mono_only", "case1_muscle")
            for F in (80.0, 90.0)}
    out = metrics.biarticular(runs)
    for F in ("80", "90"):
        cw = out[F]["common_window"]
        mo, mb = cw["mono_only"], cw["mono_bi"]
        assert cw["window_s"][1] == mo["failed_at_s"] < mb["failed_at_s"]
        assert mb["max_abs_dx_mm"] <= 0.5 * mo["max_abs_dx_mm"]
        assert mb["max_abs_dz_mm"] < mo["max_abs_dz_mm"]
        # over the whole step the leg without e5 has collapsed: far beyond the window's
        assert out[F]["whole_step"]["mono_only"]["max_abs_dx_mm"] > 10 * mo["max_abs_dx_mm"]
