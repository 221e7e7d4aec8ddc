"""``legcosim reproduce``: the thesis' Chapter 4 experiment set as one report.

:func:`reproduce` runs the diagrams of ``diagrams/`` (a set of figure runs, four failure
thresholds by bisection started from those runs, a calibration check), evaluates the static
force polytopes of Sec. 2.4, and writes ``README.md``, ``results.json``, ``details.json`` and PNG figures into the
report folder. It returns the README's path and prints nothing (``repro/cli.py`` prints).

The modules: ``experiments`` (the thesis' numbers, the configuration, the runs), ``metrics``
(numbers from traces), ``readme`` and ``text`` (README.md, every number from the results),
``figures`` and ``polytope``; this module writes the files.

The failure criterion is the diagrams' (block ``fail``: hip position error |hip.p - ref.p|
above 1 cm, the swing foot's clearance); the one calibrated value is ``gear.N_conv`` (case1
conventional fails at 43 N). Every other number in the report is a prediction of the model.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from .experiments import (FIGURE_RUNS, FULL, KEEP, MODELS, MONO, QUICK, QUICK_GROUPS,  # noqa: F401
                          T_ON, THESIS, TRACK_FROM, Config, calibration_row, calibration_spec,
                          diagram_path, read_limits, run_figure_jobs, run_model, run_searches,
                          sensitivity_rows, sensitivity_specs, threshold_row, threshold_spec,
                          known_middle, kernel_jobs, warm_up, _map, readings_rows, readings_specs,
                          READINGS, after_baselines)
from .metrics import (biarticular, deflection, polytope_data, saturation, self_stability,  # noqa: F401
                      static_analysis, tracking_error_mm)
from .readme import render_readme
from .text import _fmt, discussion, orderings  # noqa: F401

# ---------------------------------------------------------------------------------------------
# output
# ---------------------------------------------------------------------------------------------

RESULT_KEYS = ("threshold_N", "tracking_error_mm", "tracking_error_whole_step_mm", "fail_200N",
               "fail_75N_case2", "biarticular", "table_4_3", "thesis", "calibration", "wall_s")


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


def write_text(path: str, text: str) -> None:
    """The report's one file writer: atomic (``runner.core.files.atomic_write``)."""
    from legcosim.runner.core.files import atomic_write

    def w(p):
        with open(p, "w") as f:
            f.write(text)
    atomic_write(path, w)


