"""Benchmark: the Case1 muscle diagram with its 11 wire motors and 2 leg plants as FMI 3.0
FMUs (diagrams/case1_muscle_fmu.yaml), 1 s simulated at the 1e-4 s base step.

Measured in one process, one after the other:

1. ``diagram``: ``System.run`` of case1_muscle_fmu.yaml (wall time incl. FMU setup, and the
   engine's own loop time), its real-time factor (simulated s per wall s);
2. ``raw_fmi``: the same FMU instances (set up again, same parameters), stepped 10 000 times
   in a bare Python loop making exactly the FMI calls the ``fmu`` block makes per step
   (SetFloat64 of the inputs, DoStep, GetFloat64 of the outputs, through the block's own
   ctypes function pointers and buffers), inputs held;
3. ``fmu_block``: the same loop calling each block's ``update`` (the fmu block's Python
   wrapper around those calls);
4. ``fmpy_api``: the same calls through fmpy's high-level ``FMU3Slave.setFloat64`` /
   ``doStep`` / ``getFloat64`` (what a script using fmpy directly would pay);
5. ``python_diagram``: case1_muscle.yaml, the same diagram with the Python blocks;
6. ``pathsim``: PathSim's DC-motor loop of ``bench/motor_loop.py`` (RK4, dt 1e-4, as long),
   when PathSim is installed: ``speedup_vs_pathsim`` is its wall time over the diagram's
   engine wall (``wall_s`` of run.json), the yardstick of issue #14.

``--engine compiled`` runs the diagram in the compiled step loop (the FMUs called through
their C function pointers from the loop; every block needs a kernel); its first, untimed run
compiles into the cache unless it is there (``compile_s``). The default ``auto`` is the
engine's: for this 1 s run the compiled loop (compiled first when it is not cached);
``python`` forces the interpreted loop.

Reported ratios: ``diagram / raw_fmi`` (the whole master -- the other 60 Python blocks,
the schedule, logging and the fmu wrapper -- relative to the bare FMI calls it makes) and
``fmu_block / raw_fmi`` (the wrapper alone).

    .venv/bin/python bench/fmu_muscle.py          # human-readable
    .venv/bin/python bench/fmu_muscle.py --json   # one JSON object

The FMUs are taken from fmus/build (built first when missing, or always with ``--build``).
Every measurement is repeated ``--repeat`` times (default 3) and the minimum is reported (the
wall times of a shared machine vary by tens of percent from run to run).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
sys.path.insert(0, ROOT)
from _report import report  # noqa: E402 - bench/, beside this file

DIAGRAM = os.path.join(ROOT, "diagrams", "case1_muscle_fmu.yaml")
PY_DIAGRAM = os.path.join(ROOT, "diagrams", "case1_muscle.yaml")


def ensure_fmus(force: bool) -> None:
    from legcosim.runner.fmu.make import build as fmubuild
    names = [f"{n}_fmi{v}.fmu" for d in fmubuild.fmu_sources() for n in fmubuild.fmu_names(d)
             for v in (2, 3)]
    if force or not all((fmubuild.DEFAULT_OUT_DIR / n).is_file() for n in names):
        fmubuild.build_all()


def fmu_blocks(system):
    from legcosim.runner.fmu import FMUBlock
    return {n: b for n, b in system.blocks.items() if isinstance(b, FMUBlock)}


def held_inputs(blk):
    """Zero inputs of the block's port widths (the motors then hold, the plants fall: the
    FMUs' per-step work does not depend on the values)."""
    return tuple(0.0 if w == 1 else np.zeros(w) for w in (p.width for p in blk.in_ports))


