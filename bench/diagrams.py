"""Wall time, compile time and real-time factor of every shipped diagram (1 s simulated each).

A diagram whose blocks all have kernels runs the compiled loop (``engine: compiled``): its
first run compiles it, or loads it from the cache (``compile_s``; with ``--cold`` the cache
folder starts empty, so it is the compilation); the others (``--repeat``) load it from the
cache in this process (``cached_s``, the largest of their load times). Otherwise the
interpreted loop runs (``compile_s`` 0, ``not_compiled`` says why).

``wall_s``: the best of the repeated runs of ``System.run`` (from the call to the traces:
setup, loop and DataFrame, not the compile/load time); ``engine_wall_s``: the engine's own
wall of that run, its stepping loop (``run.json``'s ``wall_s``, timed as PathSim's
``Simulation.run``); ``setup_s``: the blocks' setup before the loop in the diagram's first
run (``run.json``'s ``setup_s``: with ``--only NAME`` the process's first, what one
``legcosim run`` reports, including the imports blocks do in ``setup``, e.g. scipy's for the
muscles); ``first_engine_wall_s``: the engine wall of the diagram's first run;
``realtime_factor``: simulated seconds per ``wall_s``. With ``--pathsim`` the DC-motor loop
of ``motor_loop.py`` runs in PathSim before and after the diagrams, in this process, and
``vs_pathsim`` is the mean PathSim wall over ``engine_wall_s`` (``first_vs_pathsim``: over
``first_engine_wall_s``).

    python bench/diagrams.py [--json] [--repeat N] [--cold] [--pathsim] [--only NAME ...]
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import tempfile
import time

from legcosim.runner.loader import diagram
from legcosim.runner.engine.master import WiringError

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")


def measure(path: str, repeat: int) -> dict:
    first, why = None, None
    try:  # refused before the loop when a block has no kernel
        first = diagram.load(path).system.run(engine="compiled")
    except WiringError as e:
        why = e.message.removeprefix("cannot compile the step loop: ")
    engine = "compiled" if why is None else "python"
    best, cached = None, 0.0
    for _ in range(max(1, repeat)):
        ld = diagram.load(path)
        t0 = time.perf_counter()
        res = ld.system.run(engine=engine)
        wall = time.perf_counter() - t0 - res.info.get("compile_s", 0.0)
        cached = max(cached, res.info.get("compile_s", 0.0))
        if best is None or wall < best[0]:
            best = (wall, res)
    wall, res = best
    return dict(blocks=len(ld.system.blocks), wall_s=round(wall, 4),
                engine_wall_s=round(res.wall_s, 4),
                first_engine_wall_s=round(first.wall_s, 4) if first is not None else None,
                setup_s=round(first.info.get("setup_s", 0.0), 4) if first is not None else None,
                compile_s=round(first.info["compile_s"], 4) if first is not None else 0.0,
                compiled_now=bool(first is not None and first.info.get("compiled_now")),
                cached_s=round(cached, 4) if first is not None else 0.0,
                realtime_factor=round(ld.t_end / wall, 2), status=res.status,
                engine=res.info.get("engine", "python"), not_compiled=why)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs")
    ap.add_argument("--cold", action="store_true", help="compile into an empty cache folder")
    ap.add_argument("--pathsim", action="store_true", help="PathSim's motor loop beside")
    ap.add_argument("--only", nargs="*", help="diagram names (default: all shipped)")
    a = ap.parse_args()
    tmp = None
    if a.cold:
        tmp = tempfile.TemporaryDirectory()
        os.environ["LEGCOSIM_CACHE_DIR"] = tmp.name
    ps = []
    if a.pathsim:
        sys.path.insert(0, HERE)
        from motor_loop import run_pathsim

        r = run_pathsim(1e-4, 1.0)
        ps += [r[0]] if r else []
    rows = {}
    for path in sorted(glob.glob(os.path.join(ROOT, "diagrams", "*.yaml"))):
        name = os.path.splitext(os.path.basename(path))[0]
        if a.only and name not in a.only:
            continue
        rows[name] = measure(path, a.repeat)
    if a.pathsim:
        r = run_pathsim(1e-4, 1.0)
        ps += [r[0]] if r else []
        if ps:
            ref = sum(ps) / len(ps)
            for r in rows.values():
                r["vs_pathsim"] = round(ref / r["engine_wall_s"], 2)
                if r["first_engine_wall_s"]:
                    r["first_vs_pathsim"] = round(ref / r["first_engine_wall_s"], 2)
            rows["_pathsim_motor_loop"] = dict(wall_s=[round(x, 3) for x in ps],
                                               mean_s=round(ref, 3))
    if tmp is not None:
        tmp.cleanup()
    if a.json:
        print(json.dumps(rows))
        return
    for k, r in rows.items():
        if k.startswith("_"):
            print(f"PathSim motor loop (RK4, 1 s): {r['wall_s']} s")
            continue
        print(f"{k:<28} {r['blocks']:>3} blocks  {r['wall_s']:7.3f} s  "
              f"{r['realtime_factor']:6.2f}x real time  {r['status']}  {r['engine']} loop"
              f" (compile {r['compile_s']:.2f} s, cached {r['cached_s']:.2f} s)"
              + (f"  {r['vs_pathsim']:.1f}x PathSim" if "vs_pathsim" in r else "")
              + (f"  [{r['not_compiled']}]" if r["not_compiled"] else ""))


if __name__ == "__main__":
    main()
