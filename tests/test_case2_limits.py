"""repro/limits.py: the pieces measured as the Case2 muscle leg's limit. The variants do what
they say (the removed hip pairs carry nothing, the uncommanded ones carry the knee
elastically), and the metrics read the traces as stated (analytic traces)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from legcosim.repro import experiments as E
from legcosim.repro import limits as L
from legcosim.runner.loader import diagram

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