def bare_loop(blocks, n_steps: int, dt: float, mode: str) -> float:
    """Wall time of n_steps steps of every block, in one of three ways (see module doc)."""
    import ctypes
    for b in blocks:
        b.setup()
        b.outputs(0.0, *held_inputs(b))  # leaves initialization mode (start on reference)
    if mode == "raw_fmi":
        calls = []
        for b in blocks:
            u = held_inputs(b)
            for (a, e), x in zip(b._in_slices, u):  # inputs in the block's buffer, held
                b._in_np[a:e] = x
            calls.append((b._f_set, b._set_args, b._f_step, b._cp, b._dt_c, b._step_tail,
                          b._f_get, b._get_args, b._out_buf, b._nout))
        c_double = ctypes.c_double
        t0 = time.perf_counter()
        for k in range(n_steps):
            t = k * dt
            for f_set, sa, f_step, cp, dtc, tail, f_get, ga, ob, nout in calls:
                if f_set(*sa) > 1 or f_step(cp, c_double(t), dtc, *tail) > 1 or f_get(*ga) > 1:
                    raise RuntimeError("FMI call failed")
                y = tuple(ob[:nout])  # noqa: F841 - the block converts its outputs too
        wall = time.perf_counter() - t0
    elif mode == "fmu_block":
        ups = [(b.update, held_inputs(b)) for b in blocks]
        t0 = time.perf_counter()
        for k in range(n_steps):
            t = k * dt
            for up, u in ups:
                up(t, *u)
        wall = time.perf_counter() - t0
    elif mode == "fmpy_api":
        plan = []
        for b in blocks:
            s = b._slave
            in_vr = list(b._in_vr[:b._nin])
            out_vr = list(b._out_vr[:b._nout])
            vals = list(np.hstack([np.atleast_1d(x) for x in held_inputs(b)]))
            plan.append((s, in_vr, vals, out_vr))
        t0 = time.perf_counter()
        for k in range(n_steps):
            t = k * dt
            for s, in_vr, vals, out_vr in plan:
                s.setFloat64(in_vr, vals)
                s.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
                s.getFloat64(out_vr)
        wall = time.perf_counter() - t0
    else:
        raise ValueError(mode)
    for b in blocks:
        b.close()
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated time, s (default 1)")
    ap.add_argument("--build", action="store_true", help="rebuild the FMUs first")
    ap.add_argument("--no-python", action="store_true", help="skip the Python-block diagram")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions, minimum reported")
    ap.add_argument("--engine", choices=("compiled", "python", "auto"), default="auto",
                    help="the diagram's step loop (default: auto)")
    ap.add_argument("--no-pathsim", action="store_true", help="skip PathSim's motor loop")
    args = ap.parse_args(argv)
    rep = max(1, args.repeat)

    ensure_fmus(args.build)
    from legcosim.runner.loader import diagram

    loaded = diagram.load(DIAGRAM, t_end=args.t_end)
    sysm = loaded.system
    fmus = fmu_blocks(sysm)
    dt = loaded.step
    n_steps = int(round(args.t_end / dt))
    blocks = list(fmus.values())
    wall = raw = wrapped = api = pwall = math.inf
    engine = math.inf
    ploaded = None if args.no_python else diagram.load(PY_DIAGRAM, t_end=args.t_end)
    first = sysm.run(engine=args.engine)  # compiles (or loads) the loop: not timed
    if not first.ok:
        raise RuntimeError(f"diagram run failed: {first.reason}")
    ps_wall = math.inf
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from motor_loop import run_pathsim
    for _ in range(rep):  # interleaved, so that load changes hit every measurement alike
        t0 = time.perf_counter()
        res = sysm.run(engine=args.engine)
        w = time.perf_counter() - t0
        if not res.ok:
            raise RuntimeError(f"diagram run failed: {res.reason}")
        wall, engine = min(wall, w), min(engine, res.wall_s)
        raw = min(raw, bare_loop(blocks, n_steps, dt, "raw_fmi"))
        wrapped = min(wrapped, bare_loop(blocks, n_steps, dt, "fmu_block"))
        api = min(api, bare_loop(blocks, n_steps, dt, "fmpy_api"))
        if ploaded is not None:
            t0 = time.perf_counter()
            pres = ploaded.system.run(engine=args.engine)
            pwall = min(pwall, time.perf_counter() - t0)
            if not pres.ok:
                raise RuntimeError(f"Python diagram run failed: {pres.reason}")
        ps = None if args.no_pathsim else run_pathsim(1e-4, args.t_end)
        if ps is not None:
            ps_wall = min(ps_wall, ps[0])
    out = {
        "t_end": args.t_end, "steps": n_steps, "step_s": dt, "fmu_instances": len(blocks),
        "blocks": len(sysm.blocks), "fmi_version": 3,
        "repeat": rep, "diagram_wall_s": wall, "diagram_engine_s": engine,
        "realtime_factor": args.t_end / wall,
        "raw_fmi_s": raw, "fmu_block_s": wrapped, "fmpy_api_s": api,
        "diagram_over_raw_fmi": wall / raw, "fmu_block_over_raw_fmi": wrapped / raw,
        "fmpy_api_over_raw_fmi": api / raw,
        "raw_fmi_us_per_instance_step": raw / (n_steps * len(blocks)) * 1e6,
        "fmu_block_us_per_instance_step": wrapped / (n_steps * len(blocks)) * 1e6,
        "python_diagram_wall_s": None, "engine": res.info["engine"],
        "compile_s": first.info["compile_s"], "compiled_now": first.info["compiled_now"],
        "pathsim_motor_loop_wall_s": None if math.isinf(ps_wall) else ps_wall,
    }
    if not math.isinf(ps_wall):
        out["speedup_vs_pathsim"] = ps_wall / engine
        out["speedup_vs_pathsim_wall"] = ps_wall / wall
    if ploaded is not None:
        out["python_diagram_wall_s"] = pwall
        out["python_realtime_factor"] = args.t_end / pwall
    return report(out, args.json, TEXT)


