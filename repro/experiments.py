"""The experiments of ``legcosim reproduce``: the thesis' numbers, the run configuration, and
the runs themselves (thresholds by bisection, the calibration check, the figure runs).

Only the public API of the runner is used (``runner.diagram.load``, ``runner.search``).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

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
    future: bool = True         # QP allocation and gear-efficiency thresholds (repro/future.py)
    quick: bool = False
    extra: list = field(default_factory=list)   # further --set overrides for every run

    def base(self) -> list[str]:
        out = list(self.extra)
        if self.t_end is not None:
            out.append(f"sim.t_end={self.t_end!r}")
        return out


FULL = Config()
QUICK = Config(tol=4.0, groups=QUICK_GROUPS, calibrate=False, mono_threshold=False,
               sensitivity=False, future=False, quick=True)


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
    fail = conv.params["fail"]
    return dict(tau_conv=tau[0], T_muscle=T[0], tau_conv_vec=tau, T_muscle_vec=T[:3],
                T_muscle_hip_vec=T, T_hip=min(T[3], T[4]),
                failure=dict(tol_m=float(fail["tol"]), norm=str(fail["norm"]),
                             what=str(fail["what"])),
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
