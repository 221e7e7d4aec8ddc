"""What limits the Case2 muscle leg: the thesis' pieces checked one by one (issue #9).

The thesis' Case2 muscle leg carries 70 N, only 2 N more than its Case1 (68 N), while its
conventional leg gains 28 % from Case1 to Case2. Ours gains about as much in both models and
carries 84 N in Case2. The text names three pieces that could hold the Case2 muscle leg back;
each is measured here, not fitted:

* **muscle elasticity** (Sec. 4.3.1, 4.4.1: the muscle leg is softer, it "deflects more at the
  force onset because of the elasticity of muscles"): the hip deflection in the first 0.1 s
  after the onset, muscle against conventional at the same force (``onset_deflection``), and
  the muscle thresholds with the wire stiffness K ten times lower and higher (variants
  ``soft_wires`` / ``stiff_wires``; the thesis gives no K);
* **the knee in Case2** (the knee bends to ~22 deg; Fig. 4.10/4.11: "for 75 N none of the
  methods keep the posture"): which stance wire motors sit at their current limit in the
  Case2 muscle run at 75 N and when (``current_limits``), and how much of its capacity the
  hip-knee pair #3 uses there;
* **the hip pairs #1/#3 of the stance leg** (Sec. 3.3.1, Fig. 3.8): the thresholds with
  the allocation giving #3 no torque but its wires kept (``hip_pairs_uncommanded``), and
  with #1/#3 removed (``no_hip_pairs``: the allocation gives them nothing and their four
  motors carry no current, so their wires go slack; the rest of the routing is unchanged),
  and, in ``repro/hip_pairs.py``, the muscle thresholds as a function of the one value of
  #1/#3 the thesis leaves out, their capacity, and two readings of how #1/#3 take the knee.
"""
from __future__ import annotations

import numpy as np

from .experiments import SENSITIVITY_MODELS as MUSCLE_MODELS
from .experiments import (CASE2_F, HIP_MOTORS, STANCE_MOTORS, T_ON, Config,  # noqa: F401
                          threshold_row, threshold_spec)
from .hip_pairs import routing_text, sweep_text
#: the window after the onset in which the onset deflection is taken [s]
ONSET_WINDOW = 0.1
#: the factor of the wire-stiffness variants
K_FACTOR = 10.0
#: stand-ins for "nothing" where a value must be > 0: the allocation maximum of #1/#3 [N m]
#: and their motors' current limit [A] (1e-6 A is 3e-8 N m at the rotor)
NO_TORQUE = 1.0e-3
NO_CURRENT = 1.0e-6


def variants(limits: dict) -> dict:
    """{name: (what it is, models, --set overrides)}; ``limits``: ``read_limits()``."""
    T = float(limits["T_muscle"])
    K = float(limits["K_wire"])
    cut = f"alloc_st.T_max=[{T!r}, {T!r}, {T!r}, {NO_TORQUE!r}, {NO_TORQUE!r}]"
    return {
        "no_hip_pairs": (
            "#1/#3 removed: the allocation gives them nothing and their motors carry no "
            "current, so their wires go slack; F_parallel's knee torque still goes to #2 "
            "(Sec. 3.3.1), its overflow nowhere",
            MUSCLE_MODELS, [cut] + [f"{m}.i_max={NO_CURRENT!r}" for m in HIP_MOTORS]),
        "hip_pairs_uncommanded": (
            "#1/#3 kept as wires (pretensioned, position-held) but the allocation gives #3 "
            "no torque: neither F_parallel's knee torque nor the knee overflow",
            ("case2_muscle",), [cut]),
        "soft_wires": (f"wire stiffness K / {K_FACTOR:g} (K = {K / K_FACTOR:g} N/m)",
                       MUSCLE_MODELS, [f"muscle.K={K / K_FACTOR!r}"]),
        "stiff_wires": (f"wire stiffness K x {K_FACTOR:g} (K = {K * K_FACTOR:g} N/m)",
                        MUSCLE_MODELS, [f"muscle.K={K * K_FACTOR!r}"]),
    }


def limits_specs(cfg: Config, limits: dict, thresholds: dict | None = None) -> dict:
    """The threshold searches of every variant: {(name, model): spec}; the search starts
    around the model's baseline (a guess: it only saves runs)."""
    out = {}
    for name, (_, models, ov) in variants(limits).items():
        for m in models:
            base = (thresholds or {}).get(m, {}).get("threshold")
            out[(name, m)] = threshold_spec(cfg, m, ov, lo=min(cfg.lo, 10.0), guess=base)
    return out


