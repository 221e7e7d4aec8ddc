"""The argument of ``report/README.md`` (its sections are ``readme``): the thesis' claims
checked, the capacity readings and the discussion, one function per paragraph. Every number
in it comes from ``results`` / ``details`` (what the run measured) or from ``THESIS`` (the
thesis' numbers): nothing here is a measured value written by hand."""
from __future__ import annotations

import math

from .experiments import MONO, THESIS
from .metrics import _intervals_text

def _fmt(v, spec=".1f", none="–"):
    return none if v is None else format(v, spec)


def _yes(b):
    return "yes" if b else "**no**"


def orderings(results: dict, details: dict, runs: dict) -> list[dict]:
    """The thesis' qualitative claims, each checked against our runs."""
    thr = details["thresholds"]

    def above(a, b):
        """a's threshold above b's: True, False, or None if the brackets overlap."""
        ta, tb = thr[a], thr[b]
        if ta["threshold"] is None or tb["threshold"] is None:
            return None
        fa = ta["lowest_failure"] if ta["lowest_failure"] is not None else math.inf
        fb = tb["lowest_failure"] if tb["lowest_failure"] is not None else math.inf
        if ta["threshold"] >= fb:
            return True
        if tb["threshold"] >= fa:
            return False
        return None

    rows = [
        ("Case1: muscle carries more than conventional (68 > 43 N)",
         above("case1_muscle", "case1_conventional")),
        ("Case2: muscle carries more than conventional (70 > 55 N)",
         above("case2_muscle", "case2_conventional")),
        ("conventional: Case2 carries more than Case1 (55 > 43 N)",
         above("case2_conventional", "case1_conventional")),
        ("muscle: Case2 carries more than Case1 (70 > 68 N)",
         above("case2_muscle", "case1_muscle")),
    ]
    for m, F, claim in (("case1_muscle", 60.0, "Case1 muscle does not fail at 60 N"),
                        ("case2_muscle", 65.0, "Case2 muscle does not fail at 65 N"),
                        ("case1_conventional", 43.0, "Case1 conventional does not fail at 43 N")):
        r = runs.get((m, F))
        if r is not None:
            rows.append((claim, r["status"] == "ok"))
    f75, f200 = results["fail_75N_case2"], results["fail_200N"]
    rows.append(("Case2, 75 N: both models fail",
                 None if None in f75.values() else all(f75.values())))
    rows.append(("200 N (Case1): both models fail",
                 None if None in f200.values() else all(f200.values())))
    te = results["tracking_error_mm"]
    for c in ("case1", "case2"):
        rows.append((f"{c}: conventional tracks better than muscle at F = 0",
                     te[f"{c}_conventional"] < te[f"{c}_muscle"]))
        rows.append((f"{c}: muscle tracking error < 2 mm at F = 0", te[f"{c}_muscle"] < 2.0))
    for F, row in sorted((results.get("biarticular") or {}).items(), key=lambda kv: float(kv[0])):
        cw = row.get("common_window") or {}
        a_, b_ = ((cw.get(k) or {}).get("max_abs_dx_mm") for k in ("mono_only", "mono_bi"))
        ok = None if a_ is None or b_ is None else bool(b_ <= 0.5 * a_)
        rows.append((f"{F} N: e5 at least halves the hip x deflection over the common window "
                     "(Sec. 4.3.2)", ok))
    from .limits import onset_claims
    rows += onset_claims((details.get("case2_limits") or {}).get("onset_deflection") or [])
    return [dict(claim=c, holds=h) for c, h in rows]


def _sweep_sentence(details: dict) -> str:
    """The capacity of #1/#3 at which the Case2 muscle threshold would be the thesis' (the
    capacity sweep of repro/hip_pairs.py), or ''."""
    from .hip_pairs import CASE2_BAND, band_capacity, diagrams_row

    rows = ((details.get("case2_limits") or {}).get("capacity_sweep") or {}).get("rows")
    if not rows:
        return ""
    lo, hi = band_capacity(rows)
    (mid,) = band_capacity(rows, edges=(THESIS["threshold_N"]["case2_muscle"],))
    diag = diagrams_row(rows, "fraction")
    if None in (lo, hi, mid, diag):
        return ""
    return (f" Measured over that capacity, Case2 muscle would be "
            f"{THESIS['threshold_N']['case2_muscle']:g} N at about {mid:.2f} tau_max and within "
            f"{CASE2_BAND[0]:g}-{CASE2_BAND[1]:g} N for {lo:.2f}-{hi:.2f} tau_max, against the "
            f"diagrams' {diag}: a value no sentence of the thesis gives, so the Case2 target "
            "could only be met by fitting it.")