#: the text report of main()'s result (bench/_report.py)
TEXT = (
    (None, "case1_muscle_fmu.yaml: {blocks} blocks, {fmu_instances} FMI 3.0 FMU instances, "
           "{steps} steps of {step_s:g} s ({t_end:g} s simulated), best of {repeat}"),
    (None, "  diagram:     wall {diagram_wall_s:.3f} s (engine loop {diagram_engine_s:.3f} s, "
           "{engine}), real-time factor {realtime_factor:.2f}; first run: compile/load "
           "{compile_s:.2f} s (compiled now: {compiled_now})"),
    (None, "  raw FMI:     {raw_fmi_s:.3f} s for the same set/doStep/get calls in a bare loop "
           "({raw_fmi_us_per_instance_step:.2f} us per instance and step)"),
    (None, "  fmu block:   {fmu_block_s:.3f} s calling the blocks' update() "
           "({fmu_block_us_per_instance_step:.2f} us per instance and step)"),
    (None, "  fmpy API:    {fmpy_api_s:.3f} s through FMU3Slave.setFloat64/doStep/getFloat64"),
    (None, "  ratios: diagram / raw FMI = {diagram_over_raw_fmi:.2f}, fmu block / raw FMI = "
           "{fmu_block_over_raw_fmi:.2f}, fmpy API / raw FMI = {fmpy_api_over_raw_fmi:.2f}"),
    ("python_diagram_wall_s", "  case1_muscle.yaml (Python blocks): wall "
                              "{python_diagram_wall_s:.3f} s, real-time factor "
                              "{python_realtime_factor:.2f}"),
    ("pathsim_motor_loop_wall_s", "  PathSim DC-motor loop (RK4, dt 1e-4, same time): wall "
                                  "{pathsim_motor_loop_wall_s:.3f} s; the diagram's engine is "
                                  "{speedup_vs_pathsim:.1f}x faster (wall incl. setup: "
                                  "{speedup_vs_pathsim_wall:.1f}x)"),
)

if __name__ == "__main__":
    sys.exit(main())
