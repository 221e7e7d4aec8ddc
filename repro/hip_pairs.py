"""The stance hip pairs #1/#3 in ``legcosim reproduce`` (issue #9): the muscle thresholds as
a function of their capacity, the one value of #1/#3 the thesis leaves out that moves Case2
(``capacity_sweep``), and two readings of how they take the knee (``routing``).

* **capacity sweep**: #1/#3 at a fraction of the conventional joint's tau_max (their
  allocation maxima and, through the same RE40 and pulley, their gear: the capacity readings'
  overrides), #2/#4/#5 kept at the diagrams' 2/3. Its ends come from runs made anyway: 0 is
  ``repro/limits.py``'s ``no_hip_pairs`` variant, 2/3 the diagrams' own thresholds.
* **Sec. 3.4.3/3.5** (each wire motor's external torque is its commanded torque; no elastic
  sharing) against the multibody plant, where a deflected knee stretches every held wire:
  what #3 is asked for, what it is commanded and what its wires put on the knee.
* **Fig. 3.8** read as "only F_parallel's knee torque overflows to #3", against the
  diagrams' rule (``blocks.leg.allocation.knee_overflow``), step by step on the same traces.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from .experiments import SENSITIVITY_MODELS as MUSCLE_MODELS
from .experiments import (CASE2_F, T_ON, Config, hip_pair_overrides, threshold_row,
                          threshold_spec)

#: the #1/#3 capacities of the sweep, as fractions of the conventional joint's tau_max
#: (#2/#4/#5 stay at the diagrams' 2/3). Its ends are measured already: 0 is the
#: ``no_hip_pairs`` variant (unpowered motors), 2/3 the diagrams. The gear that sets a
#: capacity is not taken toward 0: at 1/100 Case2 gave 57.5 N (the unpowered motors: 57.2),
#: at 1/1000 60.3 N, and at 1/10000 the leg failed before the force came on.
SWEEP = ("1/24", "1/12", "1/8", "1/6", "5/24", "1/4", "1/3")
#: the fractions at which Case1 is searched too: where Case2 comes near the thesis' band
#: (the question is whether Case1 keeps the thesis' 68 N there); the ends 0 and 2/3 give it
#: at the two extremes (a first sweep of every fraction found Case1 flat between them)
SWEEP_CASE1 = ("1/12", "1/8", "1/6")
#: the thesis' Case2 muscle threshold and the Done-when's band around it [N]
CASE2_BAND = (63.0, 77.0)


def sweep_overrides(frac: str, limits: dict) -> list[str]:
    """#1/#3 at ``frac`` x tau_max, #2/#4/#5 as in the diagrams (the capacity readings'
    overrides, ``experiments.hip_pair_overrides``)."""
    return hip_pair_overrides(limits, float(limits["T_muscle"]),
                              float(limits["tau_conv"]) * float(Fraction(frac)),
                              float(limits["ratio_muscle"]))


def sweep_specs(cfg: Config, limits: dict, thresholds: dict | None = None) -> dict:
    """The threshold searches of the #1/#3 capacity sweep: {(fraction, model): spec},
    started around the model's baseline (a guess: it only saves runs)."""
    out = {}
    for c in SWEEP:
        for m in MUSCLE_MODELS:
            if m == "case1_muscle" and c not in SWEEP_CASE1:
                continue
            base = (thresholds or {}).get(m, {}).get("threshold")
            out[(c, m)] = threshold_spec(cfg, m, sweep_overrides(c, limits),
                                         lo=min(cfg.lo, 10.0), guess=base)
    return out


def _fails_at(row: dict, F: float) -> bool | None:
    """Whether ``F`` fails by a search's bracket (its runs pass below and fail above one
    threshold, as the search assumes); None when ``F`` lies inside the bracket."""
    a, b = row["threshold"], row["lowest_failure"]
    if b is not None and b <= F:
        return True
    if a is not None and a >= F:
        return False
    return None


