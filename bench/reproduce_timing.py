"""Wall time of ``legcosim reproduce`` (the command, in a new process, into a temporary folder)
side by side with PathSim's run of the DC-motor loop of ``motor_loop.py`` (1 s simulated,
fixed-step RK4, dt 1e-4), which runs just before and just after it in this process; the ratio
is the reproduce wall over the mean of the two PathSim walls. Prints one JSON object.

    python bench/reproduce_timing.py [--workers 2] [--quick] [--cold] [--repeat-pathsim 2]
                                     [--breakdown]

``--cold``: first a reproduce into an empty cache folder for the compiled loops
(``$LEGCOSIM_CACHE_DIR``, so it includes every compilation), then one with that cache (what a
second reproduce on the same machine costs). Without it, one reproduce with the user's cache.
Also reported: the step timings and run counts from ``details.json``.

``--breakdown`` adds, each measured in a fresh process of its own: the interpreter's start,
the imports of ``legcosim reproduce`` (pandas, numpy, ...), numba's import and the load of
every diagram's cached loop (what each worker of reproduce pays once), and per run in a warm
worker (the loop loaded, the files parsed before): the diagram's load (YAML, parameters,
blocks), the engine's preparation of the loop and the loop itself, for a failing and a
passing run of a conventional and a muscle diagram.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from motor_loop import run_pathsim  # noqa: E402

EXE = os.path.join(os.path.dirname(sys.executable), "legcosim")

#: the fresh-process measurements of --breakdown (run with this interpreter)
STARTUP = "import time; t0 = time.perf_counter(); import legcosim.repro.report; " \
          "print(time.perf_counter() - t0)"
LOADS = r"""
import json, time
from legcosim.repro import experiments as E
from legcosim.repro.future import FUTURE
t0 = time.perf_counter(); import numba; out = {"import_numba_s": time.perf_counter() - t0}
jobs = [(m, ()) for m in E.MODELS + (E.MONO,)] + [(m, tuple(x)) for m, x in FUTURE.values()]
loads = []
for m, extra in jobs:
    t0 = time.perf_counter()
    r = E.warm_up((m, extra))
    loads.append(dict(model=m, overrides=list(extra), engine=r["engine"],
                      wall_s=time.perf_counter() - t0))
out["loop_loads"] = loads
print(json.dumps(out))
"""
PER_RUN = r"""
import json, time
from legcosim.repro import experiments as E
from legcosim.runner.loader import diagram
from legcosim.runner.study import probe
out = {}
for m, F in (("case1_conventional", 50.0), ("case1_conventional", 30.0),
             ("case1_muscle", 75.0), ("case1_muscle", 60.0)):
    rows = []
    for i in range(6):
        t0 = time.perf_counter()
        L = diagram.load(E.diagram_path(m), overrides=[f"force.F={F!r}", "fail.stop=true"])
        t1 = time.perf_counter()
        r = probe.run_best(L.system)
        t2 = time.perf_counter()
        rows.append((t1 - t0, t2 - t1, r.info["compile_s"], r.wall_s))
    rows = rows[1:]  # the first: the loop's load (measured apart)
    mean = [sum(x[k] for x in rows) / len(rows) for k in range(4)]
    out[f"{m}@{F:g}"] = dict(status=r.status, engine=r.info["engine"], load_s=mean[0],
                             run_s=mean[1], prepare_s=mean[2], loop_s=mean[3])
print(json.dumps(out))
"""


def pathsim_s(n: int) -> list[float]:
    out = []
    for _ in range(n):
        r = run_pathsim(1e-4, 1.0)
        if r is None:
            return []
        out.append(r[0])
    return out


def reproduce(workers: int, quick: bool, env: dict) -> dict:
    with tempfile.TemporaryDirectory() as d:
        cmd = [EXE, "reproduce", "--out", os.path.join(d, "r"), "--workers", str(workers)]
        if quick:
            cmd.append("--quick")
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
        wall = time.perf_counter() - t0
        with open(os.path.join(d, "r", "details.json")) as f:
            det = json.load(f)
        with open(os.path.join(d, "r", "results.json")) as f:
            res = json.load(f)
    return dict(wall_s=round(wall, 2), steps_s=det["timing_s"], runs=det.get("run_count"),
                threshold_N=res["threshold_N"])


def _fresh(code: str, env: dict):
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=True, env=env)
    return json.loads(r.stdout.strip().splitlines()[-1])


def breakdown(env: dict) -> dict:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True, env=env)
    start = time.perf_counter() - t0
    out = dict(interpreter_start_s=round(start, 3),
               reproduce_imports_s=round(_fresh(STARTUP, env), 3))
    loads = _fresh(LOADS, env)
    out["import_numba_s"] = round(loads["import_numba_s"], 3)
    out["loop_loads"] = [dict(l, wall_s=round(l["wall_s"], 3)) for l in loads["loop_loads"]]
    out["loop_loads_total_s"] = round(sum(l["wall_s"] for l in loads["loop_loads"]), 3)
    out["per_run"] = {k: {a: (round(b, 4) if isinstance(b, float) else b)
                          for a, b in v.items()} for k, v in _fresh(PER_RUN, env).items()}
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--cold", action="store_true", help="also from an empty compile cache")
    p.add_argument("--repeat-pathsim", type=int, default=2,
                   help="PathSim runs before and after (each)")
    p.add_argument("--breakdown", action="store_true",
                   help="also the start-up, loop-load and per-run costs (fresh processes)")
    a = p.parse_args()
    out = {"workers": a.workers, "quick": a.quick, "cpu_count": os.cpu_count(),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "load_average": [round(x, 2) for x in os.getloadavg()]}
    before = pathsim_s(a.repeat_pathsim)
    runs = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ)
        if a.cold:
            env["LEGCOSIM_CACHE_DIR"] = cache
            runs["cold_cache"] = reproduce(a.workers, a.quick, env)
            runs["warm_cache"] = reproduce(a.workers, a.quick, env)
        else:
            runs["user_cache"] = reproduce(a.workers, a.quick, env)
        after = pathsim_s(a.repeat_pathsim)
        if a.breakdown:
            out["breakdown"] = breakdown(env)
    out["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    out["pathsim_s"] = [round(x, 3) for x in before + after]
    if before + after:
        ref = sum(before + after) / len(before + after)
        out["pathsim_mean_s"] = round(ref, 3)
        for r in runs.values():
            r["vs_pathsim"] = round(r["wall_s"] / ref, 2)
    out["reproduce"] = runs
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
