"""Metrics of ``legcosim reproduce`` computed from run traces: tracking error, hip
deflection, Sec. 4.3.2's with/without-e5 comparison, actuator saturation along the step,
static load capacity and the force polytopes."""
from __future__ import annotations

import math

import numpy as np

from legcosim.blocks.leg.kinematics import L1, L2

from .experiments import MONO, T_ON

def tracking_error_mm(traces, t_from: float = 0.0) -> float:
    """max |hip - ref| (Euclidean, mm) over t >= t_from."""
    m = traces["time"].to_numpy() >= t_from - 1e-12
    dx = traces["hip.x"].to_numpy()[m] - traces["ref.x"].to_numpy()[m]
    dz = traces["hip.z"].to_numpy()[m] - traces["ref.z"].to_numpy()[m]
    if dx.size == 0:
        return float("nan")
    return float(1e3 * np.max(np.hypot(dx, dz)))


def deflection(traces, t0: float, t1: float) -> dict:
    """max |dx|, max |dz| (mm) and the signed dx, dz at t1 over [t0, t1]."""
    t = traces["time"].to_numpy()
    m = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if not np.any(m):
        return dict(max_dx_mm=None, max_dz_mm=None, dx_end_mm=None, dz_end_mm=None)
    dx = 1e3 * (traces["hip.x"].to_numpy()[m] - traces["ref.x"].to_numpy()[m])
    dz = 1e3 * (traces["hip.z"].to_numpy()[m] - traces["ref.z"].to_numpy()[m])
    return dict(max_dx_mm=float(np.max(np.abs(dx))), max_dz_mm=float(np.max(np.abs(dz))),
                dx_end_mm=float(dx[-1]), dz_end_mm=float(dz[-1]))


def _window_end(a: dict, b: dict) -> float:
    """The end of Sec. 4.3.2's common window: the first failure of either run (the end of the
    shorter run if neither fails)."""
    fails = [r["failed_at"] for r in (a, b) if r.get("failed_at") is not None]
    if fails:
        return float(min(fails))
    return float(min(r["traces"]["time"].iloc[-1] for r in (a, b)))


def biarticular(runs: dict, forces=(80.0, 90.0)) -> dict:
    """results.json ``biarticular``: for each force, Case1 without (case1_mono_only) and with
    e5 (case1_muscle). ``common_window``: max |hip.x - ref.x| and max |hip.z - ref.z| (mm)
    from the force's onset to the first failure of either leg (``window_s``; the window
    ``self_stability`` uses, before a leg collapses), the comparable headline;
    ``whole_step``: max |dx| over the whole step (runs with fail.stop=false go on after
    failing). Each with the failure time (None if the run passes)."""
    out = {}
    for F in forces:
        a, b = runs.get((MONO, float(F))), runs.get(("case1_muscle", float(F)))
        row = {}
        if a is not None and b is not None:
            w1 = _window_end(a, b)
            cw = dict(window_s=[T_ON, w1])
            for key, r in (("mono_only", a), ("mono_bi", b)):
                d = deflection(r["traces"], T_ON, w1)
                cw[key] = dict(max_abs_dx_mm=d["max_dx_mm"], max_abs_dz_mm=d["max_dz_mm"],
                               failed_at_s=r["failed_at"])
            row["common_window"] = cw
        whole = {}
        for key, model in (("mono_only", MONO), ("mono_bi", "case1_muscle")):
            r = runs.get((model, float(F)))
            if r is None:
                continue
            tr = r["traces"]
            dx = 1e3 * (tr["hip.x"].to_numpy() - tr["ref.x"].to_numpy())
            whole[key] = dict(max_abs_dx_mm=float(np.max(np.abs(dx))) if dx.size else None,
                              failed_at_s=r["failed_at"])
        if whole:
            row["whole_step"] = whole
        out[f"{F:g}"] = row
    return out


def self_stability(runs: dict) -> list[dict]:
    """Sec. 4.3.2: the leg without (case1_mono_only) and with e5 (case1_muscle) at the same
    force, compared over the common window from the force's onset to the first failure of
    either (before a leg collapses), and over the whole step."""
    rows = []
    for F in sorted({F for (m, F) in runs if m == MONO and F > 0}):
        a, b = runs.get((MONO, F)), runs.get(("case1_muscle", F))
        if a is None or b is None:
            continue
        w1 = _window_end(a, b)
        rows.append(dict(F=F, window_s=[T_ON, w1],
                         without_e5=dict(status=a["status"], failed_at=a["failed_at"],
                                         **deflection(a["traces"], T_ON, w1)),
                         with_e5=dict(status=b["status"], failed_at=b["failed_at"],
                                      **deflection(b["traces"], T_ON, w1))))
    return rows