def sweep_rows(specs: dict, res: dict, limits: dict, baseline: dict, rows: dict) -> list:
    """The sweep as rows by capacity, from 0 (the ``no_hip_pairs`` variant in ``rows``, the
    limits variants' rows) to 2/3 (the diagrams' ``baseline`` threshold rows): each with the
    fraction, #1/#3's maximum torque, the threshold, failure time and 75 N outcome per
    model, and where it comes from."""
    tau = float(limits["tau_conv"])
    by = {}
    for (c, m), spec in specs.items():
        by.setdefault(c, {})[m] = threshold_row(res[(c, m)], spec)
    cut = rows.get("no_hip_pairs") or {}
    ends = [("0", "no_hip_pairs",
             {m: dict(threshold=cut["thresholds"][m], failed_at=cut["failed_at"].get(m),
                      lowest_failure=cut.get("lowest_failure", {}).get(m))
              for m in MUSCLE_MODELS if m in cut.get("thresholds", {})}),
            (str(Fraction(limits["T_muscle"] / tau).limit_denominator(100)), "the diagrams",
             {m: baseline.get(m) for m in MUSCLE_MODELS})]
    pts = [(c, "sweep", by[c]) for c in SWEEP if c in by]
    out = []
    for c, src, r in sorted([ends[0]] + pts + [ends[1]], key=lambda e: float(Fraction(e[0]))):
        if not any(r.values()):
            continue
        out.append(dict(fraction=c, tau_max_fraction=float(Fraction(c)),
                        T_hip_Nm=tau * float(Fraction(c)), source=src,
                        thresholds={m: (r.get(m) or {}).get("threshold") for m in r},
                        failed_at={m: (r.get(m) or {}).get("failed_at") for m in r},
                        fails_75N={m: None if not r.get(m) else _fails_at(r[m], CASE2_F)
                                   for m in r}))
    return out


def band_capacity(rows: list, model: str = "case2_muscle", edges=CASE2_BAND) -> list:
    """The #1/#3 capacities [fraction of tau_max] at which ``model``'s threshold first
    crosses each force in ``edges``, by linear interpolation between the measured neighbours
    (None where the sweep does not cross it)."""
    pts = [(r["tau_max_fraction"], r["thresholds"].get(model)) for r in rows
           if r["thresholds"].get(model) is not None]
    out = []
    for edge in edges:
        x = None
        for (c0, t0), (c1, t1) in zip(pts, pts[1:]):
            if (t0 - edge) * (t1 - edge) <= 0 and t0 != t1:
                x = c0 + (edge - t0) * (c1 - c0) / (t1 - t0)
                break
        out.append(x)
    return out


def overflow_tau_par_only(T2, tau_par_knee, M2, M13):
    """Fig. 3.8 read as "only F_parallel's knee torque overflows to #3": #2 keeps its 2-norm
    share of the rest (clipped to M2, as #4/#5 are), takes of tau_par what its capacity has
    left, and #3 gets the remainder of tau_par (within M13), T1 = -T3. Returns (T2*, T1, T3);
    the diagrams' rule is ``blocks.leg.allocation.knee_overflow``."""
    def clip(v, m):
        return m if v > m else (-m if v < -m else v)
    s = clip(float(T2), M2)
    t2 = clip(s + float(tau_par_knee), M2)
    t3 = clip(float(tau_par_knee) - (t2 - s), M13)
    return t2, -t3, t3


