"""repro/hip_pairs.py: the #1/#3 capacity sweep sets the capacity it says (from the motor
constants), Case2 grows with it, the band edges are interpolated exactly, and the two
readings of Fig. 3.8's overflow agree exactly where the text says they must."""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from legcosim.blocks.leg.allocation import knee_overflow
from legcosim.repro import experiments as E
from legcosim.repro import hip_pairs as H
from legcosim.repro import limits as L
from legcosim.runner.loader import diagram


def test_sweep_sets_the_hip_pair_capacity_through_the_motor_constants():
    # the capacity of a hip-pair wire motor, from its own constants: Kt i_max / ratio is the
    # largest wire tension, times the moment arm r_j the largest joint torque. The sweep's
    # fractions give that capacity (and the allocation the same maximum); #2/#4/#5 keep the
    # diagrams' capacity; the top end, 2/3, is the diagrams' own leg.
    lim = E.read_limits()
    base = diagram.load(E.diagram_path("case2_muscle")).params
    for frac, value in (("1/4", 0.25), ("1/12", 1.0 / 12.0), ("2/3", 2.0 / 3.0)):
        prm = diagram.load(E.diagram_path("case2_muscle"),
                           overrides=H.sweep_overrides(frac, lim)).params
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
    top = diagram.load(E.diagram_path("case2_muscle"), overrides=H.sweep_overrides("2/3", lim))
    for m in E.HIP_MOTORS:
        assert float(top.params[m]["ratio"]) == pytest.approx(float(base[m]["ratio"]),
                                                              rel=1e-12)


def test_band_capacity_and_the_75N_outcome_on_a_linear_sweep():
    # thresholds 50 + 120 c (N) cross 63 at c = 13/120, 77 at 27/120, exactly between points
    rows = [dict(tau_max_fraction=c, thresholds={"case2_muscle": 50.0 + 120.0 * c})
            for c in (0.0, 0.1, 0.2, 0.3)]
    lo, hi = H.band_capacity(rows)
    assert lo == pytest.approx(13.0 / 120.0, rel=1e-12)
    assert hi == pytest.approx(27.0 / 120.0, rel=1e-12)
    assert H.band_capacity(rows, edges=(100.0,)) == [None]
    assert H._fails_at(dict(threshold=70.0, lowest_failure=70.5), 75.0) is True
    assert H._fails_at(dict(threshold=80.0, lowest_failure=80.5), 75.0) is False
    assert H._fails_at(dict(threshold=74.8, lowest_failure=75.3), 75.0) is None


def _sweep(case2):
    """Synthetic sweep rows in ``sweep_rows``' shape: Case2 thresholds at 0, 1/6, 1/3, 2/3."""
    out = []
    for c, v in zip(("0", "1/6", "1/3", "2/3"), case2):
        src = {"0": "no_hip_pairs", "2/3": "the diagrams"}.get(c, "sweep")
        f = float(Fraction(c))
        out.append(dict(fraction=c, tau_max_fraction=f, T_hip_Nm=5.0 * f, source=src,
                        thresholds={"case1_muscle": 68.0, "case2_muscle": v},
                        failed_at={"case2_muscle": 0.5}, fails_75N={"case2_muscle": v < 75}))
    return out


THESIS = {"case1_muscle": 68.0, "case2_muscle": 70.0}


def test_sweep_text_says_what_its_rows_show():
    # both band edges crossed, the diagrams' point above the band: a second fitted value
    text = " ".join(H.sweep_text(_sweep((57.0, 70.0, 84.0, 84.0)), THESIS))
    assert "only for #1/#3 capacities between about" in text
    assert "reachable only by fitting a second parameter" in text
    # only the lower edge crossed and the diagrams' own point inside: no claim of a fit,
    # and no claim that the sweep misses the band
    text = " ".join(H.sweep_text(_sweep((57.0, 60.0, 66.0, 70.0)), THESIS))
    assert "does not cross" not in text and "fitting a second parameter" not in text
    assert "at #1/#3 capacities of 1/3, 2/3 tau_max" in text
    assert "already puts Case2 within 10 %" in text
    # never inside the band
    text = " ".join(H.sweep_text(_sweep((40.0, 45.0, 50.0, 55.0)), THESIS))
    assert "does not cross the thesis' Case2 band" in text


def test_routing_text_says_the_rules_differ_when_the_share_saturates_2():
    def row(share, diff):
        return dict(F=75.0, share_peak_of_M2=share, rules_max_diff_Nm=diff,
                    asked_of_3_peak_Nm=1.0, asked_of_3_peak_tau_max=0.2,
                    commanded_T3_peak_Nm=1.0, wires_13_knee_peak_Nm=1.6)
    sweep = _sweep((57.0, 70.0, 84.0, 84.0))
    same = " ".join(H.routing_text([row(0.5, 1e-16)], {}, sweep))
    assert "both rules give the same T2 and T3" in same and "identical here" in same
    apart = " ".join(H.routing_text([row(1.2, 0.3)], {}, sweep))
    assert "same T2" not in apart and "differ by up to 0.3 N m" in apart