def limits_rows(specs: dict, res: dict, limits: dict) -> dict:
    """{name: dict(what, overrides, thresholds {model: N}, failed_at {model: s})}."""
    v = variants(limits)
    out = {}
    for (name, m), spec in specs.items():
        row = out.setdefault(name, dict(what=v[name][0], overrides=list(spec.overrides),
                                        thresholds={}, failed_at={}, lowest_failure={}))
        r = threshold_row(res[(name, m)], spec)
        for k in ("threshold", "failed_at", "lowest_failure"):
            row["thresholds" if k == "threshold" else k][m] = r[k]
    return out


def hip_error_mm(traces) -> np.ndarray:
    return 1e3 * np.hypot(traces["hip.x"].to_numpy() - traces["ref.x"].to_numpy(),
                          traces["hip.z"].to_numpy() - traces["ref.z"].to_numpy())


def onset_deflection(runs: dict, window: float = ONSET_WINDOW) -> list[dict]:
    """Sec. 4.4.1: max |hip - ref| (mm) over [t_on, t_on + window] of the conventional and
    the muscle leg at every force both have a figure run for, per case."""
    from .experiments import FIGURE_RUNS

    rows = []
    for case in ("case1", "case2"):
        conv, mus = f"{case}_conventional", f"{case}_muscle"
        for F in sorted({float(F) for m, F in FIGURE_RUNS[case] if m == conv}):
            a, b = runs.get((conv, F)), runs.get((mus, F))
            if a is None or b is None:
                continue
            row = dict(case=case, F=F)
            for key, r in (("conventional_mm", a), ("muscle_mm", b)):
                tr = r["traces"]
                t = tr["time"].to_numpy()
                w = (t >= T_ON - 1e-12) & (t <= T_ON + window + 1e-12)
                row[key] = float(hip_error_mm(tr)[w].max()) if np.any(w) else None
            rows.append(row)
    return rows


def onset_claims(rows: list[dict]) -> list[tuple]:
    """(claim, holds) per case: the muscle leg deflects more at the onset at every force."""
    out = []
    for case in ("case1", "case2"):
        rs = [r for r in rows if r["case"] == case and None not in
              (r["conventional_mm"], r["muscle_mm"])]
        if rs:
            Fs = "/".join(f"{r['F']:g}" for r in rs)
            out.append((f"{case}: the muscle leg deflects more than the conventional in the "
                        f"first 0.1 s after the onset (Sec. 4.4.1; {Fs} N)",
                        all(r["muscle_mm"] > r["conventional_mm"] for r in rs)))
    return out


def intervals(t: np.ndarray, mask: np.ndarray, min_len: float = 0.002) -> list[list[float]]:
    """[[t0, t1], ...] of the runs of True in ``mask`` lasting at least ``min_len``."""
    out, start = [], None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if start is not None and (not m or k == len(mask) - 1):
            end = k if m else k - 1
            if t[end] - t[start] >= min_len:
                out.append([float(t[start]), float(t[end])])
            start = None
    return out


def current_limits(traces, i_max: float, rel: float = 1e-3) -> dict:
    """{motor: [[t0, t1], ...]}: when each stance motor's current sits at its limit (within
    ``rel``: the current approaches the clipped value through the winding's L/R)."""
    t = traces["time"].to_numpy()
    out = {}
    for m in STANCE_MOTORS:
        c = f"{m}.i"
        if c in traces.columns:
            iv = intervals(t, np.abs(traces[c].to_numpy()) >= i_max * (1.0 - rel))
            if iv:
                out[m] = iv
    return out


def case2_wires(runs: dict, limits: dict) -> dict | None:
    """The Case2 muscle run at 75 N: motors at their current limit, the peak torque the
    allocation gives the hip-knee pair #3 after the onset (and #3's maximum), the knee angle
    range, the failure time."""
    r = runs.get(("case2_muscle", CASE2_F))
    if r is None:
        return None
    tr = r["traces"]
    t = tr["time"].to_numpy()
    after = t >= T_ON - 1e-12
    T3 = tr["alloc_st.T[4]"].to_numpy()[after] if "alloc_st.T[4]" in tr.columns else None
    knee = np.degrees(tr["ik_st.q[1]"].to_numpy()) if "ik_st.q[1]" in tr.columns else None
    return dict(F=CASE2_F, status=r["status"], failed_at=r["failed_at"],
                current_limit=current_limits(tr, float(limits["i_max"])),
                T3_peak_Nm=None if T3 is None or not T3.size else float(np.abs(T3).max()),
                M13_Nm=float(limits["T_hip"]),
                knee_deg=None if knee is None else [float(knee.min()), float(knee.max())],
                max_error_mm=float(hip_error_mm(tr).max()))