def routing_readings(runs: dict, limits: dict, model: str = "case2_muscle") -> list[dict]:
    """Per passing figure run of ``model`` (after the onset): #2's 2-norm share of the joint torques
    less F_parallel's, against its capacity M2; the largest difference between the
    diagrams' overflow rule and :func:`overflow_tau_par_only` in T2 and T3; the knee torque
    the allocation asks of #3 (the overflow beyond M2, as a fraction of tau_max); and the
    knee torque the #1/#3 wires actually put on the knee, r_j (f_e3 - f_f3)."""
    from legcosim.blocks.leg.allocation import allocate, knee_overflow

    M = [float(v) for v in limits["T_muscle_hip_vec"]]
    M13 = min(M[3], M[4])
    r_j, tau = float(limits["r_j"]), float(limits["tau_conv"])
    out = []
    for (m, F), r in sorted(runs.items()):
        tr = r["traces"]
        need = ["tau_st.y[0]", "tau_st.y[1]", "force.tau_par[0]", "force.tau_par[1]",
                "alloc_st.T[4]", "mus_st.f[7]", "mus_st.f[8]"]
        if m != model or F <= 0.0 or r["status"] != "ok" or \
                any(c not in tr.columns for c in need):
            continue
        w = tr["time"].to_numpy() >= T_ON - 1e-12
        if not w.any():
            continue
        ta = tr[need[0:2]].to_numpy()[w]
        tp = tr[need[2:4]].to_numpy()[w]
        share = np.array([allocate(a_ - p_, M[:3], "mono_bi", True, saturate_=False)[1]
                          for a_, p_ in zip(ta, tp)])
        cur = np.array([knee_overflow(s_, p_, M[1], M13) for s_, p_ in zip(share, tp[:, 1])])
        alt = np.array([overflow_tau_par_only(s_, p_, M[1], M13)
                        for s_, p_ in zip(share, tp[:, 1])])
        want = share + tp[:, 1]
        ask = np.abs(want - np.clip(want, -M[1], M[1]))
        knee13 = r_j * (tr["mus_st.f[7]"].to_numpy() - tr["mus_st.f[8]"].to_numpy())[w]
        out.append(dict(model=m, F=float(F), status=r["status"],
                        share_peak_of_M2=float(np.abs(share).max() / M[1]),
                        rules_max_diff_Nm=float(np.abs(cur - alt).max()),
                        asked_of_3_peak_Nm=float(ask.max()),
                        asked_of_3_peak_tau_max=float(ask.max() / tau),
                        commanded_T3_peak_Nm=float(np.abs(tr["alloc_st.T[4]"].to_numpy()[w]).max()),
                        wires_13_knee_peak_Nm=float(np.abs(knee13).max()), M13_Nm=M13))
    return out


def diagrams_row(sweep: list, key: str):
    """``key`` of the sweep row at the diagrams' own #1/#3 capacity (None if it is missing)."""
    return next((r[key] for r in sweep if r["source"] == "the diagrams"), None)


