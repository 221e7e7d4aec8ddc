"""Benchmark: the cost per step of running FMUs isolated in worker processes
(``isolate: true`` / ``legcosim run --isolate-fmus``, runner/engine/isolate.py).

Measured in one process, side by side, each ``--repeat`` times (minimum reported):

1. ``in_process``: diagrams/case1_muscle_fmu.yaml (11 wire-motor FMUs and 2 leg-plant FMUs,
   FMI 3.0, 1e-4 s base step) for ``--t-end`` simulated seconds, FMUs in legcosim's process;
2. ``isolated``: the same diagram with every FMU in its own worker process (each step then
   costs two pipe round trips per FMU: outputs and update);
3. ``start``: the wall time of the isolated run's setup (starting 13 workers, each
   importing legcosim and loading its FMU) is included in (2); it is measured separately as
   the run of a 1-tick version.

Reported: the wall times, the ratio isolated / in-process, and the isolation cost per FMU
step ``(isolated - in_process - start) / (ticks * n_fmus)`` in microseconds.

    .venv/bin/python bench/isolation.py            # human-readable
    .venv/bin/python bench/isolation.py --json     # one JSON object
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
sys.path.insert(0, ROOT)

DIAGRAM = os.path.join(ROOT, "diagrams", "case1_muscle_fmu.yaml")


def timed_run(isolated: bool, t_end: float) -> tuple[float, int, int]:
    from legcosim.runner.loader import diagram
    from legcosim.runner.api.library import isolate_fmus

    loaded = diagram.load(DIAGRAM, t_end=t_end)
    n = isolate_fmus(loaded.system) if isolated else 0
    t0 = time.perf_counter()
    res = loaded.system.run()
    wall = time.perf_counter() - t0
    if not res.ok:
        raise SystemExit(f"bench run failed: {res.reason}")
    return wall, res.ticks, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    from legcosim.runner.fmu.make import build as fmubuild

    if not (fmubuild.DEFAULT_OUT_DIR / "dc_motor_wire_fmi3.fmu").is_file():
        fmubuild.build_all()
    r_in, r_iso, r_start = [], [], []
    ticks = n_fmus = 0
    for _ in range(a.repeat):
        w, ticks, _n = timed_run(False, a.t_end)
        r_in.append(w)
        w, ticks, n_fmus = timed_run(True, a.t_end)
        r_iso.append(w)
        r_start.append(timed_run(True, 1e-4)[0])
    w_in, w_iso, w_start = min(r_in), min(r_iso), min(r_start)
    per_step = (w_iso - w_in - w_start) / (ticks * n_fmus) * 1e6
    out = dict(diagram=os.path.relpath(DIAGRAM, ROOT), t_end=a.t_end, ticks=ticks,
               fmus=n_fmus, in_process_s=round(w_in, 4), isolated_s=round(w_iso, 4),
               start_s=round(w_start, 4), ratio=round(w_iso / w_in, 2),
               isolation_us_per_fmu_step=round(per_step, 2), repeat=a.repeat)
    if a.json:
        print(json.dumps(out))
        return
    print(f"{out['diagram']}: {ticks} ticks, {n_fmus} FMUs (min of {a.repeat})")
    print(f"  in process : {w_in:8.3f} s")
    print(f"  isolated   : {w_iso:8.3f} s  ({w_iso / w_in:.1f}x; of which start {w_start:.3f} s)")
    print(f"  isolation cost per FMU step: {per_step:.1f} us (two pipe round trips)")


if __name__ == "__main__":
    main()