WIRE_NAMES = {"m_e4": "e4", "m_f4": "f4", "m_e2": "e2", "m_f2": "f2", "m_e5": "e5",
              "m_st_e1": "e1", "m_st_f1": "f1", "m_st_e3": "e3", "m_st_f3": "f3",
              "m_st_ank": "ankle motor", "m_st_kne": "knee motor"}


def limits_text(details: dict, thr: dict, thesis: dict) -> list[str]:
    """The report's section on the Case2 muscle limit, from ``details``."""
    lim = details.get("case2_limits") or {}
    rows = lim.get("onset_deflection") or []
    var = lim.get("variants") or {}
    wires = lim.get("case2_wires")
    sweep = (lim.get("capacity_sweep") or {}).get("rows") or []
    routing = lim.get("routing") or []
    if not (rows or var or wires or sweep or routing):
        return []

    def f(v, spec=".1f"):
        return "–" if v is None else format(v, spec)
    def gain(d, k):
        a_, b_ = d.get(f"case1_{k}"), d.get(f"case2_{k}")
        return None if not a_ or b_ is None else 100.0 * (b_ / a_ - 1.0)
    ours = [f"{k} {gain(thr, k):+.0f} %" for k in ("conventional", "muscle")
            if gain(thr, k) is not None]
    L = ["## What limits the Case2 muscle leg: the thesis' pieces, measured\n",
         f"The thesis' muscle leg gains {gain(thesis, 'muscle'):.0f} % from Case1 to Case2 "
         f"and its conventional leg {gain(thesis, 'conventional'):.0f} %; here: "
         + ", ".join(ours)
         + ". Each piece of the text that could hold the Case2 muscle leg back is measured "
         "below; nothing is fitted (`details.json` `case2_limits`).\n"]
    a = L.append
    knee_sat = bool(wires) and any(iv[0][0] < T_ON + 0.05 for m, iv in
                                   wires["current_limit"].items() if m in ("m_e2", "m_f2"))
    if rows:
        a("**Elasticity at the onset** (Sec. 4.4.1: the muscle leg deflects more than the "
          "conventional one when the force comes on). Max |hip - ref| in the first "
          f"{ONSET_WINDOW:g} s after the onset [mm], at the forces of Fig. 4.6/4.7 and "
          "4.10/4.11:\n")
        a("| case | F [N] | conventional | muscle |")
        a("|---|---:|---:|---:|")
        for r in rows:
            a(f"| {r['case']} | {r['F']:g} | {f(r['conventional_mm'], '.3f')} | "
              f"{f(r['muscle_mm'], '.3f')} |")
        a("")
        peak = max((max(r["conventional_mm"], r["muscle_mm"]) for r in rows
                    if None not in (r["conventional_mm"], r["muscle_mm"])), default=None)
        claims = dict(onset_claims(rows))
        held = [c.split(":")[0].capitalize() for c, h in claims.items() if h]
        a("The thesis' claim holds in " + (" and ".join(held) if held else "neither case")
          + ". "
          + ("In Case2 the knee pair e2/f2 is at its current limit right after the onset "
             "(below), so the muscle leg gives a little there. "
             if "Case2" in held and knee_sat else "")
          + "The muscle reference feeds the wire stretch forward (Eq. 3.44-3.46: x = r theta + "
          "dx with m dx'' + B dx' + K dx = f), so a wire is stretched by f/K before the load "
          "arrives, and every motor holds its wire with a position loop and a disturbance "
          "observer: the leg is only as soft as those loops are slow."
          + (f" The onset deflections stay below {peak:.2f} mm in both models, far below the "
             "1 cm criterion.\n" if peak is not None and peak < 1.0 else "\n"))
    if wires:
        cl = wires["current_limit"]
        txt = "; ".join(WIRE_NAMES.get(m, m) + " "
                        + ", ".join(f"{a_:.2f}-{b_:.2f} s" for a_, b_ in iv)
                        for m, iv in cl.items()) or "none"
        outcome = "passes" if wires["status"] == "ok" else \
            "fails at " + f(wires["failed_at"], ".2f") + " s"
        a(f"**The knee in Case2** (Case2 muscle at {wires['F']:g} N, knee "
          f"{f(wires['knee_deg'][0] if wires['knee_deg'] else None)}-"
          f"{f(wires['knee_deg'][1] if wires['knee_deg'] else None)} deg; "
          f"{outcome}, "
          f"max hip error {wires['max_error_mm']:.1f} mm). Stance motors at the current limit "
          "(within 0.1 %): "
          f"{txt}. The hip-knee pair #3 takes at most {f(wires['T3_peak_Nm'], '.2f')} N m of "
          f"its {wires['M13_Nm']:.2f} N m (the knee overflow beyond e2/f2 and F_parallel's "
          "knee torque, Fig. 3.8).\n")
    if var:
        a("**Thresholds with one piece changed** [N] (thesis: Case1 "
          f"{thesis['case1_muscle']:g}, Case2 {thesis['case2_muscle']:g}):\n")
        a("| variant | Case1 muscle | Case2 muscle |")
        a("|---|---:|---:|")
        a(f"| the diagrams | {f(thr.get('case1_muscle'))} | {f(thr.get('case2_muscle'))} |")
        for name, r in var.items():
            t = r["thresholds"]
            a(f"| `{name}`: {r['what']} | {f(t.get('case1_muscle'))} | "
              f"{f(t.get('case2_muscle'))} |")
        a("")
        a(_verdict(var, thr, thesis))
    if sweep:
        L += sweep_text(sweep, thesis, (details.get("figures") or {}).get("hip_pair_capacity"))
    if routing:
        L += routing_text(routing, var, sweep)
    return L