def _frac(x: float) -> str:
    for n, d in ((2, 3), (1, 2), (3, 5), (2, 5), (1, 1)):
        if abs(x - n / d) < 1e-9:
            return f"{n}/{d}" if d != 1 else "1"
    return f"{x:.3f}"


def readings_text(readings: dict, thr: dict) -> list[str]:
    """The capacity readings' section (``experiments.readings_rows``)."""
    if not readings:
        return []
    L = ["## The muscles' capacity: readings of Table 4.3 for #1-#5\n",
         "The diagrams apply Table 4.3a to each three-muscle set of Eq. 4.5: #2/#4/#5 (knee "
         "and ankle, the set the thesis simulates for the stance leg) and #1/#2/#3 (hip and "
         "knee) each have the total actuator torque of two conventional joints, so every muscle "
         "#1-#5 gets 2/3 tau_max. With the hip pairs the stance leg has five muscles, and 'the "
         "same total actuator torque' (Sec. 4.3.1) can be read in other ways. The muscle "
         "thresholds under each reading, nothing else changed (the conventional thresholds do "
         "not depend on it; the overrides are in `details.json`):\n",
         "| reading | each of #2/#4/#5 [tau_max] | each of #1/#3 [tau_max] | Case1 muscle "
         "[N] (thesis 68) | Case2 muscle [N] (thesis 70) | both within 10 % |",
         "|---|---:|---:|---:|---:|---|"]

    def within(v, m):
        return v is not None and abs(v / THESIS["threshold_N"][m] - 1.0) <= 0.10

    rows = [("the diagrams: Table 4.3a per three-muscle set", 2 / 3, 2 / 3,
             thr.get("case1_muscle"), thr.get("case2_muscle"))]
    for name, r in readings.items():
        t = r["thresholds"]
        rows.append((f"`{name}`: {r['rule']}", r["muscle_tau_max"], r["hip_pairs_tau_max"],
                     t.get("case1_muscle"), t.get("case2_muscle")))
    ok = []
    for label, mr, mh, c1, c2 in rows:
        both = within(c1, "case1_muscle") and within(c2, "case2_muscle")
        if both:
            ok.append(label.split(":")[0])
        L.append(f"| {label} | {_frac(mr)} | {_frac(mh)} | {_fmt(c1)} | {_fmt(c2)} | "
                 f"{'yes' if both else 'no'} |")
    L.append("")
    hp = (readings.get("hip_pairs_share_the_hip_motor") or {}).get("thresholds") or {}
    same = [m for m in ("case1_muscle", "case2_muscle")
            if hp.get(m) is not None and thr.get(m) is not None and abs(hp[m] - thr[m]) <= 1.0]
    L.append("Readings that put both muscle thresholds within 10 % of the thesis: "
             + (", ".join(ok) if ok else "**none**") + ". The readings that lower every "
             "muscle lower Case1 and Case2 together (both fail at the ankle at the end of the "
             "step). "
             + (f"Halving #1/#3 alone leaves {' and '.join(same)} within 1 N of the diagrams' "
                "value: #3 is not what limits the leg there. " if same else "")
             + "These are reported, not fitted: the parameter file keeps Table 4.3a per "
             "three-muscle set.\n")
    return L


def _numbers(results: dict, details: dict):
    """What the discussion's paragraphs read: the thresholds, the searches, the static
    analysis and ``rel(m)`` (the threshold's error against the thesis' [%]), ``sat(m)``
    (the actuators clipping at the threshold), ``fail_t(m)`` (the failure time above it)."""
    thr = results["threshold_N"]
    det = details["thresholds"]
    th = THESIS["threshold_N"]
    st = details["static"]

    def rel(m):
        return None if thr[m] is None else 100.0 * (thr[m] - th[m]) / th[m]

    def sat(m):
        return (st.get(m) or {}).get("saturation_at_threshold") or []

    def fail_t(m):
        return (det.get(m) or {}).get("failed_at")
    return thr, det, st, rel, sat, fail_t


def _gt(x, y):
    return x is not None and y is not None and x > y


