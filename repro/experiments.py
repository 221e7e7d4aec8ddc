"""The experiments of ``legcosim reproduce``: the thesis' numbers, the run configuration, and
the runs themselves (thresholds by bisection, the calibration check, the figure runs).

Only the public API of the runner is used (``runner.loader.diagram.load``, ``runner.study.bracket``).
"""
from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources

import yaml

from legcosim.runner.loader import diagram as _diagram
from legcosim.runner.study import bracket, probe
from legcosim.runner.engine import jit

HERE = os.path.dirname(os.path.abspath(__file__))
DIAGRAM_DIR = os.path.normpath(os.path.join(HERE, os.pardir, "diagrams"))

MODELS = ("case1_conventional", "case1_muscle", "case2_conventional", "case2_muscle")
MONO = "case1_mono_only"
T_ON = 0.3
#: the tracking error is read after the first 0.1 s, as the thesis' tracking figures read
#: (Sec. 4.3.1: "the reason why there is a tracking error in the first 0.1s is ...")
TRACK_FROM = 0.1
#: the force of the Case2 runs the thesis reports as failing in both models, whose wires
#: ``limits`` examines and at which ``hip_pairs`` reads the capacity sweep [N]
CASE2_F = 75.0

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

#: the stance wire motors of the muscle diagrams (e4 f4 e2 f2 e5, then #1/#3) and the
#: conventional stance motors (their currents are kept, repro/limits.py)
STANCE_MOTORS = ("m_e4", "m_f4", "m_e2", "m_f2", "m_e5", "m_st_e1", "m_st_f1", "m_st_e3",
                 "m_st_f3", "m_st_ank", "m_st_kne")
#: columns kept from a run's traces (the figures and metrics need no more)
KEEP = ("time", "ref.x", "ref.z", "hip.x", "hip.z", "plant_st.q[", "ik_st.q[", "tau_st.y[",
        "id_st.tau[", "alloc_st.T[", "force.tau_ff[", "force.tau_par[", "mus_st.f[",
        "id_sw.tau[") + tuple(
    f"{m}.i" for m in STANCE_MOTORS)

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
    readings: bool = True       # muscle thresholds under other capacity readings (see below)
    future: bool = True         # QP allocation and gear-efficiency thresholds (repro/future.py)
    limits: bool = True         # the Case2 muscle limit's variants (repro/limits.py)
    quick: bool = False
    extra: list = field(default_factory=list)   # further --set overrides for every run

    def base(self) -> list[str]:
        out = list(self.extra)
        if self.t_end is not None:
            out.append(f"sim.t_end={self.t_end!r}")
        return out


FULL = Config()
QUICK = Config(tol=4.0, groups=QUICK_GROUPS, calibrate=False, mono_threshold=False,
               sensitivity=False, readings=False, future=False, limits=False, quick=True)


def diagram_path(model: str) -> str:
    return os.path.join(DIAGRAM_DIR, model + ".yaml")


# ---------------------------------------------------------------------------------------------
# runs (worker side)
# ---------------------------------------------------------------------------------------------


def run_model(model: str, F: float, base=(), stop: bool = False,
              engine: str | None = "best") -> dict:
    """One run of ``model`` with force.F = F; returns status, failure time and the slim
    traces (the columns in KEEP). ``engine``: as for ``runner.study.probe.probe``."""
    ov = list(base) + [f"force.F={float(F)!r}", f"fail.stop={'true' if stop else 'false'}"]
    t0 = time.perf_counter()
    loaded = _diagram.load(diagram_path(model), overrides=ov)
    res = probe.run_best(loaded.system) if engine == "best" else \
        loaded.system.run(engine=engine)
    tr = res.traces
    cols = [c for c in tr.columns if c.startswith(KEEP)]
    return dict(model=model, F=float(F), status=res.status, failed_at=res.failed_at,
                reason=res.reason, traces=tr[cols].copy(), wall_s=time.perf_counter() - t0)


def _run_job(args):
    return run_model(*args)


def kernel_jobs(jobs) -> list[tuple[str, str, str]]:
    """The kernel functions of the diagrams of ``(model, overrides)`` jobs, each once: what
    :func:`legcosim.runner.engine.jit.compile_named` compiles, one per worker at a time."""
    out: list = []
    for model, extra in jobs:
        loaded = _diagram.load(diagram_path(model), overrides=list(extra))
        out += [j for j in jit.kernel_functions(loaded.system.blocks.values()) if j not in out]
    return out