def routing_text(rows: list, var: dict, sweep: list) -> list[str]:
    """The report's paragraph on two readings of how #1/#3 take the knee (from
    :func:`routing_readings`)."""
    Fs = "/".join(f"{r['F']:g}" for r in rows)
    top = max(rows, key=lambda r: r["F"])
    share = max(r["share_peak_of_M2"] for r in rows)
    diff = max(r["rules_max_diff_Nm"] for r in rows)
    un = ((var.get("hip_pairs_uncommanded") or {}).get("thresholds") or {}).get("case2_muscle")
    cut = ((var.get("no_hip_pairs") or {}).get("thresholds") or {}).get("case2_muscle")
    diag = diagrams_row(sweep, "tau_max_fraction")
    L = [f"**Two readings of how #1/#3 take the knee**, measured in the Case2 muscle runs at "
         f"{Fs} N (`details.json` `case2_limits.routing`):\n",
         "| F [N] | #2's share of the rest / M2 | asked of #3 [N m] | [tau_max] | #3 "
         "commanded [N m] | #1/#3 wires on the knee [N m] |", "|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        L.append(f"| {r['F']:g} | {r['share_peak_of_M2']:.2f} | {r['asked_of_3_peak_Nm']:.2f} | "
                 f"{r['asked_of_3_peak_tau_max']:.3f} | {r['commanded_T3_peak_Nm']:.2f} | "
                 f"{r['wires_13_knee_peak_Nm']:.2f} |")
    L.append("")
    a = ("*Sec. 3.4.3/3.5: commanded torques, no elastic sharing.* In the thesis each wire "
         "motor's external torque is its commanded muscle torque, and the joints deflect by "
         "the sum of the torque errors (Eq. 3.50-3.55): #3 gives the knee what the "
         "allocation asks of it, and nothing carries the shortfall of a saturated e2/f2 "
         "unless the allocation routes it. Here the leg is a multibody plant: a deflected "
         "knee stretches every position-held wire, so #1/#3 also take load they were not "
         f"asked for (at {top['F']:g} N their wires put {top['wires_13_knee_peak_Nm']:.2f} N m "
         f"on the knee, {top['commanded_T3_peak_Nm']:.2f} N m commanded).")
    if un is not None:
        a += (f" That elastic share alone carries Case2 to {un:.1f} N (`hip_pairs_uncommanded`)"
              + (f"; with #3 neither commanded nor held (wires slack: `no_hip_pairs`) it is "
                 f"{cut:.1f} N" if cut is not None else "") + ".")
    if diag is not None:
        ok = top["asked_of_3_peak_tau_max"] < diag
        a += (f" The commanded path alone asks of #3 at most {top['asked_of_3_peak_tau_max']:.3f}"
              f" tau_max at {top['F']:g} N, " + ("within" if ok else "beyond")
              + f" the diagrams' {diag:.3f}"
              + (": in the thesis' structure #3 would deliver it and carry the knee as well, "
                 "so the structural difference does not by itself bring Case2 down to the "
                 "thesis; what would is a #1/#3 capacity near that request, the value the "
                 "capacity sweep above measures." if ok else "."))
    a += (" A wire that gives exactly its commanded torque (a force source without the elastic "
          "share) is not run: the muscle blocks have one stiffness for every wire, and it "
          "enters the reference filter of Eq. 3.44.")
    b = ("*Fig. 3.8 read as \"only F_parallel's knee torque overflows to #3\"* (#2 keeps its "
         "2-norm share of the rest, clipped, and #3 gets what is left of tau_par): this differs "
         "from the diagrams' rule (#3 gets the knee demand beyond M2) only while #2's share "
         f"of the rest alone exceeds M2. In these runs that share peaks at {share:.2f} M2, " +
         ("so both rules give the same T2 and T3 at every step (largest difference "
          f"{diff:.1e} N m, rounding): identical here; no threshold run is needed."
          if share < 1.0 and diff < 1e-9 else
          f"and the two rules differ by up to {diff:.2g} N m in these runs."))
    L += [a + "\n", b + "\n"]
    return L


