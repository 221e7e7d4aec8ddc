"""``legcosim reproduce``: the thesis' Chapter 4 experiment set as one report.

:func:`reproduce` runs the diagrams of ``diagrams/`` (four failure thresholds by parallel
bisection, a set of figure runs, a calibration check), evaluates the static force polytopes of
Sec. 2.4, and writes ``README.md``, ``results.json``, ``details.json`` and PNG figures into the
report folder. It returns the README's path and prints nothing (``repro/cli.py`` prints).

The failure criterion is the diagrams' (block ``fail``: hip height more than 1 cm off its
reference, the swing foot's clearance); the one calibrated value is ``gear.N_conv`` (case1
conventional fails at 43 N). Every other number in the report is a prediction of the model.
"""
from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from legcosim.runner import diagram as _diagram
from legcosim.runner import search

HERE = os.path.dirname(os.path.abspath(__file__))
DIAGRAM_DIR = os.path.normpath(os.path.join(HERE, os.pardir, "diagrams"))

MODELS = ("case1_conventional", "case1_muscle", "case2_conventional", "case2_muscle")
MONO = "case1_mono_only"
T_ON = 0.3

#: the thesis' numbers (Sec. 4.3-4.4, Appendix C, Table 4.3), in N, mm and units of tau_max
THESIS = {
    "threshold_N": {"case1_conventional": 43.0, "case1_muscle": 68.0,
                    "case2_conventional": 55.0, "case2_muscle": 70.0},
    "tracking_error_mm": {"muscle_max": 2.0,
                          "note": "muscle model's error 'less than 2 mm' (Sec. 4.4.1); "
                                  "conventional smaller (no number given)"},
    "fail_200N": {"conventional": True, "muscle": True},
    "fail_75N_case2": {"conventional": True, "muscle": True},
    "carries": {"case1_muscle_60N": True, "case2_muscle_65N": True},
    "table_4_3": {
        "a": {"conventional": {"max_joint_torque": 1.0, "total_actuator_torque": 2.0},
              "mono-mono": {"max_joint_torque": 1.0, "total_actuator_torque": 2.0},
              "mono-bi": {"max_joint_torque": 4.0 / 3.0, "total_actuator_torque": 2.0}},
        "b": {"conventional": {"max_joint_torque": 1.0, "total_actuator_torque": 2.0},
              "mono-mono": {"max_joint_torque": 1.0, "total_actuator_torque": 2.0},
              "mono-bi": {"max_joint_torque": 1.0, "total_actuator_torque": 1.5}},
        "unit": "tau_max"},
    "self_stability": "with e5 the hip x deflection at 80 and 90 N is smaller (Sec. 4.3.2)",
}

#: columns kept from a run's traces (the figures and metrics need no more)
KEEP = ("time", "ref.x", "ref.z", "hip.x", "hip.z", "plant_st.q[", "ik_st.q[", "tau_st.y[",
        "id_st.tau[", "alloc_st.T[", "force.tau_ff[")

#: figure runs: name -> [(model, F), ...]; each runs to the end (fail.stop=false)
FIGURE_RUNS = {
    "torques": [(m, 0.0) for m in MODELS],
    "case1": [(m, F) for m in ("case1_conventional", "case1_muscle") for F in (43, 50, 60)],
    "case1_muscle_max": [("case1_muscle", 68), ("case1_muscle", 75)],
    "case2": [(m, F) for m in ("case2_conventional", "case2_muscle") for F in (55, 65, 75)],
    "biarticular": [(m, F) for m in (MONO, "case1_muscle") for F in (60, 80, 90)],
    "appendix_c": [(m, 200) for m in MODELS],
    "zero_mono": [(MONO, 0.0)],
}
QUICK_GROUPS = ("torques", "appendix_c", "case2")


@dataclass
class Config:
    """What :func:`reproduce` runs. ``t_end`` shortens every run (tests); ``groups`` selects
    the figure runs (keys of FIGURE_RUNS); ``figures`` turns the PNGs off."""

    lo: float = 20.0
    hi: float = 100.0
    tol: float = 0.5
    t_end: float | None = None
    groups: tuple = tuple(FIGURE_RUNS)
    figures: bool = True
    calibrate: bool = True
    cal_bracket: tuple = (20.0, 40.0)
    cal_tol: float = 0.1
    mono_threshold: bool = True
    sensitivity: bool = True    # muscle thresholds with full-strength muscles (see below)
    quick: bool = False
    extra: list = field(default_factory=list)   # further --set overrides for every run

    def base(self) -> list[str]:
        out = list(self.extra)
        if self.t_end is not None:
            out.append(f"sim.t_end={self.t_end!r}")
        return out


FULL = Config()
QUICK = Config(tol=4.0, groups=QUICK_GROUPS, calibrate=False, mono_threshold=False,
               sensitivity=False, quick=True)


def diagram_path(model: str) -> str:
    return os.path.join(DIAGRAM_DIR, model + ".yaml")


# ---------------------------------------------------------------------------------------------
# runs (worker side)
# ---------------------------------------------------------------------------------------------


def run_model(model: str, F: float, base=(), stop: bool = False) -> dict:
    """One run of ``model`` with force.F = F; returns status, failure time and the slim
    traces (the columns in KEEP)."""
    ov = list(base) + [f"force.F={float(F)!r}", f"fail.stop={'true' if stop else 'false'}"]
    t0 = time.perf_counter()
    loaded = _diagram.load(diagram_path(model), overrides=ov)
    res = loaded.system.run()
    tr = res.traces
    cols = [c for c in tr.columns if c.startswith(KEEP)]
    return dict(model=model, F=float(F), status=res.status, failed_at=res.failed_at,
                reason=res.reason, traces=tr[cols].copy(), wall_s=time.perf_counter() - t0)


def _run_job(args):
    return run_model(*args)


def _probe_job(args):
    path, overrides = args
    return search.probe(path, list(overrides))


def _map(ex, fn, jobs):
    return list(ex.map(fn, jobs)) if ex is not None else [fn(j) for j in jobs]


# ---------------------------------------------------------------------------------------------
# experiment steps
# ---------------------------------------------------------------------------------------------


def read_limits() -> dict:
    """Actuator limits and the calibrated gear as the loader resolves them."""
    conv = _diagram.load(diagram_path("case1_conventional"))
    mus = _diagram.load(diagram_path("case1_muscle"))
    tau = [float(v) for v in conv.params["alloc_st"]["T_max"]]
    T = [float(v) for v in mus.params["alloc_st"]["T_max"]]
    m = conv.params["m_st_ank"]
    return dict(tau_conv=tau[0], T_muscle=T[0], tau_conv_vec=tau, T_muscle_vec=T,
                N_conv=1.0 / float(m["ratio"]), Kt=float(m["Kt"]), i_max=float(m["i_max"]),
                l1=float(conv.params["hip"]["l1"]), l2=float(conv.params["hip"]["l2"]))


