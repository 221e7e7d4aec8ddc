"""Wall time, compile time and real-time factor of every shipped diagram (1 s simulated each).

``wall_s`` is the best of ``--repeat`` runs of ``System.run`` (loop, setup and traces);
``compile_s`` the largest compile/load time of the compiled loop among them (0 for the
interpreted loop); ``engine`` which loop ran and ``not_compiled`` why not the compiled one.

    python bench/diagrams.py [--json]
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import time

from legcosim.runner import compiled, diagram

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs")
    a = ap.parse_args()
    rows = {}
    for path in sorted(glob.glob(os.path.join(ROOT, "diagrams", "*.yaml"))):
        name = os.path.splitext(os.path.basename(path))[0]
        best, compile_s = float("inf"), 0.0
        for _ in range(a.repeat):
            ld = diagram.load(path)
            t0 = time.perf_counter()
            res = ld.system.run()
            best = min(best, time.perf_counter() - t0)
            compile_s = max(compile_s, res.info.get("compile_s", 0.0))
        why = compiled.why_not(ld.system, res.info["schedule"])
        rows[name] = dict(blocks=len(ld.system.blocks), wall_s=round(best, 4),
                          compile_s=round(compile_s, 4),
                          realtime_factor=round(ld.t_end / best, 2), status=res.status,
                          engine=res.info.get("engine", "python"), not_compiled=why)
    if a.json:
        print(json.dumps(rows))
    else:
        for k, r in rows.items():
            print(f"{k:<28} {r['blocks']:>3} blocks  {r['wall_s']:7.3f} s  "
                  f"{r['realtime_factor']:6.2f}x real time  {r['status']}  {r['engine']} loop"
                  f" (compile {r['compile_s']:.2f} s)"
                  + (f"  [{r['not_compiled']}]" if r["not_compiled"] else ""))


if __name__ == "__main__":
    main()