#: the actuators of the static analysis; the muscle leg's knee entry is e2/f2 together with the
#: hip pairs #1/#3 that take the knee overflow (T1 = -T3), as in the diagrams
ACTUATORS = {"conventional": ("ankle motor", "knee motor"),
             "mono_bi": ("ankle mono e4/f4", "knee mono e2/f2", "biarticular e5"),
             "mono_bi_hip": ("ankle mono e4/f4", "knee e2/f2 + hip-knee e3/f3",
                             "biarticular e5")}


def saturation(traces, F: float, config: str, M, l1=L1, l2=L2) -> list[dict]:
    """Intervals after the onset in which the static torque demand tau0(t) + F g(q(t)) of the
    reference motion needs more than an actuator can give under the diagrams' allocation
    (2-norm, one-way e5 rule; ``mono_bi_hip``: with F_parallel's knee torque and the knee
    overflow beyond e2/f2 taken by #3 up to M13, M = [M4, M2, M5, M1, M3]), with the
    actuators that clip and whether e5 is slack."""
    from legcosim.blocks.leg import allocation as al

    from . import polytope as P

    t = traces["time"].to_numpy()
    m = t >= T_ON - 1e-12
    if not np.any(m):
        return []
    tt = t[m]
    q = traces[["ik_st.q[0]", "ik_st.q[1]"]].to_numpy()[m]
    tau0 = traces[["id_st.tau[0]", "id_st.tau[1]"]].to_numpy()[m]
    tau = tau0 + F * P.load_direction_torque(q, l1, l2)
    M = np.asarray(M, float)
    hip = config == "mono_bi_hip"
    cap = M[:3].copy() if hip else M
    if hip:
        tpar = F * P.parallel_torque_per_newton(q, l1, l2)
        cap[1] = M[1] + min(M[3], M[4])
    out, cur = [], None
    for k in range(len(tau)):
        if config == "conventional":
            T = tau[k]
        elif hip:
            T = al.allocate(tau[k], M, "mono_bi", True, saturate_=False, tau_par=tpar[k])[:3]
        else:
            T = al.unilateral(al.allocate_2norm(tau[k], M))
        over = np.abs(T) - cap[:T.size] > 1e-9
        if np.any(over):
            names = {ACTUATORS[config][i] for i in np.flatnonzero(over)}
            slack = config != "conventional" and T[2] == 0.0
            if cur is None:
                cur = dict(t0=float(tt[k]), t1=float(tt[k]), actuators=set(), e5_slack=False,
                           knee_deg=[], tau_start=[float(v) for v in tau[k]])
                out.append(cur)
            cur["t1"] = float(tt[k])
            cur["actuators"] |= names
            cur["e5_slack"] = cur["e5_slack"] or slack
            cur["knee_deg"].append(float(np.degrees(q[k, 1])))
        else:
            cur = None
    for c in out:
        c["actuators"] = sorted(c["actuators"])
        c["knee_deg"] = [min(c["knee_deg"]), max(c["knee_deg"])]
    return out


def _intervals_text(iv: list[dict]) -> str:
    if not iv:
        return "none"
    return "; ".join(f"{c['t0']:.2f}-{c['t1']:.2f} s: {' + '.join(c['actuators'])}"
                     + (" (e5 slack)" if c["e5_slack"] else "") for c in iv)


#: the keys of a static_analysis row that need no threshold
CAPACITY_KEYS = ("t", "ideal", "allocation", "min_ideal", "min_allocation", "at_onset_ideal",
                 "at_onset_allocation")