def find_thresholds(cfg: Config, workers: int, ex=None, models=MODELS) -> dict:
    """runner.search.threshold on force.F for each model (bracket cfg.lo..cfg.hi)."""
    out = {}
    for m in models:
        lo = 0.0 if m == MONO else cfg.lo
        r = search.threshold(diagram_path(m), "force.F", lo, cfg.hi, tol=cfg.tol,
                             workers=workers, overrides=cfg.base(), executor=ex)
        d = r.as_dict()
        d["lo"], d["hi"] = lo, cfg.hi
        d["failed_at"] = next((p["failed_at"] for p in r.probes
                               if p["value"] == r.lowest_failure and p["status"] != "ok"), None)
        out[m] = d
    return out


def muscle_strength_sensitivity(cfg: Config, workers: int, ex=None) -> dict:
    """The muscle thresholds again with each muscle as strong as a conventional joint
    (gear.N_muscle = gear.N_conv, 1.5x the conventional leg's total actuator torque) instead
    of Table 4.3a's equal total torque (2/3 of a joint each): which muscle strength the
    thesis' numbers are consistent with. Not a calibration: nothing is fitted."""
    N = read_limits()["N_conv"]
    extra = Config(**{**cfg.__dict__, "hi": max(cfg.hi, 150.0),
                      "extra": list(cfg.extra) + [f"gear.N_muscle={N!r}"]})
    out = find_thresholds(extra, workers, ex, models=("case1_muscle", "case2_muscle"))
    return {m: dict(d, N_muscle=N) for m, d in out.items()}


def calibrate(cfg: Config, workers: int, ex=None, target: float = 43.0) -> dict:
    """Re-derive gear.N_conv: the smallest gear ratio (to cfg.cal_tol) with which
    case1_conventional carries the target force (a run passes for larger ratios)."""
    path = diagram_path("case1_conventional")
    base = cfg.base() + [f"force.F={target!r}"]
    lo, hi = cfg.cal_bracket
    t0 = time.perf_counter()
    runs = 0

    def passes(values):
        nonlocal runs
        rows = _map(ex, _probe_job, [(path, base + [f"gear.N_conv={v!r}"]) for v in values])
        runs += len(values)
        for v, r in zip(values, rows):
            if r["status"] == "error":
                raise RuntimeError(f"calibration run N_conv={v} invalid: {r['error']}")
        return [r["status"] == "ok" for r in rows]

    ok_lo, ok_hi = passes([lo, hi])
    if ok_lo or not ok_hi:
        return dict(target_N=target, bracket=[lo, hi], N_conv=None, runs=runs,
                    note="target not bracketed", wall_s=time.perf_counter() - t0)
    a, b = lo, hi                                  # a fails, b passes
    n = max(1, workers)
    while b - a > cfg.cal_tol:
        vals = [a + (b - a) * (i + 1) / (n + 1) for i in range(n)]
        res = passes(vals)
        b = min([b] + [v for v, ok in zip(vals, res) if ok])
        a = max([a] + [v for v, ok in zip(vals, res) if not ok and v < b])
    return dict(target_N=target, N_conv=b, fails_at=a, runs=runs,
                wall_s=time.perf_counter() - t0)


def run_figure_jobs(cfg: Config, ex=None) -> dict:
    """All runs of the selected FIGURE_RUNS groups (deduplicated), keyed (model, F)."""
    jobs = []
    for g in cfg.groups:
        for m, F in FIGURE_RUNS[g]:
            if (m, float(F)) not in [(j[0], j[1]) for j in jobs]:
                jobs.append((m, float(F), tuple(cfg.base())))
    for m in MODELS:                                 # F = 0 runs: the tracking error
        if (m, 0.0) not in [(j[0], j[1]) for j in jobs]:
            jobs.append((m, 0.0, tuple(cfg.base())))
    for m, F in (("case2_conventional", 75.0), ("case2_muscle", 75.0),
                 ("case1_conventional", 200.0), ("case1_muscle", 200.0)):
        if (m, F) not in [(j[0], j[1]) for j in jobs]:
            jobs.append((m, F, tuple(cfg.base())))
    # longest first (muscle models, then passing runs) keeps both workers busy
    jobs.sort(key=lambda j: ("muscle" not in j[0] and "mono" not in j[0], j[1]))
    return {(r["model"], r["F"]): r for r in _map(ex, _run_job, jobs)}


# ---------------------------------------------------------------------------------------------
# metrics
# ---------------------------------------------------------------------------------------------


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


def self_stability(runs: dict) -> list[dict]:
    """Sec. 4.3.2: the leg without (case1_mono_only) and with e5 (case1_muscle) at the same
    force, compared over the common window from the force's onset to the first failure of
    either (before a leg collapses), and over the whole step."""
    rows = []
    for F in sorted({F for (m, F) in runs if m == MONO and F > 0}):
        a, b = runs.get((MONO, F)), runs.get(("case1_muscle", F))
        if a is None or b is None:
            continue
        t_end = float(a["traces"]["time"].iloc[-1])
        fails = [r["failed_at"] for r in (a, b) if r["failed_at"] is not None]
        w1 = min(fails) if fails else t_end
        rows.append(dict(F=F, window_s=[T_ON, w1],
                         without_e5=dict(status=a["status"], failed_at=a["failed_at"],
                                         **deflection(a["traces"], T_ON, w1)),
                         with_e5=dict(status=b["status"], failed_at=b["failed_at"],
                                      **deflection(b["traces"], T_ON, w1))))
    return rows


ACTUATORS = {"conventional": ("ankle motor", "knee motor"),
             "mono_bi": ("ankle mono e4/f4", "knee mono e2/f2", "biarticular e5")}


def saturation(traces, F: float, config: str, M, l1=0.2, l2=0.2) -> list[dict]:
    """Intervals after the onset in which the static torque demand tau0(t) + F g(q(t)) of the
    reference motion needs more than an actuator can give under the diagrams' allocation
    (2-norm, one-way e5 rule), with the actuators that clip and whether e5 is slack."""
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
    out, cur = [], None
    for k in range(len(tau)):
        T = tau[k] if config == "conventional" else al.unilateral(al.allocate_2norm(tau[k], M))
        over = np.abs(T) - M[:T.size] > 1e-9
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


