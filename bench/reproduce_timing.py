"""Wall time of ``legcosim reproduce``: the four failure thresholds alone, then the whole
report (into a temporary folder). Prints one JSON object.

    python bench/reproduce_timing.py [--workers 2] [--quick] [--skip-full]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from legcosim.repro import report  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--skip-full", action="store_true", help="time only the thresholds")
    a = p.parse_args()
    cfg = report.QUICK if a.quick else report.FULL
    out = {"workers": a.workers, "quick": a.quick, "cpu_count": os.cpu_count(),
           "tol_N": cfg.tol, "bracket_N": [cfg.lo, cfg.hi]}
    t0 = time.perf_counter()
    ex = ProcessPoolExecutor(max_workers=a.workers) if a.workers > 1 else None
    try:
        thr = report.find_thresholds(cfg, a.workers, ex)
    finally:
        if ex is not None:
            ex.shutdown()
    out["thresholds_wall_s"] = round(time.perf_counter() - t0, 2)
    out["thresholds"] = {m: dict(threshold_N=r["threshold"], lowest_failure_N=r["lowest_failure"],
                                 runs=r["runs"], wall_s=r["wall_s"]) for m, r in thr.items()}
    if not a.skip_full:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            report.reproduce(d, workers=a.workers, quick=a.quick)
            out["reproduce_wall_s"] = round(time.perf_counter() - t0, 2)
            with open(os.path.join(d, "details.json")) as f:
                out["reproduce_steps_s"] = json.load(f)["timing_s"]
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