def warm_up(job) -> dict:
    """Compile (or load from the cache) the step loop of ``(model, overrides)``, with a run
    of one tick: the runs after it, in any process, find the loop in the cache."""
    model, extra = job
    loaded = _diagram.load(diagram_path(model), overrides=list(extra))
    res = probe.run_best(loaded.system, t_end=loaded.system.step)
    return dict(model=model, overrides=list(extra), engine=res.info.get("engine"),
                compile_s=res.info.get("compile_s", 0.0))


def _map(ex, fn, jobs, tick=None):
    """``[fn(j) for j in jobs]``, in ``ex`` when given; ``tick()`` after each job."""
    if ex is None:
        out = []
        for j in jobs:
            out.append(fn(j))
            if tick:
                tick()
        return out
    futs = [ex.submit(fn, j) for j in jobs]
    if tick:
        from concurrent.futures import as_completed

        for _ in as_completed(futs):
            tick()
    return [f.result() for f in futs]


# ---------------------------------------------------------------------------------------------
# experiment steps
# ---------------------------------------------------------------------------------------------


def read_limits() -> dict:
    """Actuator limits, the calibrated gear and the wires' ratio and stiffness as the loader
    resolves them (two diagram loads; :func:`reproduce` reads them once and passes them on)."""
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
                l1=float(conv.params["hip"]["l1"]), l2=float(conv.params["hip"]["l2"]),
                ratio_muscle=float(mus.params["m_e4"]["ratio"]),
                K_wire=float(mus.params["mus_st"]["K"]), r_j=float(mus.params["mus_st"]["r_j"]))


def known_runs(runs: dict | None, model: str) -> tuple:
    """``(F, passed)`` of the figure runs of ``model``: the same diagram and overrides as its
    threshold runs (``fail.stop`` only decides whether a failed run goes on), so a search
    starts from them instead of running those forces again."""
    return tuple((F, r["status"] == "ok") for (m, F), r in sorted((runs or {}).items())
                 if m == model)


def known_middle(runs: dict | None, model: str) -> float | None:
    """The middle of the bracket that ``model``'s figure runs give (the highest passing
    force below the lowest failing one), or None: a guess for a variant's threshold."""
    pts = known_runs(runs, model)
    b = min((F for F, ok in pts if not ok), default=None)
    a = max((F for F, ok in pts if ok and (b is None or F < b)), default=None)
    return None if a is None or b is None else 0.5 * (a + b)


def threshold_spec(cfg: Config, model: str, extra=(), lo: float | None = None,
                   hi: float | None = None, runs: dict | None = None,
                   guess: float | None = None) -> bracket.Spec:
    """The force.F search of ``model`` (bracket cfg.lo..cfg.hi; figure runs and a guess
    only save runs: every bound found is a run's result). The first probes around a guess
    are a tenth of the bracket apart on each side (at least 4 tol): a guess 20-30 N off
    then costs about as many runs as none."""
    lo = cfg.lo if lo is None else lo
    hi = cfg.hi if hi is None else hi
    return bracket.Spec(diagram_path(model), "force.F", lo, hi, cfg.tol,
                        tuple(cfg.base()) + tuple(extra), guess,
                        max(4.0 * cfg.tol, 0.1 * (hi - lo)),
                        known_runs(runs, model) if not extra else (), engine="best")


def threshold_row(r, spec) -> dict:
    """A search result as the report keeps it (bracket, runs, failure time at the bound)."""
    d = r.as_dict()
    d["lo"], d["hi"] = spec.lo, spec.hi
    d["failed_at"] = next((p["failed_at"] for p in r.probes
                           if p["value"] == r.lowest_failure and p["status"] != "ok"), None)
    return d


def run_searches(specs: dict, workers: int, ex=None, tick=None, on_done=None) -> dict:
    """Several searches at once (``runner.study.bracket``): {name: Threshold}. A spec whose
    ``after`` is another's name waits for that one (``bracket.Spec.after``);
    ``on_done(name, threshold)`` as soon as a search is done."""
    if not specs:
        return {}
    cb = (lambda n, states: tick()) if tick else None
    names = list(specs)
    index = {k: i for i, k in enumerate(names)}
    todo = [s if s.after is None else dataclasses.replace(s, after=index[s.after])
            for s in specs.values()]
    done = None if on_done is None else (lambda i, r: on_done(names[i], r))
    res = bracket.run(todo, workers, ex, cb, done)
    return dict(zip(specs, res))