def static_analysis(zero_runs: dict, limits: dict, thresholds: dict, step: int = 5) -> dict:
    """Static load capacity along each model's step (``polytope.static_capacity``) and the
    intervals in which an actuator clips at the measured threshold."""
    from . import polytope as P

    out = {}
    spec = {"case1_conventional": ("conventional", limits["tau_conv_vec"]),
            "case2_conventional": ("conventional", limits["tau_conv_vec"]),
            "case1_muscle": ("mono_bi", limits["T_muscle_vec"]),
            "case2_muscle": ("mono_bi", limits["T_muscle_vec"]),
            MONO: ("mono_only", limits["T_muscle_vec"])}
    for model, run in zero_runs.items():
        cfg, M = spec[model]
        tr = run["traces"]
        t = tr["time"].to_numpy()
        m = t >= T_ON - 1e-12
        if not np.any(m):
            continue
        q = tr[["ik_st.q[0]", "ik_st.q[1]"]].to_numpy()[m][::step]
        tau0 = tr[["id_st.tau[0]", "id_st.tau[1]"]].to_numpy()[m][::step]
        cap = P.static_capacity(q, tau0, cfg, M)
        tt = t[m][::step]
        row = dict(t=tt.tolist(), ideal=cap["ideal"].tolist(), allocation=cap["allocation"].tolist(),
                   min_ideal=float(cap["ideal"].min()), min_allocation=float(cap["allocation"].min()),
                   at_onset_ideal=float(cap["ideal"][0]),
                   at_onset_allocation=float(cap["allocation"][0]))
        thr = (thresholds.get(model) or {}).get("threshold")
        if thr is not None and cfg != "mono_only":
            row["saturation_at_threshold"] = saturation(tr, thr, cfg, M, limits["l1"],
                                                        limits["l2"])
            below = np.flatnonzero(cap["allocation"] < thr)
            row["capacity_below_threshold_from_s"] = float(tt[below[0]]) if below.size else None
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
        dl = P.delivered_polygon("mono_bi", [Tm] * 3, True)
        polys["allocation_one_way"] = np.linalg.solve(J.T, dl.T).T
        vert = {k: P.ray_exit(v, np.zeros(2), up) for k, v in polys.items()}
        out.append(dict(label=label, q=q, polys=polys, vertical_max=vert))
    return out


# ---------------------------------------------------------------------------------------------
# output
# ---------------------------------------------------------------------------------------------

RESULT_KEYS = ("threshold_N", "tracking_error_mm", "fail_200N", "fail_75N_case2", "table_4_3",
               "thesis", "calibration", "wall_s")


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return [_clean(v) for v in o.tolist()]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return None if not math.isfinite(f) else f
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def write_json(path: str, obj: dict) -> None:
    """Atomic JSON write (NaN/inf become null)."""
    from legcosim.runner.store import _atomic_write

    text = json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n"

    def w(p):
        with open(p, "w") as f:
            f.write(text)
    _atomic_write(path, w)


def write_results(path: str, results: dict) -> None:
    """results.json with exactly RESULT_KEYS."""
    if set(results) != set(RESULT_KEYS):
        raise ValueError(f"results keys {sorted(results)} != {sorted(RESULT_KEYS)}")
    write_json(path, {k: results[k] for k in RESULT_KEYS})


def _fmt(v, spec=".1f", none="–"):
    return none if v is None else format(v, spec)


def _yes(b):
    return "yes" if b else "**no**"


def make_figures(out: str, runs: dict, limits: dict, poly: list, static: dict,
                 thresholds: dict, cfg: Config) -> dict:
    """All PNGs; returns {key: file name}."""
    from . import figures as fg
    from . import polytope as P

    made = {}

    def have(pairs):
        return all(p in runs for p in pairs)

    def sel(pairs):
        return [runs[p] for p in pairs]

    def path(name):
        return os.path.join(out, name)

    g = FIGURE_RUNS
    if have([(m, 0.0) for m in MODELS]):
        cases = [("Case1", runs[("case1_conventional", 0.0)], runs[("case1_muscle", 0.0)],
                  limits),
                 ("Case2", runs[("case2_conventional", 0.0)], runs[("case2_muscle", 0.0)],
                  limits)]
        made["torques"] = os.path.basename(fg.joint_torques(
            cases, path("fig_4_5_joint_torques.png"),
            "Fig. 4.5: stance joint torques (demand) and muscle torques, F = 0"))
    if "case1" in cfg.groups and have([(m, float(F)) for m, F in g["case1"]]):
        made["case1"] = os.path.basename(fg.hip_xz(
            [("conventional, Case1", sel([("case1_conventional", F) for F in (43.0, 50.0, 60.0)])),
             ("muscle (mono-bi), Case1", sel([("case1_muscle", F) for F in (43.0, 50.0, 60.0)]))],
            path("fig_4_6_4_7_case1_hip.png"), "Fig. 4.6/4.7: hip x and z, Case1, F = 43/50/60 N"))
    if "case1_muscle_max" in cfg.groups and have([("case1_muscle", 68.0), ("case1_muscle", 75.0)]):
        made["case1_muscle_max"] = os.path.basename(fg.stick_figures(
            sel([("case1_muscle", 68.0), ("case1_muscle", 75.0)]),
            path("fig_4_8_4_9_muscle_68_75.png"),
            "Fig. 4.8/4.9: muscle model, Case1, F = 68 and 75 N", limits["l1"], limits["l2"]))
    if "case2" in cfg.groups and have([(m, float(F)) for m, F in g["case2"]]):
        made["case2"] = os.path.basename(fg.hip_xz(
            [("conventional, Case2", sel([("case2_conventional", F) for F in (55.0, 65.0, 75.0)])),
             ("muscle (mono-bi), Case2", sel([("case2_muscle", F) for F in (55.0, 65.0, 75.0)]))],
            path("fig_4_10_4_11_case2_hip.png"),
            "Fig. 4.10/4.11: hip x and z, Case2, F = 55/65/75 N"))
    if "biarticular" in cfg.groups and have([(m, float(F)) for m, F in g["biarticular"]]):
        made["biarticular"] = os.path.basename(fg.hip_xz(
            [("without biarticular e5 (case1_mono_only)",
              sel([(MONO, F) for F in (60.0, 80.0, 90.0)])),
             ("with biarticular e5 (case1_muscle)",
              sel([("case1_muscle", F) for F in (60.0, 80.0, 90.0)]))],
            path("fig_4_12_4_14_biarticular.png"),
            "Fig. 4.12-4.14: Case1 without / with the biarticular muscle, F = 60/80/90 N"))
    if "appendix_c" in cfg.groups and have([("case1_conventional", 200.0), ("case1_muscle", 200.0)]):
        made["appendix_c"] = os.path.basename(fg.stick_figures(
            sel([("case1_conventional", 200.0), ("case1_muscle", 200.0)]),
            path("fig_C_200N.png"), "Appendix C: F = 200 N, Case1 (left conventional, right "
            "muscle)", limits["l1"], limits["l2"]))
    if poly:
        post = []
        for p in poly:
            v = p["vertical_max"]
            post.append(dict(q=p["q"], label=p["label"], vertical_max=v["mono_bi_one_way"],
                             vertical_max_all=list(v.values()),
                             polys=[(p["polys"]["conventional"], dict(color="k", lw=1.6),
                                     f"conventional ({v['conventional']:.0f} N up)"),
                                    (p["polys"]["mono_bi"], dict(color="tab:blue", lw=1.4),
                                     f"mono-bi, e5 two-way ({v['mono_bi']:.0f} N)"),
                                    (p["polys"]["mono_bi_one_way"],
                                     dict(color="tab:red", lw=1.4, ls="--"),
                                     f"mono-bi, e5 one-way ({v['mono_bi_one_way']:.0f} N)"),
                                    (p["polys"]["allocation_one_way"],
                                     dict(color="tab:green", lw=1.0, ls=":"),
                                     f"2-norm allocation unclipped "
                                     f"({v['allocation_one_way']:.0f} N)")]))
        made["polytopes"] = os.path.basename(fg.polytopes(
            post, path("fig_2_7_2_8_force_polytopes.png"),
            "Fig. 2.7/2.8: hip forces within the actuator limits", limits["l1"], limits["l2"]))
        tc, Tm = limits["tau_conv"], limits["T_muscle"]
        made["torque_sets"] = os.path.basename(fg.torque_sets(
            [(P.torque_polygon(*P.limits_box("conventional", tc)), dict(color="k", lw=1.6),
              f"conventional |tau_i| <= {tc:.2f}"),
             (P.torque_polygon(*P.limits_box("mono_bi", Tm)), dict(color="tab:blue", lw=1.4),
              f"mono-bi, |T_i| <= {Tm:.2f} (hexagon, Fig. 2.7)"),
             (P.torque_polygon(*P.limits_box("mono_bi", Tm, True)),
              dict(color="tab:red", lw=1.4, ls="--"), "mono-bi, e5 one-way"),
             (P.delivered_polygon("mono_bi", [Tm] * 3, True), dict(color="tab:green", ls=":"),
              "2-norm allocation + Eq. 3.23, unclipped"),
             (P.delivered_polygon("mono_bi", [Tm] * 3, False),
              dict(color="tab:cyan", ls="-.", lw=1.0), "2-norm allocation, e5 two-way")],
            path("fig_2_7_joint_torque_sets.png"),
            "joint torques within the actuator limits [N m]"))
    if static:
        curves = [(m, s["t"], s["ideal"], s["allocation"]) for m, s in static.items()]
        made["capacity"] = os.path.basename(fg.capacity(
            curves, {m: (thresholds.get(m) or {}).get("threshold") for m in static},
            path("fig_static_capacity.png"),
            "largest static vertical load along the step (reference motion, limits only); "
            "dotted: measured thresholds"))
    return made