def write_json(path: str, obj: dict) -> None:
    """Atomic JSON write (NaN/inf become null)."""
    write_text(path, json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n")


def write_results(path: str, results: dict) -> None:
    """results.json with exactly RESULT_KEYS."""
    if set(results) != set(RESULT_KEYS):
        raise ValueError(f"results keys {sorted(results)} != {sorted(RESULT_KEYS)}")
    write_json(path, {k: results[k] for k in RESULT_KEYS})


def _polytope_panels(poly: list) -> list[dict]:
    """``polytope_data``'s postures as ``figures.polytopes`` draws them (sets, styles,
    names and largest upward forces)."""
    post = []
    for p in poly:
        v = p["vertical_max"]
        post.append(dict(q=p["q"], label=p["label"], vertical_max=v["mono_bi_hip"],
                         vertical_max_all=list(v.values()),
                         polys=[(p["polys"]["conventional"], dict(color="k", lw=2.2),
                                 "conventional", v["conventional"]),
                                (p["polys"]["mono_bi"], dict(color="tab:blue", lw=1.8),
                                 "mono-bi, e5 two-way", v["mono_bi"]),
                                (p["polys"]["mono_bi_one_way"],
                                 dict(color="tab:red", lw=1.5, ls="--"),
                                 "mono-bi, e5 one-way", v["mono_bi_one_way"]),
                                (p["polys"]["mono_bi_hip"],
                                 dict(color="tab:orange", lw=1.5, ls="-."),
                                 "one-way e5 + hip pairs #1/#3", v["mono_bi_hip"]),
                                (p["polys"]["allocation_one_way"],
                                 dict(color="tab:green", lw=1.3, ls=":"),
                                 "2-norm allocation, unclipped",
                                 v["allocation_one_way"])]))
    return post


def _torque_set_polygons(limits: dict) -> list:
    """The joint-torque sets of ``figures.torque_sets``: (vertices, style, label)."""
    from . import polytope as P

    tc, Tm = limits["tau_conv"], limits["T_muscle"]
    return [(P.torque_polygon(*P.limits_box("conventional", tc)), dict(color="k", lw=1.6),
             f"conventional |tau_i| <= {tc:.2f}"),
            (P.torque_polygon(*P.limits_box("mono_bi", Tm)), dict(color="tab:blue", lw=1.4),
             f"mono-bi, |T_i| <= {Tm:.2f} (hexagon, Fig. 2.7)"),
            (P.torque_polygon(*P.limits_box("mono_bi", Tm, True)),
             dict(color="tab:red", lw=1.4, ls="--"), "mono-bi, e5 one-way"),
            (P.torque_polygon(*P.limits_box("mono_bi_hip", Tm, True, limits["T_hip"])),
             dict(color="tab:purple", lw=1.2, ls="-."), "one-way e5 + hip pairs #1/#3 "
             "(the diagrams' stance leg)"),
            (P.delivered_polygon("mono_bi", [Tm] * 3, True), dict(color="tab:green", ls=":"),
             "2-norm allocation + Eq. 3.23, unclipped"),
            (P.delivered_polygon("mono_bi", [Tm] * 3, False),
             dict(color="tab:cyan", ls="-.", lw=1.0), "2-norm allocation, e5 two-way")]


def _hip_xz_figure(runs: dict, path: str, title: str, panels, tol: float) -> str:
    """``figures.hip_xz`` of ``panels`` [(column title, model, forces)]."""
    from . import figures as fg

    return fg.hip_xz([(name, [runs[(m, F)] for F in forces]) for name, m, forces in panels],
                     path, title, fail_tol=tol)


def run_figures(out: str, runs: dict, limits: dict, cfg: Config) -> dict:
    """The figures of the figure runs (Fig. 4.5-4.14, Appendix C) whose runs are all there:
    {key: file name}."""
    from . import figures as fg

    made = {}

    def have(pairs):
        return all(p in runs for p in pairs)

    def sel(pairs):
        return [runs[p] for p in pairs]

    def path(name):
        return os.path.join(out, name)

    g = FIGURE_RUNS
    tol = limits["failure"]["tol_m"]
    if have([(m, 0.0) for m in MODELS]):
        cases = [("Case1", runs[("case1_conventional", 0.0)], runs[("case1_muscle", 0.0)],
                  limits),
                 ("Case2", runs[("case2_conventional", 0.0)], runs[("case2_muscle", 0.0)],
                  limits)]
        made["torques"] = fg.joint_torques(
            cases, path("fig_4_5_joint_torques.png"),
            "Fig. 4.5: stance joint torques (demand) and muscle torques, F = 0")
    c1, c2, bi = (43.0, 50.0, 60.0), (55.0, 65.0, 75.0), (60.0, 80.0, 90.0)
    if "case1" in cfg.groups and have([(m, float(F)) for m, F in g["case1"]]):
        made["case1"] = _hip_xz_figure(
            runs, path("fig_4_6_4_7_case1_hip.png"),
            "Fig. 4.6/4.7: hip x and z, Case1, F = 43/50/60 N",
            [("conventional, Case1", "case1_conventional", c1),
             ("muscle (mono-bi), Case1", "case1_muscle", c1)], tol)
    if "case1_muscle_max" in cfg.groups and have([("case1_muscle", 68.0), ("case1_muscle", 75.0)]):
        made["case1_muscle_max"] = fg.stick_figures(
            sel([("case1_muscle", 68.0), ("case1_muscle", 75.0)]),
            path("fig_4_8_4_9_muscle_68_75.png"),
            "Fig. 4.8/4.9: muscle model, Case1, F = 68 and 75 N", limits["l1"], limits["l2"])
    if "case2" in cfg.groups and have([(m, float(F)) for m, F in g["case2"]]):
        made["case2"] = _hip_xz_figure(
            runs, path("fig_4_10_4_11_case2_hip.png"),
            "Fig. 4.10/4.11: hip x and z, Case2, F = 55/65/75 N",
            [("conventional, Case2", "case2_conventional", c2),
             ("muscle (mono-bi), Case2", "case2_muscle", c2)], tol)
    if "biarticular" in cfg.groups and have([(m, float(F)) for m, F in g["biarticular"]]):
        made["biarticular"] = _hip_xz_figure(
            runs, path("fig_4_12_4_14_biarticular.png"),
            "Fig. 4.12-4.14: Case1 without / with the biarticular muscle, F = 60/80/90 N",
            [("without biarticular e5 (case1_mono_only)", MONO, bi),
             ("with biarticular e5 (case1_muscle)", "case1_muscle", bi)], tol)
    if "appendix_c" in cfg.groups and have([("case1_conventional", 200.0), ("case1_muscle", 200.0)]):
        made["appendix_c"] = fg.stick_figures(
            sel([("case1_conventional", 200.0), ("case1_muscle", 200.0)]),
            path("fig_C_200N.png"), "Appendix C: F = 200 N, Case1 (left conventional, right "
            "muscle)", limits["l1"], limits["l2"])
    return {k: os.path.basename(v) for k, v in made.items()}


def make_figures(out: str, runs: dict, limits: dict, poly: list, static: dict,
                 thresholds: dict, cfg: Config) -> dict:
    """All PNGs; returns {key: file name}."""
    from . import figures as fg

    made = run_figures(out, runs, limits, cfg)
    if poly:
        made["polytopes"] = os.path.basename(fg.polytopes(
            _polytope_panels(poly), os.path.join(out, "fig_2_7_2_8_force_polytopes.png"),
            "Fig. 2.7/2.8: hip forces within the actuator limits", limits["l1"], limits["l2"]))
        made["torque_sets"] = os.path.basename(fg.torque_sets(
            _torque_set_polygons(limits), os.path.join(out, "fig_2_7_joint_torque_sets.png"),
            "joint torques within the actuator limits [N m]"))
    if static:
        curves = [(m, s["t"], s["ideal"], s["allocation"]) for m, s in static.items()]
        made["capacity"] = os.path.basename(fg.capacity(
            curves, {m: (thresholds.get(m) or {}).get("threshold") for m in static},
            os.path.join(out, "fig_static_capacity.png"),
            "largest static vertical load along the step (reference motion, limits only); "
            "dotted: measured thresholds"))
    return made


def _from_runs(out: str, runs: dict, limits: dict, cfg: Config) -> dict:
    """The parts of the report that need only the figure runs: the metrics, the static
    capacity (without the thresholds) and every figure but the capacity's. :func:`reproduce`
    makes them in a thread while its workers run the threshold searches."""
    from .hip_pairs import routing_readings
    from .limits import case2_wires, onset_deflection

    t0 = time.perf_counter()
    zero = {m: runs[(m, 0.0)] for m in MODELS + (MONO,) if (m, 0.0) in runs}
    track = {m: tracking_error_mm(zero[m]["traces"]) for m in MODELS}
    # as the thesis' tracking figures read: after the first 0.1 s (Sec. 4.3.1)
    track_late = {m: tracking_error_mm(zero[m]["traces"], TRACK_FROM) for m in MODELS}
    if MONO in zero:
        track_late[MONO] = tracking_error_mm(zero[MONO]["traces"], TRACK_FROM)

    def failed(m, F):
        r = runs.get((m, float(F)))
        return None if r is None else r["status"] != "ok"

    fail_200 = {"conventional": failed("case1_conventional", 200),
                "muscle": failed("case1_muscle", 200)}
    fail_75 = {"conventional": failed("case2_conventional", 75),
               "muscle": failed("case2_muscle", 75)}
    from legcosim.blocks.leg.allocation import table_4_3

    out_ = dict(zero=zero, track=track, track_late=track_late, fail_200=fail_200,
                fail_75=fail_75, table=table_4_3(1.0),
                capacity=static_analysis(zero, limits, {}), poly=polytope_data(limits, zero),
                stab=self_stability(runs),
                case2_limits=dict(onset_deflection=onset_deflection(runs),
                                  case2_wires=case2_wires(runs, limits),
                                  routing=routing_readings(runs, limits)))
    out_["analysis_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    out_["figs"] = make_figures(out, runs, limits, out_["poly"], {}, {}, cfg) \
        if cfg.figures else {}
    out_["figures_s"] = time.perf_counter() - t0
    return out_


def _with_thresholds(out: str, early, limits: dict, thr: dict, cfg: Config) -> dict:
    """The static analysis at the baselines' thresholds ``thr`` and the one figure that shows
    them, after :func:`_from_runs` (``early``)."""
    part = early.result()
    t0 = time.perf_counter()
    static = static_analysis(part["zero"], limits, thr, capacity=part["capacity"])
    t1 = time.perf_counter()
    figs = make_figures(out, {}, limits, [], static, thr, cfg) if cfg.figures else {}
    return dict(thresholds={m: r["threshold"] for m, r in thr.items()}, static=static,
                figs=figs, analysis_s=t1 - t0,
                figures_s=time.perf_counter() - t1)


def compile_kernels(ex, cfg: Config) -> list:
    """Every kernel function of the diagrams, compiled (or loaded) once, one per worker at a
    time; then each diagram's first run in each worker loads them. Returns the loops."""
    from legcosim.runner.engine import jit

    from .future import FUTURE

    warm = [(m, tuple(cfg.base())) for m in MODELS + (MONO,)]
    warm += [(m, tuple(cfg.base()) + tuple(extra)) for m, extra in FUTURE.values()
             if cfg.future]
    _map(ex, jit.compile_named, kernel_jobs(warm))
    return _map(ex, warm_up, warm)


#: the groups of searches besides the baselines, in the order they are scheduled
SEARCH_GROUPS = ("sens", "read", "fut", "lim", "cap")


def search_specs(cfg: Config, runs: dict, limits: dict) -> tuple[dict, tuple, dict, dict]:
    """Every threshold search at once (so that both workers stay busy and the slowest search
    starts first): the shipped diagrams' from their figure runs, the variants' around their
    baselines' figure-run brackets, the calibration around N_conv. Returns ({name: spec},
    the baselines' models, {model: figure-run guess}, {group: {key: spec}})."""
    from .future import future_specs
    from .hip_pairs import sweep_specs
    from .limits import limits_specs

    models = MODELS + ((MONO,) if cfg.mono_threshold else ())
    specs = {("base", m): threshold_spec(cfg, m, lo=0.0 if m == MONO else None, runs=runs)
             for m in models}
    if cfg.calibrate:
        specs[("cal", "")] = calibration_spec(cfg, limits=limits)
    near = {m: {"threshold": known_middle(runs, m)} for m in MODELS}
    groups = dict(sens=sensitivity_specs(cfg, near, limits) if cfg.sensitivity else {},
                  read=readings_specs(cfg, near, limits) if cfg.readings else {},
                  fut=future_specs(cfg, near) if cfg.future else {},
                  lim=limits_specs(cfg, limits, near) if cfg.limits else {},
                  cap=sweep_specs(cfg, limits, near) if cfg.limits else {})
    for g in SEARCH_GROUPS:
        specs.update({(g, k): v for k, v in groups[g].items()})
    return specs, models, near, groups


def _run_all_searches(specs: dict, models: tuple, near: dict, workers: int, ex, side, early,
                      out: str, limits: dict, cfg: Config, tick) -> tuple[dict, list]:
    """The searches; the static analysis at the thresholds and the capacity figure follow
    (in the thread ``side``) as soon as the baselines' searches are done. Returns the
    results and the list that then holds that future."""
    base_done, late = {}, []

    def on_done(name, r):
        if name[0] == "base":
            base_done[name[1]] = threshold_row(r, specs[name])
            if len(base_done) == len(models):
                late.append(side.submit(_with_thresholds, out, early, limits,
                                        dict(base_done), cfg))
    old_switch = sys.getswitchinterval()
    sys.setswitchinterval(5e-4)  # the thread holds the GIL: results wait less for it
    try:
        res = run_searches(after_baselines(specs, near), workers, ex, tick, on_done)
    finally:
        sys.setswitchinterval(old_switch)
    return res, late


def search_rows(specs: dict, res: dict, models: tuple, groups: dict, limits: dict,
                cfg: Config) -> dict:
    """The searches' results as the report keeps them: thresholds (thr), calibration (cal),
    sensitivity (sens), future work (fut), capacity readings (readings), Case2-limit
    variants (lim_rows) and the #1/#3 capacity sweep (sweep)."""
    from .future import future_rows
    from .hip_pairs import sweep_rows
    from .limits import limits_rows

    def got(g):
        return {k: res[(g, k)] for k in groups[g]}
    thr = {m: threshold_row(res[("base", m)], specs[("base", m)]) for m in models}
    lim_rows = limits_rows(groups["lim"], got("lim"), limits)
    return dict(
        thr=thr,
        cal=calibration_row(res[("cal", "")], specs[("cal", "")]) if cfg.calibrate else None,
        sens=sensitivity_rows(groups["sens"], got("sens"), limits),
        fut=future_rows(groups["fut"], got("fut")),
        readings=readings_rows(groups["read"], got("read")),
        lim_rows=lim_rows,
        sweep=sweep_rows(groups["cap"], got("cap"), limits, thr, lim_rows)
        if groups["cap"] else [])


def _late_part(out: str, early, late: list, thr: dict, sweep: list, limits: dict,
               cfg: Config, timing: dict) -> tuple[dict, dict]:
    """The static analysis at the final thresholds and every figure: (static, figures);
    adds the analysis' and the figures' time to ``timing``."""
    part = early.result()
    at = late[0].result() if late else None
    final = {m: r["threshold"] for m, r in thr.items()}
    if at is None or at["thresholds"] != final:  # (a search done is final: never here)
        at = _with_thresholds(out, early, limits, thr, cfg)
    timing["analysis_s"] = part["analysis_s"] + at["analysis_s"]
    figs = dict(part["figs"], **at["figs"])
    if sweep and cfg.figures:
        from .figures import hip_pair_capacity
        from .hip_pairs import CASE2_BAND

        t0 = time.perf_counter()
        figs["hip_pair_capacity"] = os.path.basename(hip_pair_capacity(
            sweep, os.path.join(out, "fig_hip_pair_capacity.png"),
            "muscle thresholds against the capacity of the stance hip pairs #1/#3",
            THESIS["threshold_N"], CASE2_BAND, limits["T_muscle"] / limits["tau_conv"]))
        timing["figures_s"] = time.perf_counter() - t0
    timing["figures_s"] = timing.get("figures_s", 0.0) + part["figures_s"] + at["figures_s"]
    return at["static"], figs


def results_of(part: dict, rows: dict, runs: dict, limits: dict, wall: float) -> dict:
    """results.json: the headline numbers (``RESULT_KEYS``)."""
    thr = rows["thr"]
    threshold_N = {m: thr[m]["threshold"] for m in MODELS}
    calibration = dict(parameter="gear.N_conv", value=limits["N_conv"],
                       target={"model": "case1_conventional", "threshold_N": 43.0},
                       achieved_threshold_N=threshold_N["case1_conventional"],
                       tau_conv_Nm=limits["tau_conv"], T_muscle_Nm=limits["T_muscle"],
                       rederived=rows["cal"])
    return dict(threshold_N=threshold_N,
                tracking_error_mm={m: part["track_late"][m] for m in MODELS},
                tracking_error_whole_step_mm=part["track"], fail_200N=part["fail_200"],
                fail_75N_case2=part["fail_75"], biarticular=biarticular(runs),
                table_4_3=part["table"],
                thesis={k: THESIS[k] for k in ("threshold_N", "tracking_error_mm",
                                               "fail_200N", "fail_75N_case2", "table_4_3")},
                calibration=calibration, wall_s=round(wall, 2))


def _case2_limits(part: dict, rows: dict) -> dict:
    """details.json's ``case2_limits``: the wires, the variants and the capacity sweep."""
    from .hip_pairs import CASE2_BAND, band_capacity

    sweep = rows["sweep"]
    case2_limits = dict(part["case2_limits"], variants=rows["lim_rows"])
    if sweep:
        case2_limits["capacity_sweep"] = dict(
            what="#1/#3 at a fraction of tau_max (allocation maxima and their motors' gear), "
                 "#2/#4/#5 at the diagrams' 2/3; 0: the no_hip_pairs variant, 2/3: the "
                 "diagrams", rows=sweep, case2_band_N=list(CASE2_BAND),
            case2_band_capacity=band_capacity(sweep))
    return case2_limits


def details_of(part: dict, rows: dict, runs: dict, limits: dict, static: dict, figs: dict,
               cfg: Config, workers: int, timing: dict, run_count: dict, loops: list) -> dict:
    """details.json: brackets, every run's status, the static analysis, polytope vertices,
    timing."""
    return dict(
        config=dict(lo=cfg.lo, hi=cfg.hi, tol=cfg.tol, t_end=cfg.t_end, quick=cfg.quick,
                    workers=workers, groups=list(cfg.groups)),
        limits=limits, thresholds=rows["thr"], tracking_error_after_0p1s_mm=part["track_late"],
        runs={f"{m}@{F:g}": dict(status=r["status"], failed_at=r["failed_at"],
                                 max_dev_mm=tracking_error_mm(r["traces"]),
                                 wall_s=round(r["wall_s"], 3))
              for (m, F), r in sorted(runs.items())},
        self_stability=part["stab"],
        muscle_strength_sensitivity=rows["sens"],
        capacity_readings=rows["readings"],
        case2_limits=_case2_limits(part, rows),
        future_work=rows["fut"],
        static={m: {k: v for k, v in s.items() if k not in ("t", "ideal", "allocation")}
                for m, s in static.items()},
        polytopes=[dict(label=p["label"], q_deg=[math.degrees(v) for v in p["q"]],
                        vertical_max_N=p["vertical_max"],
                        vertices_N={k: v.tolist() for k, v in p["polys"].items()
                                    if k != "allocation_one_way"}) for p in part["poly"]],
        figures=figs, timing_s={k: round(v, 2) for k, v in timing.items()},
        run_count=dict(run_count, total=sum(run_count.values())),
        loops=[dict(l, compile_s=round(l["compile_s"], 2)) for l in loops])


def reproduce(out: str = "report", workers: int | None = None, quick: bool = False,
              config: Config | None = None, progress=None) -> str:
    """Run the experiment set and write the report into ``out``; returns README.md's path.
    ``progress(step)`` is called after each run (``step``: what the run was for)."""
    t_start = time.perf_counter()
    cfg = config if config is not None else (QUICK if quick else FULL)
    workers = max(1, workers if workers else min(2, os.cpu_count() or 1))
    os.makedirs(out, exist_ok=True)
    limits = read_limits()
    timing = {}
    ex = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    side = ThreadPoolExecutor(1)

    def step(name):
        return (lambda: progress(name)) if progress is not None else None

    try:
        t0 = time.perf_counter()
        loops = compile_kernels(ex, cfg)  # 0. the kernels
        timing["compile_s"] = time.perf_counter() - t0
        # 1. the figure runs (every force a figure or claim needs)
        t0 = time.perf_counter()
        runs = run_figure_jobs(cfg, ex, step("figure runs"))
        timing["runs_s"] = time.perf_counter() - t0
        # what needs only the figure runs (analysis, figures) is made in a thread meanwhile
        early = side.submit(_from_runs, out, runs, limits, cfg)
        # 2. every threshold search at once
        t0 = time.perf_counter()
        specs, models, near, groups = search_specs(cfg, runs, limits)
        res, late = _run_all_searches(specs, models, near, workers, ex, side, early, out,
                                      limits, cfg, step("thresholds"))
        rows = search_rows(specs, res, models, groups, limits, cfg)
        timing["thresholds_s"] = time.perf_counter() - t0
        run_count = dict(figure=len(runs), searches=sum(r.runs for r in res.values()))
    finally:
        if ex is not None:
            ex.shutdown()
        side.shutdown(wait=True)

    part = early.result()
    static, figs = _late_part(out, early, late, rows["thr"], rows["sweep"], limits, cfg,
                              timing)
    results = results_of(part, rows, runs, limits, time.perf_counter() - t_start)
    details = details_of(part, rows, runs, limits, static, figs, cfg, workers, timing,
                         run_count, loops)
    write_results(os.path.join(out, "results.json"), results)
    write_json(os.path.join(out, "details.json"), details)
    readme = os.path.join(out, "README.md")
    write_text(readme, render_readme(results, details, runs, cfg))
    return readme