def _verdict(var: dict, thr: dict, thesis: dict) -> str:
    """The conclusion the variants' numbers support (conditioned on them)."""
    def get(name, m):
        return ((var.get(name) or {}).get("thresholds") or {}).get(m)
    c1, c2 = thr.get("case1_muscle"), thr.get("case2_muscle")
    out = []
    un = get("hip_pairs_uncommanded", "case2_muscle")
    n1, n2 = get("no_hip_pairs", "case1_muscle"), get("no_hip_pairs", "case2_muscle")
    if un is not None and c2 is not None:
        out.append(f"With #3 given no torque Case2 carries {un:.1f} N (the diagrams: {c2:.1f} N): "
                   + ("the knee overflow rule is not what carries the leg; the #1/#3 wires, "
                      "held in place by their unsaturated motors, take the knee's shortfall "
                      "elastically (a deflected joint stretches them, Eq. 3.52/3.54)."
                      if abs(un - c2) <= 0.05 * c2 else "the knee overflow rule matters."))
    if None not in (n1, n2, c1, c2):
        band = n2 <= thesis["case2_muscle"] <= c2
        ft = ((var.get("no_hip_pairs") or {}).get("failed_at") or {}).get("case2_muscle")
        out.append(f"Without #1/#3 the legs carry {n1:.1f} (Case1) and {n2:.1f} N (Case2"
                   + (f"; just above it the Case2 leg fails at t = {ft:.2f} s"
                      + (", mid-step at the bent knee: the kind of limit the thesis' small "
                         "gain from Case1 to Case2 suggests" if ft < 0.8 else "") if ft else "")
                   + ")"
                   + (f": the thesis' {thesis['case2_muscle']:g} N lies between the stance leg "
                      "with and without its hip pairs" if band else "") + "."
                   + (f" In Case1 they change the threshold by {n1 - c1:+.1f} N only (the leg "
                      "fails at the ankle at the end of the step, which #3 does not reach); "
                      f"in Case2 by {n2 - c2:+.1f} N: there the knee, which needs an extending "
                      "torque that the one-way e5 cannot give, is the joint they carry."
                      if abs(n1 - c1) <= 0.05 * c1 and n2 < 0.9 * c2 else "")
                   + (" How much of the knee the thesis' #1/#3 carried, the text does not say "
                      "(no capacity, stiffness or pretension is given for them)." if band else ""))
    ks = [(get(n, "case1_muscle"), get(n, "case2_muscle")) for n in ("soft_wires", "stiff_wires")]
    if all(None not in k for k in ks) and None not in (c1, c2):
        lo2 = min(k[1] for k in ks)
        out.append(f"A hundredfold range of wire stiffness moves Case2 between "
                   f"{min(lo2, c2):.1f} and {max(max(k[1] for k in ks), c2):.1f} N and Case1 "
                   f"between {min(min(k[0] for k in ks), c1):.1f} and "
                   f"{max(max(k[0] for k in ks), c1):.1f} N"
                   + (": elasticity does not bring Case2 down to the thesis."
                      if lo2 > 1.1 * thesis["case2_muscle"] else "."))
    closes = [n for n, r in var.items()
              if all(r["thresholds"].get(m) is not None and
                     abs(r["thresholds"][m] / thesis[m] - 1) <= 0.10 for m in MUSCLE_MODELS)]
    out.append("Variants that put both muscle thresholds within 10 % of the thesis: "
               + (", ".join(f"`{n}`" for n in closes) if closes else "**none**")
               + ". None is adopted: each is a measurement of what a piece does, not a reading "
               "of the thesis that fixes a value.")
    return " ".join(out) + "\n"
