"""The edit -> run loop as a user waits for it: whole `legcosim run` processes, side by side
with a process that runs PathSim's DC-motor loop (``motor_loop.py``: 1 s, fixed-step RK4,
dt 1e-4), each started from the shell the same way and timed from start to exit.

    python bench/editloop.py [--repeat 3] [--reproduce] [--json]

In an empty cache (a new ``XDG_CACHE_HOME``, as on a new machine), in this order:
``cold``: the first ``legcosim run case1_muscle``; ``edit``: ``legcosim run case1_mono_only``
right after it (another structure: what a structural edit costs); ``warm``: ``legcosim run
case1_muscle`` again, ``--repeat`` times (median). A PathSim process runs before each of them;
each ratio is legcosim's process over the median PathSim process. ``--reproduce`` adds
``legcosim reproduce`` from an empty cache and then warm (slow: minutes). Prints a table, or one
JSON object with ``--json``. Every process may cache the bytecode of what it imports (as
Python does on a user's machine; ``$PYTHONDONTWRITEBYTECODE`` is dropped for both tools
unless ``--no-bytecode``).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PATHSIM = ("import sys; sys.path.insert(0, {here!r}); import motor_loop; "
           "r = motor_loop.run_pathsim(1e-4, 1.0); sys.exit(0 if r is not None else 3)")


def timed(cmd: list[str], env: dict, cwd: str) -> float:
    """Seconds from starting ``cmd`` to its exit (it must succeed)."""
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm runs (median; default 3)")
    ap.add_argument("--reproduce", action="store_true", help="also time legcosim reproduce")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--no-bytecode", action="store_true",
                    help="keep $PYTHONDONTWRITEBYTECODE (every process compiles its sources)")
    a = ap.parse_args(argv)
    exe = os.path.join(os.path.dirname(sys.executable), "legcosim")
    legcosim = [exe] if os.path.exists(exe) else [sys.executable, "-m", "legcosim.runner.cli"]
    pathsim = [sys.executable, "-c", PATHSIM.format(here=HERE)]
    diagrams = os.path.join(ROOT, "diagrams")
    out: dict = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                 "machine": f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}",
                 "bytecode_cached": not a.no_bytecode,
                 "pathsim_s": []}
    with tempfile.TemporaryDirectory(prefix="editloop_") as tmp:
        env = {k: v for k, v in os.environ.items() if k != "LEGCOSIM_CACHE_DIR"}
        env["XDG_CACHE_HOME"] = os.path.join(tmp, "cache")  # empty: a new machine
        env.pop("LEGCOSIM_ENGINE", None)
        if not a.no_bytecode:  # Python caches bytecode on a user's machine (both tools)
            env.pop("PYTHONDONTWRITEBYTECODE", None)

        def run(diagram: str) -> float:
            return timed(legcosim + ["run", os.path.join(diagrams, diagram + ".yaml"),
                                     "--out", os.path.join(tmp, "out"), "--force", "-q"],
                         env, tmp)

        def peer() -> None:
            out["pathsim_s"].append(timed(pathsim, env, tmp))

        peer()
        out["cold_s"] = run("case1_muscle")
        peer()
        out["edit_s"] = run("case1_mono_only")
        warm = []
        for _ in range(max(1, a.repeat)):
            peer()
            warm.append(run("case1_muscle"))
        out["warm_runs_s"] = warm
        out["warm_s"] = statistics.median(warm)
        if a.reproduce:
            rep = legcosim + ["reproduce", "--out", os.path.join(tmp, "report")]
            env2 = dict(env, XDG_CACHE_HOME=os.path.join(tmp, "cache2"))
            peer()
            out["reproduce_cold_s"] = timed(rep, env2, tmp)
            peer()
            out["reproduce_warm_s"] = timed(rep, env2, tmp)
        ps = statistics.median(out["pathsim_s"])
        out["pathsim_median_s"] = ps
        for key in ("cold", "edit", "warm", "reproduce_cold", "reproduce_warm"):
            if key + "_s" in out:
                out[key + "_x_pathsim"] = out[key + "_s"] / ps
    if a.json:
        print(json.dumps(out))
        return 0
    print(f"{out['date']}, {out['machine']}; PathSim process (median of "
          f"{len(out['pathsim_s'])}): {ps:.2f} s")
    targets = {"cold": 3.0, "edit": 1.5, "warm": 0.25, "reproduce_cold": 15.0,
               "reproduce_warm": 2.0}
    names = {"cold": "first `legcosim run case1_muscle` (empty cache)",
             "edit": "then `legcosim run case1_mono_only` (a structural edit)",
             "warm": f"`legcosim run case1_muscle` again (median of {len(warm)})",
             "reproduce_cold": "`legcosim reproduce`, empty cache",
             "reproduce_warm": "`legcosim reproduce` again"}
    print("| what the user does | legcosim | x PathSim process | target |")
    print("|---|---:|---:|---:|")
    for key, label in names.items():
        if key + "_s" in out:
            print(f"| {label} | {out[key + '_s']:.2f} s | {out[key + '_x_pathsim']:.2f}x | "
                  f"<= {targets[key]:g}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
