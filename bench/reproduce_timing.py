"""Wall time of ``legcosim reproduce`` (the command, in a new process, into a temporary folder)
side by side with PathSim's run of the DC-motor loop of ``motor_loop.py`` (1 s simulated,
fixed-step RK4, dt 1e-4), which runs just before and just after it in this process; the ratio
is the reproduce wall over the mean of the two PathSim walls. Prints one JSON object.

    python bench/reproduce_timing.py [--workers 2] [--quick] [--cold] [--repeat-pathsim 2]

``--cold``: first a reproduce into an empty cache folder for the compiled loops
(``$LEGCOSIM_CACHE_DIR``, so it includes every compilation), then one with that cache (what a
second reproduce on the same machine costs). Without it, one reproduce with the user's cache.
Also reported: the step timings and run counts from ``details.json`` and the number of runs.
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
    n_thr = sum(t["runs"] for t in det["thresholds"].values())
    n_more = sum(t["runs"] for part in ("muscle_strength_sensitivity", "future_work")
                 for t in (det.get(part) or {}).values())
    cal = (res["calibration"].get("rederived") or {}).get("runs", 0)
    return dict(wall_s=round(wall, 2), steps_s=det["timing_s"],
                runs=dict(figure=len(det["runs"]), thresholds=n_thr, variants=n_more,
                          calibration=cal, total=len(det["runs"]) + n_thr + n_more + cal),
                threshold_N=res["threshold_N"])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--cold", action="store_true", help="also from an empty compile cache")
    p.add_argument("--repeat-pathsim", type=int, default=2,
                   help="PathSim runs before and after (each)")
    a = p.parse_args()
    out = {"workers": a.workers, "quick": a.quick, "cpu_count": os.cpu_count(),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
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