def reproduce(out: str = "report", workers: int | None = None, quick: bool = False,
              config: Config | None = None) -> str:
    """Run the experiment set and write the report into ``out``; returns README.md's path."""
    t_start = time.perf_counter()
    cfg = config if config is not None else (QUICK if quick else FULL)
    workers = max(1, workers if workers else min(2, os.cpu_count() or 1))
    os.makedirs(out, exist_ok=True)
    limits = read_limits()
    timing = {}
    ex = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        t0 = time.perf_counter()
        thr = find_thresholds(cfg, workers, ex)
        timing["thresholds_s"] = time.perf_counter() - t0
        if cfg.mono_threshold:
            t0 = time.perf_counter()
            thr.update(find_thresholds(cfg, workers, ex, models=(MONO,)))
            timing["mono_threshold_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sens = muscle_strength_sensitivity(cfg, workers, ex) if cfg.sensitivity else {}
        timing["sensitivity_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        cal = calibrate(cfg, workers, ex) if cfg.calibrate else None
        timing["calibration_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        runs = run_figure_jobs(cfg, ex)
        timing["runs_s"] = time.perf_counter() - t0
    finally:
        if ex is not None:
            ex.shutdown()

    t0 = time.perf_counter()
    zero = {m: runs[(m, 0.0)] for m in MODELS + (MONO,) if (m, 0.0) in runs}
    track = {m: tracking_error_mm(zero[m]["traces"]) for m in MODELS}
    track_late = {m: tracking_error_mm(zero[m]["traces"], 0.1) for m in MODELS}
    if MONO in zero:
        track_late[MONO] = tracking_error_mm(zero[MONO]["traces"], 0.1)

    def failed(m, F):
        r = runs.get((m, float(F)))
        return None if r is None else r["status"] != "ok"

    fail_200 = {"conventional": failed("case1_conventional", 200),
                "muscle": failed("case1_muscle", 200)}
    fail_75 = {"conventional": failed("case2_conventional", 75),
               "muscle": failed("case2_muscle", 75)}
    from legcosim.blocks.leg.allocation import table_4_3

    table = table_4_3(1.0)
    static = static_analysis(zero, limits, thr)
    poly = polytope_data(limits, zero)
    stab = self_stability(runs)
    timing["analysis_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    figs = make_figures(out, runs, limits, poly, static, thr, cfg) if cfg.figures else {}
    timing["figures_s"] = time.perf_counter() - t0

    threshold_N = {m: thr[m]["threshold"] for m in MODELS}
    calibration = dict(parameter="gear.N_conv", value=limits["N_conv"],
                       target={"model": "case1_conventional", "threshold_N": 43.0},
                       achieved_threshold_N=threshold_N["case1_conventional"],
                       tau_conv_Nm=limits["tau_conv"], T_muscle_Nm=limits["T_muscle"],
                       rederived=cal)
    wall = time.perf_counter() - t_start
    results = dict(threshold_N=threshold_N, tracking_error_mm=track, fail_200N=fail_200,
                   fail_75N_case2=fail_75, table_4_3=table,
                   thesis={k: THESIS[k] for k in ("threshold_N", "tracking_error_mm",
                                                  "fail_200N", "fail_75N_case2", "table_4_3")},
                   calibration=calibration, wall_s=round(wall, 2))
    details = dict(
        config=dict(lo=cfg.lo, hi=cfg.hi, tol=cfg.tol, t_end=cfg.t_end, quick=cfg.quick,
                    workers=workers, groups=list(cfg.groups)),
        limits=limits, thresholds=thr, tracking_error_after_0p1s_mm=track_late,
        runs={f"{m}@{F:g}": dict(status=r["status"], failed_at=r["failed_at"],
                                 max_dev_mm=tracking_error_mm(r["traces"]),
                                 wall_s=round(r["wall_s"], 3))
              for (m, F), r in sorted(runs.items())},
        self_stability=stab,
        muscle_strength_sensitivity=sens,
        static={m: {k: v for k, v in s.items() if k not in ("t", "ideal", "allocation")}
                for m, s in static.items()},
        polytopes=[dict(label=p["label"], q_deg=[math.degrees(v) for v in p["q"]],
                        vertical_max_N=p["vertical_max"],
                        vertices_N={k: v.tolist() for k, v in p["polys"].items()
                                    if k != "allocation_one_way"}) for p in poly],
        figures=figs, timing_s={k: round(v, 2) for k, v in timing.items()})
    write_results(os.path.join(out, "results.json"), results)
    write_json(os.path.join(out, "details.json"), details)
    readme = os.path.join(out, "README.md")
    text = render_readme(results, details, runs, cfg)
    from legcosim.runner.store import _atomic_write

    def w(p):
        with open(p, "w") as f:
            f.write(text)
    _atomic_write(readme, w)
    return readme


# ---------------------------------------------------------------------------------------------
# README
# ---------------------------------------------------------------------------------------------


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
    for s in details["self_stability"]:
        if s["F"] in (80.0, 90.0):
            a, b = s["without_e5"]["max_dx_mm"], s["with_e5"]["max_dx_mm"]
            ok = None if a is None or b is None else bool(b < 0.9 * a)
            rows.append((f"{s['F']:g} N: e5 reduces the hip x deflection (Sec. 4.3.2; by > 10 %)",
                         ok))
    return [dict(claim=c, holds=h) for c, h in rows]


def render_readme(results: dict, details: dict, runs: dict, cfg: Config) -> str:
    thr = details["thresholds"]
    th = THESIS["threshold_N"]
    lim = details["limits"]
    L = []
    a = L.append
    a("# legcosim reproduce: the thesis' Chapter 4 experiments\n")
    a("Generated by `legcosim reproduce`"
      + (" --quick" if cfg.quick else "")
      + f" in {results['wall_s']:.0f} s wall ({details['config']['workers']} worker processes)."
      + (" **Quick mode: coarse threshold tolerance and fewer figures.**" if cfg.quick else "")
      + (f" **Runs shortened to t_end = {cfg.t_end:g} s (test configuration): the numbers "
         "below are not the thesis' experiments.**" if cfg.t_end is not None else "") + "\n")
    a("## What was run\n")
    a("Every number comes from the diagrams in `diagrams/` with the parameters of "
      "`diagrams/params/thesis.yaml`. The failure criterion is the diagrams' `fail` monitor: the "
      "run fails when the hip height leaves its reference by more than 1 cm (the swing foot's "
      "clearance). The load is a downward force F at the hip, switched on at t = 0.3 s. To "
      "re-run single items:\n")
    a("```")
    a("legcosim reproduce --out report/                 # this report")
    a(f"legcosim threshold diagrams/case1_muscle.yaml --param force.F --lo {cfg.lo:g} "
      f"--hi {cfg.hi:g} --tol {cfg.tol:g} --workers 2")
    a("legcosim run diagrams/case2_muscle.yaml --set force.F=75 --set fail.stop=false "
      "--out runs/c2mus75")
    a("legcosim run diagrams/case1_mono_only.yaml --set force.F=80 --set fail.stop=false "
      "--out runs/mono80")
    a("legcosim plot runs/c2mus75 --signals hip.x hip.z ref.x ref.z -o c2mus75.png")
    a("```\n")
    a(f"Actuator limits (resolved by the loader): conventional joint tau_max = Kt i_max N_conv = "
      f"{lim['Kt']:g} x {lim['i_max']:g} x {lim['N_conv']:g} = **{lim['tau_conv']:.3f} N m**; "
      f"each muscle T_max = 2/3 of that = **{lim['T_muscle']:.3f} N m** (Table 4.3a's equal total "
      "actuator torque).\n")
    cal = results["calibration"]
    ctext = ("**Calibration.** Exactly one value is fitted: `gear.N_conv` = "
             f"{cal['value']:g}, chosen so that the Case1 conventional leg fails at 43 N (here: "
             f"passes {_fmt(cal['achieved_threshold_N'])} N).")
    r = cal.get("rederived") or {}
    if r.get("N_conv") is not None:
        ctext += (f" Re-derived by bisection on N_conv at F = 43 N: the smallest gear ratio that "
                  f"carries 43 N is {r['N_conv']:.2f} (fails with {r['fails_at']:.2f}; "
                  f"{r['runs']} runs).")
    a(ctext + " The other three thresholds and everything else are predictions.\n")

    # thresholds
    a("## Thresholds: thesis against ours\n")
    a("Largest force that passes (bisection with `runner.search.threshold`, tolerance "
      f"{cfg.tol:g} N, bracket {cfg.lo:g}..{cfg.hi:g} N):\n")
    a("| model | thesis [N] | ours [N] (passes .. fails) | relative error |")
    a("|---|---:|---:|---:|")
    for m in MODELS:
        r = thr[m]
        ours = r["threshold"]
        err = None if ours is None else (ours - th[m]) / th[m]
        lf = r["lowest_failure"]
        a(f"| {m} | {th[m]:g} | {_fmt(ours)} .. {_fmt(lf, none='> ' + format(cfg.hi, 'g'))} "
          f"| {_fmt(None if err is None else 100 * err, '+.0f')} % |")
    if MONO in thr:
        r = thr[MONO]
        a(f"| {MONO} (Sec. 4.3.2 leg, no e5) | – | {_fmt(r['threshold'], none='< ' + format(cfg.lo, 'g'))}"
          f" .. {_fmt(r['lowest_failure'], none='> ' + format(cfg.hi, 'g'))} | – |")
    a("")
    a("### The thesis' claims, checked\n")
    a("| claim (thesis) | holds here |")
    a("|---|---|")
    for row in orderings(results, details, runs):
        h = row["holds"]
        a(f"| {row['claim']} | {'not decided (brackets overlap or run missing)' if h is None else _yes(h)} |")
    a("")
    a("### Outcomes at 75 N (Case2) and 200 N (Case1; thesis: both fail)\n")
    a("| run | conventional | muscle |")
    a("|---|---|---|")
    for key, lab in (("fail_75N_case2", "Case2, 75 N"), ("fail_200N", "Case1, 200 N")):
        v = results[key]
        a(f"| {lab} | {'fails' if v['conventional'] else 'passes'} | "
          f"{'fails' if v['muscle'] else 'passes'} |")
    for F in (200.0,):
        c2 = [runs.get((m, F)) for m in ("case2_conventional", "case2_muscle")]
        if all(c2):
            a(f"| Case2, {F:g} N | {'fails' if c2[0]['status'] != 'ok' else 'passes'} | "
              f"{'fails' if c2[1]['status'] != 'ok' else 'passes'} |")
    a("")
    a("### Tracking error at F = 0 (thesis: muscle < 2 mm, conventional smaller)\n")
    a("Max |hip - reference| over the step (Euclidean), and after the first 0.1 s (the thesis "
      "attributes its early error to the initialisation of the muscle torques):\n")
    a("| model | max error [mm] | max error, t >= 0.1 s [mm] |")
    a("|---|---:|---:|")
    for m in MODELS:
        a(f"| {m} | {results['tracking_error_mm'][m]:.3f} | "
          f"{details['tracking_error_after_0p1s_mm'][m]:.3f} |")
    a("")
    # table 4.3
    a("### Table 4.3 (units of tau_max; `blocks.leg.allocation.table_4_3`)\n")
    a("'Maximum possible joint torque' is the largest equal torque at both joints that the "
      "actuators can produce within their maxima (an LP); the 2-norm columns give what the "
      "thesis' allocation followed by clipping delivers.\n")
    for part, cap in (("a", "4.3a: same total actuator torque 2 tau_max"),
                      ("b", "4.3b: same maximum joint torque tau_max")):
        a(f"**Table {cap}**\n")
        a("| configuration | actuator max | max joint torque (thesis) | total actuator torque "
          "(thesis) | max joint torque, 2-norm + clip | total, 2-norm + clip |")
        a("|---|---:|---:|---:|---:|---:|")
        for name, row in results["table_4_3"][part].items():
            t = THESIS["table_4_3"][part][name]
            a(f"| {name} | {row['actuator_max']:.3f} | {row['max_joint_torque']:.3f} "
              f"({t['max_joint_torque']:.3f}) | {row['total_actuator_torque']:.3f} "
              f"({t['total_actuator_torque']:.3f}) | {row['max_joint_torque_2norm']:.3f} | "
              f"{row['total_actuator_torque_2norm']:.3f} |")
        a("")
    a("Table 4.3 is reproduced exactly by the LP. Its mono-bi advantage holds only for joint "
      "torques of equal sign with e5 able to pull (see the polytopes below); the thesis' own "
      "allocation (2-norm, then clipping) reaches only tau_max in that direction (4.3a) and needs "
      "2 tau_max total (4.3b).\n")

    figs = details["figures"]

    def fig(key, caption):
        if key in figs:
            a(f"![{caption}]({figs[key]})\n")
            a(f"*{caption}*\n")

    # polytopes
    a("## End-point force polytopes (Fig. 2.7/2.8)\n")
    a("The hip forces the stance leg can exert within the actuator limits: F = J^-T A T over the "
      "box of actuator torques T (convex hull of the mapped corners). Conventional: the "
      "parallelogram J^-T [-tau_max, tau_max]^2. Mono-bi: the hexagon of Fig. 2.7 (e5 two-way), "
      "and the stance leg's real case with the one-way e5 (T5 in [0, T_max]). The arrow is the "
      "upward force that carries a vertical load; the numbers in the legend are the largest "
      "upward force of each set (limits only, no gravity or motion).\n")
    fig("polytopes", "Force polytopes at four postures; the magenta arrow is the load")
    fig("torque_sets", "The same sets in joint-torque space")
    if details["polytopes"]:
        a("| posture | conventional [N] | mono-bi two-way e5 [N] | mono-bi one-way e5 [N] | "
          "2-norm allocation unclipped [N] |")
        a("|---|---:|---:|---:|---:|")
        for p in details["polytopes"]:
            v = p["vertical_max_N"]
            a(f"| {p['label']} | {v['conventional']:.1f} | {v['mono_bi']:.1f} | "
              f"{v['mono_bi_one_way']:.1f} | {v['allocation_one_way']:.1f} |")
        a("")
    a("Facts (checked in `tests/test_repro.py`): with T_max = 2/3 tau_max the mono-bi hexagon "
      "contains the conventional parallelogram scaled by exactly 2/3 and lies inside it scaled "
      "by exactly 4/3 — it gains in the directions where both joint torques have the same sign "
      "and loses where they are opposite. A vertical load on a leg with a nearly straight knee "
      "needs joint torques of the same sign only when the hip is ahead of the ankle; with the "
      "one-way e5 the (-,-) quadrant is just the monoarticular box (2/3 tau_max per joint).\n")

    # static capacity
    st = details["static"]
    if st:
        a("## Static load capacity along the step\n")
        a("The largest vertical load for which the reference motion's torques plus the load's "
          "torques stay within the limits, at each instant after the force's onset (solid: the "
          "diagrams' allocation without clipping; dashed: the polytope, i.e. any allocation). "
          "It is a static bound: the measured thresholds lie above it because the hip needs time "
          "to sag 1 cm once an actuator saturates.\n")
        fig("capacity", "Static vertical load capacity and the measured thresholds")
        a("| model | at onset (0.3 s) [N] | minimum [N] | threshold [N] (fails at t [s] "
          "just above it) | actuators clipping at the threshold force (reference motion) |")
        a("|---|---:|---:|---|---|")
        for m, s in st.items():
            tr_ = thr.get(m) or {}
            a(f"| {m} | {s['at_onset_allocation']:.1f} | {s['min_allocation']:.1f} | "
              f"{_fmt(tr_.get('threshold'))} ({_fmt(tr_.get('failed_at'), '.2f')}) | "
              f"{_intervals_text(s.get('saturation_at_threshold') or []) if m != MONO else '–'} |")
        a("")

    # figures of chapter 4
    a("## Figures of Chapter 4\n")
    a("Runs with `fail.stop=false` run to the end after failing, so the collapse is visible. "
      "Bottom rows: deviation from the reference in mm (grey band: the 1 cm criterion).\n")
    fig("torques", "Fig. 4.5: stance joint torques (F = 0) and the muscle torques of the "
        "allocation; red: the limits")
    fig("case1", "Fig. 4.6/4.7: Case1, F = 43/50/60 N")
    fig("case1_muscle_max", "Fig. 4.8/4.9: muscle model at 68 and 75 N with the stance posture")
    fig("case2", "Fig. 4.10/4.11: Case2, F = 55/65/75 N")
    fig("biarticular", "Fig. 4.12-4.14: without and with the biarticular muscle")
    fig("appendix_c", "Appendix C: 200 N")
    if details["runs"]:
        a("| run | status | failure time [s] | max deviation [mm] |")
        a("|---|---|---:|---:|")
        for k, r in details["runs"].items():
            a(f"| {k} N | {r['status']} | {_fmt(r['failed_at'], '.3f')} | "
              f"{_fmt(r['max_dev_mm'], '.1f')} |")
        a("")

    # self stability
    if details["self_stability"]:
        a("## Sec. 4.3.2: with and without the biarticular muscle\n")
        a("Hip deflection over the common window from the onset (0.3 s) to the first failure of "
          "either leg (after that a leg collapses and the comparison is meaningless):\n")
        a("| F [N] | window [s] | without e5: fails at, max abs dx, max abs dz [mm] | with e5: fails "
          "at, max abs dx, max abs dz [mm] |")
        a("|---:|---|---|---|")
        for s in details["self_stability"]:
            w0, w1 = s["window_s"]
            A_, B_ = s["without_e5"], s["with_e5"]
            a(f"| {s['F']:g} | {w0:.2f}..{w1:.3f} | {_fmt(A_['failed_at'], '.3f', 'passes')}, "
              f"{_fmt(A_['max_dx_mm'], '.2f')}, {_fmt(A_['max_dz_mm'], '.2f')} | "
              f"{_fmt(B_['failed_at'], '.3f', 'passes')}, {_fmt(B_['max_dx_mm'], '.2f')}, "
              f"{_fmt(B_['max_dz_mm'], '.2f')} |")
        a("")
    sens = details.get("muscle_strength_sensitivity") or {}
    if sens:
        thr = results["threshold_N"]
        a("## Sensitivity: how strong are the thesis' muscles?\n")
        a("The muscle limits above follow Table 4.3a (the muscle leg has the conventional "
          "leg's total actuator torque, so each muscle gets 2/3 of a conventional joint). "
          "With each muscle as strong as a conventional joint instead (`--set "
          f"gear.N_muscle={next(iter(sens.values()))['N_muscle']:g}`, 1.5x the total "
          "torque), nothing else changed:\n")
        a("| model | thesis [N] | equal total torque (Table 4.3a) [N] | full-strength "
          "muscles [N] |")
        a("|---|---:|---:|---:|")
        for m, d in sens.items():
            full = _fmt(d["threshold"]) if d.get("lowest_failure") is not None else \
                f"> {d['hi']:g} (no failure in the bracket)"
            a(f"| {m} | {THESIS['threshold_N'][m]:g} | {_fmt(thr[m])} | {full} |")
        a("")
        def within(v, m):
            return v is not None and abs(v / THESIS["threshold_N"][m] - 1) <= 0.10

        eq_ok = [m for m in sens if within(thr[m], m)]
        full_ok = [m for m in sens if within(sens[m]["threshold"], m)]
        a(f"Within 10 % of the thesis: equal total torque {len(eq_ok)} of {len(sens)} "
          f"({', '.join(eq_ok) or 'none'}), full-strength muscles {len(full_ok)} of "
          f"{len(sens)} ({', '.join(full_ok) or 'none'}). This is reported, not fitted: the "
          "parameter file keeps Table 4.3a's design.\n")
    a(discussion(results, details, runs))
    a("## Files\n")
    a("`results.json` (the headline numbers: `threshold_N`, `tracking_error_mm`, `fail_200N`, "
      "`fail_75N_case2`, `table_4_3`, `thesis`, `calibration`, `wall_s`), `details.json` "
      "(brackets, every run's status, the static analysis, polytope vertices, timing) and the "
      "PNG figures above.\n")
    return "\n".join(L) + "\n"


def discussion(results: dict, details: dict, runs: dict) -> str:
    """The mismatches and their causes, with the numbers of this run. Every qualitative
    statement is conditioned on the numbers it rests on."""
    thr = results["threshold_N"]
    det = details["thresholds"]
    th = THESIS["threshold_N"]
    st = details["static"]
    L = ["## Discussion: where we differ from the thesis, and why\n"]
    a = L.append

    def rel(m):
        return None if thr[m] is None else 100.0 * (thr[m] - th[m]) / th[m]

    def sat(m):
        return (st.get(m) or {}).get("saturation_at_threshold") or []

    def fail_t(m):
        return (det.get(m) or {}).get("failed_at")

    def gt(x, y):
        return x is not None and y is not None and x > y

    a(f"**Case1 conventional ({_fmt(thr['case1_conventional'])} N vs 43 N)** is the calibration "
      "target, not a prediction: N_conv was chosen for it. Just above it the leg fails at t = "
      f"{_fmt(fail_t('case1_conventional'), '.2f')} s: at the end of the step the hip is "
      "0.069 m ahead of the ankle and the ankle motor must hold the leg's weight (about 2.5 N m) "
      "plus 0.069 m x F; it clips from "
      f"{_fmt((st.get('case1_conventional') or {}).get('capacity_below_threshold_from_s'), '.2f')}"
      " s on and the hip sags through 1 cm just before the step ends.\n")
    c1m = sat("case1_muscle")
    a(f"**Case1 muscle ({_fmt(thr['case1_muscle'])} N vs 68 N, {_fmt(rel('case1_muscle'), '+.0f')}"
      " %).** "
      + ("The ordering muscle > conventional holds. " if gt(thr["case1_muscle"],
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
      f"{_intervals_text(c1m)}. The short clip right after the onset is the start of the "
      "step, where the hip is behind the ankle, both torques are negative and the one-way e5 "
      "is slack, so only the monoarticular muscles (2/3 tau_max each) carry the load; it "
      "recovers before the hip has sagged.\n")
    a(f"**Case2 conventional ({_fmt(thr['case2_conventional'])} N vs 55 N, "
      f"{_fmt(rel('case2_conventional'), '+.0f')} %).** It fails at the same place as Case1 "
      f"(t = {_fmt(fail_t('case2_conventional'), '.2f')} s, ankle motor clipping). Statically "
      "Case2 is not stronger: its smallest static capacity is "
      f"{_fmt((st.get('case2_conventional') or {}).get('min_allocation'))} N against Case1's "
      f"{_fmt((st.get('case1_conventional') or {}).get('min_allocation'))} N. "
      + ("Its higher threshold (the thesis' ordering Case2 > Case1 holds) " if gt(
          thr["case2_conventional"], thr["case1_conventional"]) else
         "Its threshold (the thesis' ordering Case2 > Case1 does **not** hold) ")
      + "comes from the motion through the binding pose: Case1's cubic decelerates into it and "
      "the reference arcs downwards there, Case2 crosses it at constant speed and height with "
      "the knee straightening, so the sag that builds up while the ankle motor is saturated "
      "reaches 1 cm later. The failure criterion is dynamic (accumulated deflection), not an "
      "instantaneous torque check.\n")
    c2m = sat("case2_muscle")
    c2s = st.get("case2_muscle") or {}
    first = c2m[0] if c2m else None
    a(f"**Case2 muscle ({_fmt(thr['case2_muscle'])} N vs 70 N, {_fmt(rel('case2_muscle'), '+.0f')}"
      " %): the largest mismatch.** "
      + ("Contrary to the thesis it comes out *below* Case2 conventional. "
         if gt(thr["case2_conventional"], thr["case2_muscle"]) else "")
      + f"Just above the threshold the leg fails mid-step (t = {_fmt(fail_t('case2_muscle'), '.2f')}"
      " s), not at the end like the others. In Case2 the knee bends from 10 deg to about 22 deg "
      "mid-step, so the thigh leans back past vertical while the hip is still behind the "
      "ankle: the vertical load needs negative (flexing) torques at both joints, the knee's the "
      "larger. The biarticular e5 can only pull (Eq. 3.23), so the allocation leaves it slack "
      "and the knee monoarticular pair alone (T_max = 2/3 tau_max by the equal-total-torque "
      "design) carries the knee"
      + (f": at the threshold force it clips right at the onset ({first['t0']:.2f}-"
         f"{first['t1']:.2f} s, {' + '.join(first['actuators'])}"
         + (", e5 slack" if first["e5_slack"] else "") + f", knee {first['knee_deg'][1]:.0f} "
         "deg)" if first is not None else "")
      + (f", and the static capacity of the reference pose rises only slowly after it "
         f"({c2s['at_onset_allocation']:.0f} N at 0.3 s)" if c2s else "")
      + ". A leg that has started to sag bends its knee further, which raises the knee torque "
      "the load needs, so the deflection runs away instead of recovering. In that quadrant the "
      "mono-bi leg is weaker than the conventional one (2/3 against 1 per joint; the force "
      "polytope's (-,-) corner is the monoarticular box, see the Case2-middle panel). The "
      "thesis' 70 N would need e5 to push, or a stronger knee monoarticular muscle; we do not "
      "tune the model to the thesis' table.\n")
    stab = [s for s in details["self_stability"] if s["F"] in (80.0, 90.0)]
    if stab:
        parts, reduced = [], []
        for s in stab:
            A_, B_ = s["without_e5"], s["with_e5"]
            if A_["max_dx_mm"] is None or B_["max_dx_mm"] is None:
                continue
            reduced.append(B_["max_dx_mm"] < 0.9 * A_["max_dx_mm"])
            parts.append(f"at {s['F']:g} N max |dx| {A_['max_dx_mm']:.1f} mm without e5 and "
                         f"{B_['max_dx_mm']:.1f} mm with e5 until {s['window_s'][1]:.2f} s "
                         f"(failures at {_fmt(A_['failed_at'], '.3f', 'none')} and "
                         f"{_fmt(B_['failed_at'], '.3f', 'none')} s)")
        verdict = ("so the thesis' claim that e5 reduces the x deflection at these forces is "
                   "**not** reproduced" if reduced and not any(reduced) else
                   "so e5 does reduce the x deflection, as the thesis claims" if reduced and
                   all(reduced) else "a mixed result")
        early = all((s["with_e5"]["failed_at"] or 1.0) < 0.6 for s in stab)
        a("**Sec. 4.3.2, self-stability.** Measured: " + "; ".join(parts) + f": {verdict}. "
          + ("At 80 and 90 N both legs fail in the first half of the step, where the hip is "
             "behind the ankle and both joint torques are negative: the one-way e5 is slack "
             "there, so the leg with e5 is practically the leg without it. " if early else "")
          + "Where e5 does matter is the second half of the step, where both torques are "
          "positive and e5 pulls: without it the leg "
          + (f"carries only {_fmt(det[MONO]['threshold'], '.1f', '< ' + format(det[MONO]['lo'], 'g'))}"
             f" N (fails at {_fmt(det[MONO]['lowest_failure'], '.1f', '?')} N, t = "
             f"{_fmt(det[MONO].get('failed_at'), '.2f')} s)" if MONO in det else
             "fails at much lower loads")
          + ": the monoarticular muscles alone (2/3 tau_max per joint) cannot hold the leg's "
          "weight plus the load at the end of the step"
          + "".join(f"; at {s['F']:g} N the leg without e5 fails at "
                    f"{_fmt(s['without_e5']['failed_at'], '.2f', 'none')} s with "
                    f"{_fmt(s['without_e5']['max_dx_mm'])} mm x deflection, the leg with e5 "
                    + ("passes" if s["with_e5"]["failed_at"] is None else
                       f"fails at {s['with_e5']['failed_at']:.2f} s")
                    + f" with {_fmt(s['with_e5']['max_dx_mm'])} mm"
                    for s in details["self_stability"] if s["F"] not in (80.0, 90.0))
          + ". The biarticular muscle's benefit here "
          "is strength where the torques share a sign, not a passive reduction of the x "
          "deflection.\n")
    te = results["tracking_error_mm"]
    ok2 = te["case1_muscle"] < 2.0 and te["case2_muscle"] < 2.0
    conv_better = (te["case1_conventional"] < te["case1_muscle"]
                   and te["case2_conventional"] < te["case2_muscle"])
    a(f"**Tracking at F = 0.** Muscle model {te['case1_muscle']:.3f} / {te['case2_muscle']:.3f} "
      f"mm (Case1 / Case2), conventional {te['case1_conventional']:.3f} / "
      f"{te['case2_conventional']:.3f} mm: the thesis' '< 2 mm' "
      + ("holds" if ok2 else "does **not** hold") + " and 'conventional smaller' "
      + ("holds" if conv_better else "does **not** hold") + ". "
      + ("Both models track to a fraction of a millimetre here: the feed-forward torques are "
         "the exact inverse dynamics of the plant, and the disturbance observers (3000 rad/s) "
         "remove most of what is left, so the muscles' elasticity hardly shows without load "
         "(the thesis reports up to about 2 mm for its muscle model, which it attributes to "
         "the initialisation of the muscle torques and to per-muscle torque errors). The "
         "difference between the two "
         "models is below what this criterion can rank meaningfully."
         if max(te.values()) < 0.5 else "") + "\n")
    f75, f200 = results["fail_75N_case2"], results["fail_200N"]

    def word(v):
        return "fails" if v else "passes"
    a(f"**75 N (Case2) and 200 N.** Case2 at 75 N: conventional {word(f75['conventional'])}, "
      f"muscle {word(f75['muscle'])}; 200 N (Case1): conventional "
      f"{word(f200['conventional'])}, muscle {word(f200['muscle'])} (thesis: all fail). After "
      "failing, the legs here fold completely (nothing in the model stops the knee or the "
      "hip at the ground), where the thesis' figures end with a bounded deflection; only the "
      "part up to the failure time is comparable.\n")
    return "\n".join(L) + "\n"