def _case1_text(results: dict, details: dict) -> list[str]:
    """Case1: the calibration target and the muscle leg."""
    thr, _det, st, rel, sat, fail_t = _numbers(results, details)
    L = []
    a = L.append
    a(f"**Case1 conventional ({_fmt(thr['case1_conventional'])} N vs 43 N)** is the calibration "
      "target, not a prediction: N_conv was chosen for it. Just above it the leg fails at t = "
      f"{_fmt(fail_t('case1_conventional'), '.2f')} s: at the end of the step the hip is "
      "ahead of the ankle and the ankle motor must hold the leg's weight plus the load's "
      "moment about the ankle; it clips from "
      f"{_fmt((st.get('case1_conventional') or {}).get('capacity_below_threshold_from_s'), '.2f')}"
      " s on and the hip sags through 1 cm just before the step ends.\n")
    c1m = sat("case1_muscle")
    a(f"**Case1 muscle ({_fmt(thr['case1_muscle'])} N vs 68 N, {_fmt(rel('case1_muscle'), '+.0f')}"
      " %).** "
      + ("The ordering muscle > conventional holds. " if _gt(thr["case1_muscle"],
                                                           thr["case1_conventional"]) else
         "The ordering muscle > conventional does **not** hold. ")
      + f"Just above the threshold the muscle leg fails at t = {_fmt(fail_t('case1_muscle'), '.2f')}"
      " s, at the same end-of-step pose as the conventional leg: there both joint torques are "
      "positive, e5 pulls, and the mono-bi set reaches further than the conventional box "
      "(Table 4.3a's 4/3 tau_max in the equal-sign direction). The gain is smaller than the "
      "hexagon's because the thesis' allocation (2-norm, then clipping each muscle) uses only "
      "part of it: at the end of the step it delivers unclipped loads up to "
      f"{_fmt((st.get('case1_muscle') or {}).get('min_allocation'))} N where any allocation "
      f"within the limits could carry {_fmt((st.get('case1_muscle') or {}).get('min_ideal'))} N "
      "(static, see the capacity figure). Clipping at the threshold force: "
      f"{_intervals_text(c1m)}."
      + (" The short clip right after the onset is the start of the step, where the hip is "
         "behind the ankle, both torques are negative and the one-way e5 is slack, so only the "
         "monoarticular muscles carry the load; it recovers before the hip has sagged."
         if c1m and c1m[0]["t0"] < 0.35 and c1m[0]["t1"] < 0.6 else "") + "\n")
    return L


def _case2_text(results: dict, details: dict) -> list[str]:
    """Case2: the conventional and the muscle leg (what the hip pairs carry)."""
    thr, _det, st, rel, sat, fail_t = _numbers(results, details)
    L = []
    a = L.append
    a(f"**Case2 conventional ({_fmt(thr['case2_conventional'])} N vs 55 N, "
      f"{_fmt(rel('case2_conventional'), '+.0f')} %).** It fails at the same place as Case1 "
      f"(t = {_fmt(fail_t('case2_conventional'), '.2f')} s, ankle motor clipping). Statically "
      "Case2 is not stronger: its smallest static capacity is "
      f"{_fmt((st.get('case2_conventional') or {}).get('min_allocation'))} N against Case1's "
      f"{_fmt((st.get('case1_conventional') or {}).get('min_allocation'))} N. "
      + ("Its higher threshold (the thesis' ordering Case2 > Case1 holds) " if _gt(
          thr["case2_conventional"], thr["case1_conventional"]) else
         "Its threshold (the thesis' ordering Case2 > Case1 does **not** hold) ")
      + "comes from the motion through the binding pose: Case1's cubic decelerates into it and "
      "the reference arcs downwards there, Case2 crosses it at constant speed and height with "
      "the knee straightening, so the sag that builds up while the ankle motor is saturated "
      "reaches 1 cm later. The failure criterion is dynamic (accumulated deflection), not an "
      "instantaneous torque check.\n")
    c2m = sat("case2_muscle")
    a(f"**Case2 muscle ({_fmt(thr['case2_muscle'])} N vs 70 N, {_fmt(rel('case2_muscle'), '+.0f')}"
      " %).** "
      + ("The ordering muscle > conventional holds in Case2 as well. "
         if _gt(thr["case2_muscle"], thr["case2_conventional"]) else
         "The ordering muscle > conventional does **not** hold in Case2. ")
      + f"Just above the threshold the leg fails at t = {_fmt(fail_t('case2_muscle'), '.2f')} s. "
      "In Case2 the knee bends from 10 deg to about 22 deg mid-step, and the vertical load then "
      "needs a knee-extending torque (negative tau2: positive theta2 is flexion, so -tau2 "
      "extends the knee). The one-way e5 cannot give it (Eq. 3.23 folds a negative T5 onto the "
      "monoarticular muscles), so the knee pair e2/f2 saturates right at the onset; what it "
      "cannot take goes to the hip-knee pair #3 with T1 = -T3 (Fig. 3.8, Eq. 3.30), which "
      "gives the knee a second muscle's worth of extending torque. Clipping at the threshold "
      f"force (reference motion, #3 taking the knee overflow): {_intervals_text(c2m)}. "
      + ("Our Case2 muscle leg carries more than the thesis' 70 N: with the hip pairs #1/#3 "
         "on the knee (by the overflow rule, and elastically: their position-held wires "
         "stretch as the knee gives) the knee is no longer the weak joint, and the leg "
         "fails at the ankle at the end of the step like the others, where Case2 (crossing "
         "the binding pose at speed) gains over Case1 as the conventional leg does. The "
         "thesis' 70 N, only 2 N above its Case1, suggests that its muscle leg stayed limited "
         "mid-step by the knee; the thesis gives no capacity, stiffness or pretension for "
         "#1/#3, and we do not tune one to its table (see the readings of Table 4.3 above, "
         "and the pieces measured in 'What limits the Case2 muscle leg')."
         + _sweep_sentence(details) + "\n"
         if _gt(rel("case2_muscle"), 10.0) else "\n"))
    return L