def static_analysis(zero_runs: dict, limits: dict, thresholds: dict, step: int = 5,
                    capacity: dict | None = None) -> dict:
    """Static load capacity along each model's step (``polytope.static_capacity``) and the
    intervals in which an actuator clips at the measured threshold. ``capacity``: this
    function's result without thresholds, computed before (the capacity needs none)."""
    from . import polytope as P

    out = {}
    spec = {"case1_conventional": ("conventional", limits["tau_conv_vec"]),
            "case2_conventional": ("conventional", limits["tau_conv_vec"]),
            "case1_muscle": ("mono_bi_hip", limits["T_muscle_hip_vec"]),
            "case2_muscle": ("mono_bi_hip", limits["T_muscle_hip_vec"]),
            MONO: ("mono_only_hip", limits["T_muscle_hip_vec"])}
    for model, run in zero_runs.items():
        cfg, M = spec[model]
        tr = run["traces"]
        if capacity is not None:
            if model not in capacity:
                continue
            row = {k: v for k, v in capacity[model].items() if k in CAPACITY_KEYS}
        else:
            t = tr["time"].to_numpy()
            m = t >= T_ON - 1e-12
            if not np.any(m):
                continue
            q = tr[["ik_st.q[0]", "ik_st.q[1]"]].to_numpy()[m][::step]
            tau0 = tr[["id_st.tau[0]", "id_st.tau[1]"]].to_numpy()[m][::step]
            cap = P.static_capacity(q, tau0, cfg, M)
            row = dict(t=t[m][::step].tolist(), ideal=cap["ideal"].tolist(),
                       allocation=cap["allocation"].tolist(),
                       min_ideal=float(cap["ideal"].min()),
                       min_allocation=float(cap["allocation"].min()),
                       at_onset_ideal=float(cap["ideal"][0]),
                       at_onset_allocation=float(cap["allocation"][0]))
        thr = (thresholds.get(model) or {}).get("threshold")
        if thr is not None and cfg != "mono_only_hip":
            row["saturation_at_threshold"] = saturation(tr, thr, cfg, M, limits["l1"],
                                                        limits["l2"])
            below = np.flatnonzero(np.asarray(row["allocation"]) < thr)
            row["capacity_below_threshold_from_s"] = float(row["t"][below[0]]) \
                if below.size else None
        out[model] = row
    return out


def polytope_data(limits: dict, zero_runs: dict) -> list[dict]:
    """Force polygons at the postures of Fig. 2.8: Case1 start/middle/end (knee 10 deg) and the
    Case2 middle (knee bent most)."""
    from legcosim.blocks.leg.kinematics import jacobian_stance

    from . import polytope as P

    deg = math.pi / 180.0
    tc, Tm = limits["tau_conv"], limits["T_muscle"]
    l1, l2 = limits["l1"], limits["l2"]
    postures = [("Case1 start: theta3 95, knee 10 deg", (95 * deg, 10 * deg)),
                ("Case1 middle: theta3 85, knee 10 deg", (85 * deg, 10 * deg)),
                ("Case1 end: theta3 75, knee 10 deg", (75 * deg, 10 * deg))]
    c2 = zero_runs.get("case2_muscle") or zero_runs.get("case2_conventional")
    if c2 is not None:
        tr = c2["traces"]
        t = tr["time"].to_numpy()
        if t[-1] >= 0.5 - 1e-9:
            k = int(np.searchsorted(t, 0.5 - 1e-9))
            q = (float(tr["ik_st.q[0]"].iloc[k]), float(tr["ik_st.q[1]"].iloc[k]))
        else:
            q = (90 * deg, 22.4 * deg)
        postures.append((f"Case2 middle: theta3 {q[0] / deg:.1f}, knee {q[1] / deg:.1f} deg",
                         q))
    out = []
    up = np.array([0.0, 1.0])
    for label, q in postures:
        J = jacobian_stance(q, l1, l2)
        polys = {}
        polys["conventional"] = P.force_polygon(q, *P.limits_box("conventional", tc), l1, l2)
        polys["mono_bi"] = P.force_polygon(q, *P.limits_box("mono_bi", Tm), l1, l2)
        polys["mono_bi_one_way"] = P.force_polygon(q, *P.limits_box("mono_bi", Tm, True),
                                                   l1, l2)
        polys["mono_bi_hip"] = P.force_polygon(
            q, *P.limits_box("mono_bi_hip", Tm, True, limits.get("T_hip", Tm)), l1, l2)
        dl = P.delivered_polygon("mono_bi", [Tm] * 3, True)
        polys["allocation_one_way"] = np.linalg.solve(J.T, dl.T).T
        vert = {k: P.ray_exit(v, np.zeros(2), up) for k, v in polys.items()}
        out.append(dict(label=label, q=q, polys=polys, vertical_max=vert))
    return out
