"""repro/limits.py: the pieces measured as the Case2 muscle leg's limit. The variants do what
they say (the removed hip pairs carry nothing, the uncommanded ones carry the knee
elastically), and the metrics read the traces as stated (analytic traces)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from legcosim.repro import experiments as E
from legcosim.repro import limits as L
from legcosim.runner import diagram

HIP_WIRES = [5, 6, 7, 8]          # e1 f1 e3 f3 in the stance wire order


def _run(overrides, F, t_end=0.42):
    ld = diagram.load(E.diagram_path("case2_muscle"), overrides=list(overrides)
                      + [f"force.F={F!r}"], t_end=t_end)
    res = ld.system.run()
    assert res.ok, res.reason
    df = res.traces
    return df[df["time"] >= E.T_ON - 1e-12], float(ld.params["mref_st"]["f_pre"])


@pytest.fixture(scope="module")
def variants():
    return L.variants(E.read_limits())


def test_no_hip_pairs_leaves_the_hip_wires_slack(variants):
    # the diagrams' leg at 60 N in Case2: #3 takes the knee overflow, its wires pull hard;
    # with #1/#3 removed they carry nothing (far below their 5 N pretension) and get no torque
    base, f_pre = _run([], 60.0)
    cut, _ = _run(variants["no_hip_pairs"][2], 60.0)
    assert max(base[f"mus_st.f[{w}]"].max() for w in HIP_WIRES) > f_pre + 10.0
    assert max(cut[f"mus_st.f[{w}]"].max() for w in HIP_WIRES) < 0.05 * f_pre
    for j in (3, 4):
        assert cut[f"alloc_st.T[{j}]"].abs().max() <= L.NO_TORQUE + 1e-15
    # the torque on the knee is then the pairs e2/f2 and e5 alone (Eq. 3.1-3.3, r_j = 0.03)
    r = 0.03
    knee = r * (cut["mus_st.f[2]"] - cut["mus_st.f[3]"] + cut["mus_st.f[4]"])
    assert np.allclose(cut["mus_st.tau[1]"], knee, atol=0.05 * r * f_pre)


def test_uncommanded_hip_pairs_carry_the_knee_elastically(variants):
    # no torque is asked of #3, yet at 80 N the position-held e1 and f3 wires pull well above
    # their pretension: the knee's shortfall stretches them (Eq. 3.52/3.54)
    df, f_pre = _run(variants["hip_pairs_uncommanded"][2], 80.0)
    assert df["alloc_st.T[3]"].abs().max() <= L.NO_TORQUE + 1e-15
    assert df["alloc_st.T[4]"].abs().max() <= L.NO_TORQUE + 1e-15
    assert df["mus_st.f[5]"].max() > f_pre + 10.0 and df["mus_st.f[8]"].max() > f_pre + 10.0


def test_wire_stiffness_variants_scale_the_thesis_value(variants):
    K = float(diagram.load(E.diagram_path("case1_muscle")).params["mus_st"]["K"])
    for name, factor in (("soft_wires", 1 / L.K_FACTOR), ("stiff_wires", L.K_FACTOR)):
        (ov,) = variants[name][2]
        prm = diagram.load(E.diagram_path("case1_muscle"), overrides=[ov]).params
        assert float(prm["mus_st"]["K"]) == pytest.approx(K * factor, rel=1e-12)
        assert float(prm["mref_st"]["K"]) == pytest.approx(K * factor, rel=1e-12)


def test_intervals_and_current_limits_on_an_analytic_current():
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 1e-3), 12)
    i = 6.0 * np.sin(2 * np.pi * t)            # clipped at 5 A where |6 sin| >= 5
    i = np.clip(i, -5.0, 5.0)
    df = pd.DataFrame({"time": t, "m_f2.i": i, "m_e4.i": 0.5 * i})
    got = L.current_limits(df, 5.0)
    assert set(got) == {"m_f2"}
    a = np.arcsin(5.0 / 6.0) / (2 * np.pi)      # |sin| >= 5/6 on [a, 1/2 - a] and its mirror
    (s0, e0), (s1, e1) = got["m_f2"]
    for (s, e), (sa, ea) in (((s0, e0), (a, 0.5 - a)), ((s1, e1), (0.5 + a, 1.0 - a))):
        assert s == pytest.approx(sa, abs=1.5e-3) and e == pytest.approx(ea, abs=1.5e-3)
    assert L.intervals(t, t > 0.999) == []                       # shorter than 2 ms
    assert L.intervals(t, t >= 0.9) == [[0.9, 1.0]]


def test_onset_deflection_is_the_peak_hip_error_after_the_onset():
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 1e-3), 12)
    runs = {}
    for (m, F) in [(m, F) for m, F in E.FIGURE_RUNS["case2"]]:
        amp = (2e-4 if "muscle" in m else 1e-4) * F / 55.0
        dx = np.where((t >= 0.3) & (t <= 0.4), amp * np.sin(np.pi * (t - 0.3) / 0.1) ** 2, 0.0)
        dx[t > 0.45] = 0.05                    # a later collapse is outside the window
        ref = np.zeros_like(t)
        runs[(m, float(F))] = dict(traces=pd.DataFrame(
            {"time": t, "hip.x": 0.6 * dx, "hip.z": -0.8 * dx, "ref.x": ref, "ref.z": ref}))
    rows = L.onset_deflection(runs)
    assert [r["F"] for r in rows] == [55.0, 65.0, 75.0]
    for r in rows:
        assert r["conventional_mm"] == pytest.approx(0.1 * r["F"] / 55.0, rel=1e-9)
        assert r["muscle_mm"] == pytest.approx(0.2 * r["F"] / 55.0, rel=1e-9)
    claims = dict(L.onset_claims(rows))
    assert list(claims.values()) == [True]


def test_sweep_sets_the_hip_pair_capacity_through_the_motor_constants():
    # the capacity of a hip-pair wire motor, from its own constants: Kt i_max / ratio is the
    # largest wire tension, times the moment arm r_j the largest joint torque. The sweep's
    # fractions give that capacity (and the allocation the same maximum); #2/#4/#5 keep the
    # diagrams' capacity; the top end, 2/3, is the diagrams' own leg.
    lim = E.read_limits()
    base = diagram.load(E.diagram_path("case2_muscle")).params
    for frac, value in (("1/4", 0.25), ("1/12", 1.0 / 12.0), ("2/3", 2.0 / 3.0)):
        prm = diagram.load(E.diagram_path("case2_muscle"),
                           overrides=L.sweep_overrides(frac, lim)).params
        r_j = float(prm["mus_st"]["r_j"])
        for m in E.HIP_MOTORS:
            mo = prm[m]
            cap = float(mo["Kt"]) * float(mo["i_max"]) / float(mo["ratio"]) * r_j
            assert cap == pytest.approx(value * lim["tau_conv"], rel=1e-12)
        T = [float(v) for v in prm["alloc_st"]["T_max"]]
        assert T[3] == T[4] == pytest.approx(value * lim["tau_conv"], rel=1e-12)
        assert T[:3] == pytest.approx([float(v) for v in base["alloc_st"]["T_max"]][:3])
        for m in ("m_e4", "m_f4", "m_e2", "m_f2", "m_e5"):
            assert float(prm[m]["ratio"]) == float(base[m]["ratio"])
    top = diagram.load(E.diagram_path("case2_muscle"), overrides=L.sweep_overrides("2/3", lim))
    for m in E.HIP_MOTORS:
        assert float(top.params[m]["ratio"]) == pytest.approx(float(base[m]["ratio"]),
                                                              rel=1e-12)


def test_band_capacity_and_the_75N_outcome_on_a_linear_sweep():
    # thresholds 50 + 120 c (N) cross 63 at c = 13/120, 77 at 27/120, exactly between points
    rows = [dict(tau_max_fraction=c, thresholds={"case2_muscle": 50.0 + 120.0 * c})
            for c in (0.0, 0.1, 0.2, 0.3)]
    lo, hi = L.band_capacity(rows)
    assert lo == pytest.approx(13.0 / 120.0, rel=1e-12)
    assert hi == pytest.approx(27.0 / 120.0, rel=1e-12)
    assert L.band_capacity(rows, edges=(100.0,)) == [None]
    assert L._fails_at(dict(threshold=70.0, lowest_failure=70.5), 75.0) is True
    assert L._fails_at(dict(threshold=80.0, lowest_failure=80.5), 75.0) is False
    assert L._fails_at(dict(threshold=74.8, lowest_failure=75.3), 75.0) is None


def test_case2_threshold_grows_with_the_hip_pair_capacity():
    # the knee of the bent Case2 leg is carried by #1/#3 in proportion to their capacity:
    # #1/#3 removed < 1/12 tau_max < 1/4 tau_max, each step by more than two tolerances
    # (the stance phase up to the mid-step failures, t_end 0.6 s; 1 N tolerance)
    cfg = E.Config(t_end=0.6, tol=1.0)
    lim = E.read_limits()
    ovs = [L.variants(lim)["no_hip_pairs"][2], L.sweep_overrides("1/12", lim),
           L.sweep_overrides("1/4", lim)]
    specs = {k: E.threshold_spec(cfg, "case2_muscle", ov, lo=40.0, hi=100.0, guess=70.0)
             for k, ov in enumerate(ovs)}
    res = E.run_searches(specs, 1)
    thr = [res[k].threshold for k in range(3)]
    assert None not in thr
    assert thr[0] + 2.0 < thr[1] and thr[1] + 2.0 < thr[2], thr