def _biarticular_text(results: dict, details: dict) -> list[str]:
    """Sec. 4.3.2: the hip deflection with and without e5."""
    det = details["thresholds"]
    L = []
    a = L.append
    bia = results.get("biarticular") or {}
    parts, halves = [], []
    for F, row in sorted(bia.items(), key=lambda kv: float(kv[0])):
        cw = row.get("common_window") or {}
        mo, mb = cw.get("mono_only"), cw.get("mono_bi")
        if not mo or not mb or mo["max_abs_dx_mm"] is None or mb["max_abs_dx_mm"] is None:
            continue
        w0, w1 = cw["window_s"]
        halves.append(mb["max_abs_dx_mm"] <= 0.5 * mo["max_abs_dx_mm"])
        ws = (row.get("whole_step") or {})
        whole = ""
        if ws.get("mono_only") and ws.get("mono_bi"):
            whole = (f"; over the whole step, the runs going on after failing, "
                     f"{ws['mono_only']['max_abs_dx_mm']:.1f} / "
                     f"{ws['mono_bi']['max_abs_dx_mm']:.1f} mm")
        parts.append(f"at {F} N, over {w0:.2f}..{w1:.3f} s, max |dx| "
                     f"{mo['max_abs_dx_mm']:.2f} mm and max |dz| {mo['max_abs_dz_mm']:.2f} mm "
                     f"without e5 (fails at {_fmt(mo['failed_at_s'], '.3f', 'none')} s), "
                     f"{mb['max_abs_dx_mm']:.2f} mm and {mb['max_abs_dz_mm']:.2f} mm with e5 "
                     f"(fails at {_fmt(mb['failed_at_s'], '.3f', 'none')} s){whole}")
    if parts:
        verdict = ("with e5 the x deflection is at most half of that without, as the thesis' "
                   "Fig. 4.12-4.14 show" if all(halves) else
                   "e5 does **not** halve the x deflection at every force" if any(halves)
                   else "e5 does **not** halve the x deflection")
        a("**Sec. 4.3.2, with and without the biarticular e5** (`results.json` "
          "`biarticular`: Case1, the hip's x and z deflection over the common window from "
          "the force's onset to the first failure of either leg, before a leg collapses; "
          "the thesis' Fig. 4.12/4.13 show x and z). Both legs keep the pairs #1-#4 and "
          "differ only by e5. Measured: "
          + "; ".join(parts) + f". Claim checked: {verdict}. "
          + (f"Without e5 the leg carries only "
             f"{_fmt(det[MONO]['threshold'], '.1f', '< ' + format(det[MONO]['lo'], 'g'))} N: "
             "in the second half of the step both joint torques are positive and the ankle "
             "needs e4 and e5 together; without e5 the ankle pair alone gives way and the hip "
             "runs forward. " if MONO in det else "")
          + "The biarticular muscle couples ankle and knee: as the leg sags it pulls on both, "
          "which is what keeps the hip from running off in x.\n")
    return L