def after_baselines(specs: dict, near: dict) -> dict:
    """``specs`` whose guess is a multiple of their model's figure-run guess ``near``, made
    to wait for that model's baseline search ``("base", model)`` and to start around its
    threshold times the same multiple instead (a better guess: it only saves runs). The
    searches of the model's own diagram and overrides of a parameter near its nominal value
    (a multiple of 1) start within 4 tol of it, the others with their own spread."""
    out = dict(specs)
    paths = {diagram_path(m): m for m in MODELS}
    for k, s in specs.items():
        m = paths.get(s.path)
        g0 = (near.get(m) or {}).get("threshold")
        b = specs.get(("base", m))
        if k[0] == "base" or b is None or s.guess is None or not g0 or \
                (s.param, s.passes_above) != (b.param, b.passes_above):
            continue
        scale = s.guess / g0
        out[k] = dataclasses.replace(s, after=("base", m), guess_scale=scale,
                                     spread=4.0 * s.tol if scale == 1.0 else s.spread)
    return out


SENSITIVITY_MODELS = ("case1_muscle", "case2_muscle")


def sensitivity_specs(cfg: Config, thresholds: dict | None = None,
                      limits: dict | None = None) -> dict:
    """The muscle thresholds again with each muscle as strong as a conventional joint
    (gear.N_muscle = gear.N_conv, 1.5x the conventional leg's total actuator torque) instead
    of Table 4.3a's equal total torque (2/3 of a joint each): which muscle strength the
    thesis' numbers are consistent with. Not a calibration: nothing is fitted. The search
    starts around the baseline threshold times the strength ratio (a guess: it only saves
    runs). ``limits``: :func:`read_limits`' result, when the caller has it."""
    lim = limits or read_limits()
    ratio = lim["tau_conv"] / lim["T_muscle"]
    out = {}
    for m in SENSITIVITY_MODELS:
        base = (thresholds or {}).get(m, {}).get("threshold")
        out[m] = threshold_spec(cfg, m, [f"gear.N_muscle={lim['N_conv']!r}"],
                                hi=max(cfg.hi, 150.0),
                                guess=None if base is None else base * ratio)
    return out


def sensitivity_rows(specs: dict, res: dict, limits: dict | None = None) -> dict:
    N = (limits or read_limits())["N_conv"]
    return {m: dict(threshold_row(res[m], s), N_muscle=N) for m, s in specs.items()}


def calibration_spec(cfg: Config, target: float = 43.0,
                     limits: dict | None = None) -> bracket.Spec:
    """The calibration's search (re-deriving gear.N_conv): the smallest gear.N_conv (in
    cfg.cal_bracket, to cfg.cal_tol) with which case1_conventional carries ``target`` (runs
    pass for larger ratios); it starts around the parameter file's value (a guess: it only
    saves runs)."""
    lo, hi = cfg.cal_bracket
    return bracket.Spec(diagram_path("case1_conventional"), "gear.N_conv", lo, hi,
                               cfg.cal_tol, tuple(cfg.base()) + (f"force.F={target!r}",),
                               (limits or read_limits())["N_conv"], 2.0 * cfg.cal_tol, (),
                               passes_above=True, engine="best")


def calibration_row(r, spec, target: float = 43.0) -> dict:
    if r.errors:
        raise RuntimeError(f"calibration run N_conv={r.errors[0]['value']} invalid: "
                           f"{r.errors[0]['error']}")
    if r.threshold is None or r.lowest_failure is None:
        return dict(target_N=target, bracket=[spec.lo, spec.hi], N_conv=None, runs=r.runs,
                    note="target not bracketed", wall_s=r.wall_s)
    return dict(target_N=target, N_conv=r.threshold, fails_at=r.lowest_failure, runs=r.runs,
                wall_s=r.wall_s)


#: the stance leg's hip-pair motors (#1 e1/f1, #3 e3/f3; diagrams/parts/muscle_stance.yaml)
HIP_MOTORS = ("m_st_e1", "m_st_f1", "m_st_e3", "m_st_f3")

