"""Wall time and real-time factor of every shipped diagram (1 s simulated each).

    python bench/diagrams.py [--json]
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import time

from legcosim.runner import diagram

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs")
    a = ap.parse_args()
    rows = {}
    for path in sorted(glob.glob(os.path.join(ROOT, "diagrams", "*.yaml"))):
        name = os.path.splitext(os.path.basename(path))[0]
        best = float("inf")
        for _ in range(a.repeat):
            ld = diagram.load(path)
            t0 = time.perf_counter()
            res = ld.system.run()
            best = min(best, time.perf_counter() - t0)
        rows[name] = dict(blocks=len(ld.system.blocks), wall_s=round(best, 4),
                          realtime_factor=round(ld.t_end / best, 2), status=res.status)
    if a.json:
        print(json.dumps(rows))
    else:
        for k, r in rows.items():
            print(f"{k:<28} {r['blocks']:>3} blocks  {r['wall_s']:7.3f} s  "
                  f"{r['realtime_factor']:6.2f}x real time  {r['status']}")


if __name__ == "__main__":
    main()