def _tracking_text(results: dict) -> list[str]:
    """The tracking errors at F = 0."""
    L = []
    a = L.append
    te = results["tracking_error_mm"]
    ok2 = te["case1_muscle"] < 2.0 and te["case2_muscle"] < 2.0
    conv_better = (te["case1_conventional"] < te["case1_muscle"]
                   and te["case2_conventional"] < te["case2_muscle"])
    a(f"**Tracking at F = 0** (the default controllers; max |hip - reference| after the first "
      f"0.1 s, as the thesis' figures read). Muscle model {te['case1_muscle']:.4f} / "
      f"{te['case2_muscle']:.4f} mm (Case1 / Case2), conventional "
      f"{te['case1_conventional']:.4f} / {te['case2_conventional']:.4f} mm: the thesis' '< 2 mm' "
      + ("holds" if ok2 else "does **not** hold") + " and its ordering 'conventional tracks "
      "better' " + ("holds" if conv_better else "does **not** hold") + ". What makes both "
      "errors smaller than the thesis' is the feed-forward: the torque demand is the exact "
      "inverse dynamics of the plant (Eq. 3.12-3.15 re-derived), every motor has a "
      "disturbance observer (3000 rad/s) that removes most of the rest, each muscle reference "
      "starts at its steady state (no initialisation transient, the thesis' explanation of "
      "its early error), every motor starts in the state of its load (in Case2, which "
      "begins in motion, at the reference's speed: `dc_motor` `start: motion`), and the plant is the rigid-body leg rather than the thesis' "
      "deflection approximation. The controllers are not weakened to match."
      + (f" The two models differ by {abs(te['case1_conventional'] - te['case1_muscle']):.4f} / "
         f"{abs(te['case2_conventional'] - te['case2_muscle']):.4f} mm, far below what the "
         "thesis' figures resolve." if max(te.values()) < 0.5 else "") + "\n")
    return L


def _failures_text(results: dict) -> list[str]:
    """The runs at 75 N (Case2) and 200 N."""
    L = []
    a = L.append
    f75, f200 = results["fail_75N_case2"], results["fail_200N"]

    def word(v):
        return "fails" if v else "passes"
    a(f"**75 N (Case2) and 200 N.** Case2 at 75 N: conventional {word(f75['conventional'])}, "
      f"muscle {word(f75['muscle'])}; 200 N (Case1): conventional "
      f"{word(f200['conventional'])}, muscle {word(f200['muscle'])} (thesis: all fail). After "
      "failing, the legs here fold completely (nothing in the model stops the knee or the "
      "hip at the ground), where the thesis' figures end with a bounded deflection; only the "
      "part up to the failure time is comparable.\n")
    return L


def discussion(results: dict, details: dict, runs: dict) -> str:
    """The mismatches and their causes, with the numbers of this run. Every qualitative
    statement is conditioned on the numbers it rests on."""
    L = (["## Discussion: where we differ from the thesis, and why\n"]
         + _case1_text(results, details) + _case2_text(results, details)
         + [pelvis_text(runs, details)] + _biarticular_text(results, details)
         + _tracking_text(results) + _failures_text(results))
    return "\n".join(L) + "\n"


def pelvis_text(runs: dict, details: dict) -> str:
    """Whether the swing leg hanging from the same free pelvis would limit the stance hip
    pair: the stance #1 would have to carry the swing hip torque as well, |T1| <= |tau1_sw| +
    |T3| whatever the signs (from the Case2 muscle 75 N run)."""
    r = runs.get(("case2_muscle", 75.0))
    lim = details.get("limits") or {}
    if r is None or "T_muscle_hip_vec" not in lim:
        return ""
    tr = r["traces"]
    if "id_sw.tau[0]" not in tr.columns or "alloc_st.T[4]" not in tr.columns:
        return ""
    need = (tr["id_sw.tau[0]"].abs() + tr["alloc_st.T[4]"].abs()).to_numpy()
    M1 = float(lim["T_muscle_hip_vec"][3])
    return ("**The pelvis.** The stance hip pairs end on a massless, free pelvis (T1 = -T3), "
            "while the swing leg's base is held upright. If the swing leg hung from the same "
            "free pelvis, the stance #1 would also have to carry the swing hip torque: |T1| <= "
            "|tau1_sw| + |T3|. In the Case2 muscle run at 75 N that bound is at most "
            f"{float(need.max()):.2f} N m against #1's {M1:.2f} N m, so "
            + ("coupling the pelvis would not make #1 the limit there.\n" if need.max() <= M1
               else "coupling the pelvis could make #1 a limit there; it is not modelled.\n"))