def sweep_text(rows: list, thesis: dict, fig: str | None = None) -> list[str]:
    """The report's paragraph on the #1/#3 capacity sweep (``sweep_rows``)."""
    def f(v, spec=".1f"):
        return "–" if v is None else format(v, spec)

    def yn(v):
        return "–" if v is None else ("fails" if v else "passes")

    def frac(x):
        return str(Fraction(x).limit_denominator(12))
    diag = diagrams_row(rows, "tau_max_fraction")
    kept = frac(diag) if diag else "capacity"
    L = [f"**The capacity of #1/#3** (`details.json` `case2_limits.capacity_sweep`). The one "
         "value of #1/#3 the thesis leaves out that moves Case2 is their capacity. Here #1/#3 "
         "get a fraction of tau_max (their allocation maximum and, through the same motor "
         f"and pulley, their gear), while #2/#4/#5 keep the diagrams' {kept}; thresholds [N] "
         f"(thesis: Case1 {thesis['case1_muscle']:g}, Case2 {thesis['case2_muscle']:g}):\n",
         "| #1/#3 capacity [tau_max] | [N m] | Case1 muscle | Case2 muscle | Case2 at "
         # the 75 N outcome from the search's bracket (runs pass below one threshold)
         f"{CASE2_F:g} N (by the bracket) | Case2 just above its threshold fails at [s] |",
         "|---|---:|---:|---:|---|---:|"]
    for r in rows:
        src = {"no_hip_pairs": " (`no_hip_pairs`)", "the diagrams": " (the diagrams)"}.get(
            r["source"], "")
        t = r["thresholds"]
        L.append(f"| {r['fraction']}{src} | {r['T_hip_Nm']:.2f} | {f(t.get('case1_muscle'))} | "
                 f"{f(t.get('case2_muscle'))} | {yn(r['fails_75N'].get('case2_muscle'))} | "
                 f"{f(r['failed_at'].get('case2_muscle'), '.2f')} |")
    L.append("")
    if fig:
        L += [f"![thresholds against the #1/#3 capacity]({fig})\n",
              "*Muscle thresholds against the capacity of #1/#3; the band is the thesis' "
              "Case2 within 10 %.*\n"]
    lo, hi = band_capacity(rows)
    (mid,) = band_capacity(rows, edges=(thesis["case2_muscle"],))
    inside = [r for r in rows if r["thresholds"].get("case2_muscle") is not None and
              CASE2_BAND[0] <= r["thresholds"]["case2_muscle"] <= CASE2_BAND[1]]
    c1 = [r["thresholds"].get("case1_muscle") for r in inside
          if r["thresholds"].get("case1_muscle") is not None]
    from .experiments import READINGS
    hips = [h for _, _, h in READINGS.values()] + ([diag] if diag else [])
    out = []
    if inside and (lo is None or hi is None):
        out.append("Case2 lies within " f"{CASE2_BAND[0]:g}-{CASE2_BAND[1]:g} N at #1/#3 "
                   "capacities of " + ", ".join(r["fraction"] for r in inside)
                   + " tau_max (the sweep does not reach both edges of the band).")
    elif lo is not None and hi is not None:
        out.append(f"Case2 lies within {CASE2_BAND[0]:g}-{CASE2_BAND[1]:g} N only for #1/#3 "
                   f"capacities between about {lo:.3f} and {hi:.3f} tau_max (interpolated "
                   "between the measured neighbours)"
                   + (f", {lo / diag:.0%}-{hi / diag:.0%} of the other muscles' {frac(diag)}"
                      if diag else "")
                   + (f"; {thesis['case2_muscle']:g} N at about {mid:.3f}" if mid else "")
                   + (f"; there Case1 stays at {min(c1):.1f}"
                      + (f"-{max(c1):.1f}" if max(c1) > min(c1) else "") + " N" if c1 else "")
                   + ".")
        (c75,) = band_capacity(rows, edges=(CASE2_F,))
        if c75 is not None:
            out.append(f"Case2 fails at {CASE2_F:g} N, as in the thesis, only below about "
                       f"{c75:.3f} tau_max.")
    else:
        out.append("The sweep does not cross the thesis' Case2 band.")
    diag_inside = any(r["source"] == "the diagrams" for r in inside)
    out.append("No sentence of the thesis gives #1/#3 a capacity: Sec. 3.3.1 and Fig. 3.8 "
               "route F_parallel's knee torque and the knee overflow to them and Eq. 3.30 sets "
               "T1 = -T3, but Table 4.3 and Eq. 4.6 size only three-muscle sets, and every "
               "reading of that rule for five muscles gives #1/#3 between "
               f"{frac(min(hips))} and {frac(max(hips))} (`capacity_readings`)."
               + (f" The diagrams' {kept} already puts Case2 within 10 % of the thesis."
                  if diag_inside else
                  " The thesis' Case2 (within 10 %) is therefore reachable only by fitting a "
                  "second parameter (the #1/#3 capacity, to Case2 muscle) beside the one "
                  "calibrated gear.N_conv, which the rule of one calibrated value forbids; the "
                  f"diagrams keep {kept}."))
    L.append(" ".join(out) + "\n")
    return L