def _load_readings() -> dict:
    """repro/capacity_readings.yaml as {name: (rule, each of #2/#4/#5, each of #1/#3)}, the
    maxima in units of the conventional joint's tau_max."""
    text = resources.files("legcosim.repro").joinpath("capacity_readings.yaml").read_text()
    return {name: (r["rule"], float(Fraction(r["muscles_2_4_5"])),
                   float(Fraction(r["hip_pairs_1_3"])))
            for name, r in yaml.safe_load(text).items()}


#: readings of the thesis' capacity rule (Sec. 4.3.1, Table 4.3) for a leg with #1-#5
READINGS = _load_readings()


def reading_overrides(name: str, limits: dict, ratio_muscle: float) -> list[str]:
    """The --set overrides of a capacity reading: gear.N_muscle for #2/#4/#5 (and the swing
    leg), and, where #1/#3 differ, their allocation maxima and their four motors' gear."""
    _, m_rest, m_hip = READINGS[name]
    N = limits["N_conv"] * m_rest
    out = [f"gear.N_muscle={N!r}"]
    if m_hip != m_rest:
        out += hip_pair_overrides(limits, limits["tau_conv"] * m_rest,
                                  limits["tau_conv"] * m_hip, ratio_muscle)
    return out


def hip_pair_overrides(limits: dict, T: float, Th: float, ratio_muscle: float) -> list[str]:
    """The --set overrides that give #1/#3 the maximum joint torque ``Th`` [N m] (#2/#4/#5:
    ``T``): their allocation maxima, and their four motors behind the same RE40 and pulley
    with the gear scaled to match (Kt i_max N r_j / r_p = Th; ``ratio_muscle`` = r_p / N
    is the diagrams' wire ratio, at ``limits["T_muscle"]``)."""
    r = ratio_muscle * limits["T_muscle"] / Th    # r_p / N scales with 1/N
    return ([f"alloc_st.T_max=[{T!r}, {T!r}, {T!r}, {Th!r}, {Th!r}]"]
            + [f"{b}.ratio={r!r}" for b in HIP_MOTORS])


def readings_specs(cfg: Config, thresholds: dict | None = None,
                   limits: dict | None = None) -> dict:
    """The searches of each reading in READINGS for the two muscle models: {(reading,
    model): spec}. The search starts around the baseline threshold scaled by the muscles'
    strength (a guess: it only saves runs)."""
    limits = limits or read_limits()
    ratio = limits["ratio_muscle"]
    base_m = limits["T_muscle"] / limits["tau_conv"]
    out = {}
    for name, (_, m_rest, _) in READINGS.items():
        ov = reading_overrides(name, limits, ratio)
        for m in SENSITIVITY_MODELS:
            base = (thresholds or {}).get(m, {}).get("threshold")
            out[(name, m)] = threshold_spec(cfg, m, ov, lo=min(cfg.lo, 10.0),
                                            guess=None if base is None
                                            else base * m_rest / base_m)
    return out


def readings_rows(specs: dict, res: dict) -> dict:
    """{reading: dict(rule, strengths, overrides, thresholds, failed_at)} from the searches."""
    out = {}
    for (name, m), spec in specs.items():
        rule, m_rest, m_hip = READINGS[name]
        row = out.setdefault(name, dict(rule=rule, muscle_tau_max=m_rest,
                                        hip_pairs_tau_max=m_hip,
                                        overrides=list(spec.overrides),
                                        thresholds={}, failed_at={}))
        r = threshold_row(res[(name, m)], spec)
        row["thresholds"][m] = r["threshold"]
        row["failed_at"][m] = r["failed_at"]
        row.setdefault("runs", {})[m] = r["runs"]
    return out


def figure_jobs(cfg: Config) -> list:
    """The runs of the selected FIGURE_RUNS groups (deduplicated), plus the F = 0 and the
    claims' runs: ``(model, F, overrides)``, longest first."""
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
    return jobs


def run_figure_jobs(cfg: Config, ex=None, tick=None) -> dict:
    """All runs of :func:`figure_jobs`, keyed (model, F)."""
    return {(r["model"], r["F"]): r for r in _map(ex, _run_job, figure_jobs(cfg), tick)}


# ---------------------------------------------------------------------------------------------
# metrics
# ---------------------------------------------------------------------------------------------