def test_capacity_figure_shows_every_threshold(tmp_path):
    from legcosim.repro.figures import hip_pair_capacity
    rows = _sweep((20.0, 70.0, 120.0, 130.0))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    seen = {}
    real_save = plt.Figure.savefig

    def keep(fig, *a, **k):
        seen["ylim"] = fig.axes[0].get_ylim()
        return real_save(fig, *a, **k)
    plt.Figure.savefig = keep
    try:
        hip_pair_capacity(rows, str(tmp_path / "c.png"), "t", THESIS, (63.0, 77.0), 2 / 3)
    finally:
        plt.Figure.savefig = real_save
    lo, hi = seen["ylim"]
    assert lo < 20.0 and hi > 130.0
    assert (tmp_path / "c.png").stat().st_size > 0


def test_case2_threshold_grows_with_the_hip_pair_capacity():
    # the knee of the bent Case2 leg is carried by #1/#3 in proportion to their capacity:
    # #1/#3 removed < 1/12 tau_max < 1/4 tau_max, each step by more than two tolerances
    # (the stance phase up to the mid-step failures, t_end 0.6 s; 1 N tolerance)
    cfg = E.Config(t_end=0.6, tol=1.0)
    lim = E.read_limits()
    ovs = [L.variants(lim)["no_hip_pairs"][2], H.sweep_overrides("1/12", lim),
           H.sweep_overrides("1/4", lim)]
    specs = {k: E.threshold_spec(cfg, "case2_muscle", ov, lo=40.0, hi=100.0, guess=70.0)
             for k, ov in enumerate(ovs)}
    res = E.run_searches(specs, 1)
    thr = [res[k].threshold for k in range(3)]
    assert None not in thr
    assert thr[0] + 2.0 < thr[1] and thr[1] + 2.0 < thr[2], thr


def test_the_two_overflow_readings_agree_unless_the_share_alone_saturates_2():
    # while #2's share of the rest is within its capacity, "the knee demand beyond M2 goes
    # to #3" and "what #2 cannot take of tau_par goes to #3" are the same rule
    rng = np.random.default_rng(9)
    M2, M13 = 3.0, 2.0
    for _ in range(2000):
        s, p = rng.uniform(-M2, M2), rng.uniform(-8.0, 8.0)
        assert H.overflow_tau_par_only(s, p, M2, M13) == pytest.approx(
            knee_overflow(s, p, M2, M13), abs=1e-12)
    # a share of 1.2 M2 with tau_par = 0.1: the diagrams' rule routes the share's excess
    # too (T3 = 0.2 M2 + 0.1), the tau_par-only reading only tau_par (T3 = 0.1); and with
    # tau_par = -0.5 M2 #2 ends at 0.7 M2 by the demand, at 0.5 M2 by the clipped share
    assert knee_overflow(3.6, 0.1, M2, M13) == pytest.approx((3.0, -0.7, 0.7))
    assert H.overflow_tau_par_only(3.6, 0.1, M2, M13) == pytest.approx((3.0, -0.1, 0.1))
    assert knee_overflow(3.6, -1.5, M2, M13)[0] == pytest.approx(2.1)
    assert H.overflow_tau_par_only(3.6, -1.5, M2, M13)[0] == pytest.approx(1.5)


def test_routing_readings_match_the_allocation_block_on_a_case2_run():
    # Case2 at 70 N to 0.4 s: the knee demand beyond M2 that routing_readings derives from
    # the joint torques and tau_par is what the allocation block commands to #3 (within
    # M13: unclipped), and the #1/#3 wires' knee torque is r_j (f_e3 - f_f3) (Eq. 3.1;
    # its sign against mus_st.tau: test_case2_limits)
    lim = E.read_limits()
    run = E.run_model("case2_muscle", 70.0, ["sim.t_end=0.4"])
    (row,) = H.routing_readings({("case2_muscle", 70.0): run}, lim)
    assert row["asked_of_3_peak_Nm"] > 0.1
    assert row["asked_of_3_peak_Nm"] == pytest.approx(row["commanded_T3_peak_Nm"], abs=1e-12)
    assert row["share_peak_of_M2"] < 1.0 and row["rules_max_diff_Nm"] < 1e-12
    tr = run["traces"]
    w = tr["time"] >= E.T_ON - 1e-12
    f7, f8 = (tr[f"mus_st.f[{k}]"][w].to_numpy() for k in (7, 8))
    assert row["wires_13_knee_peak_Nm"] == pytest.approx(
        np.abs(lim["r_j"] * (f7 - f8)).max(), rel=1e-12)
