"""Benchmark: the cost of streaming a run into its folder while it runs (runner/store/stream.py).

Measured in one process, side by side, each ``--repeat`` times (minimum reported): a
``legcosim run --out`` of a diagram (default diagrams/case1_conventional.yaml) for
``--t-end`` simulated seconds through ``api.run``, once with streaming off
(``LEGCOSIM_STREAM_INTERVAL`` = inf: only the final publish) and once with the default
interval (a flush about every second). Reported: both wall times (simulation and the final
run folder), the ratio streamed / not streamed, the flushes and the rows they wrote.

    .venv/bin/python bench/streaming.py            # human-readable
    .venv/bin/python bench/streaming.py --json     # one JSON object
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
sys.path.insert(0, ROOT)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--diagram", default=os.path.join(ROOT, "diagrams",
                                                      "case1_conventional.yaml"))
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    from legcosim.runner.api import library as api
    from legcosim.runner.store import stream, tracewriter

    seen = {}
    orig = tracewriter.TraceWriter.flush

    def counted(self, *args, **kw):
        seen["flushes"] = seen.get("flushes", 0) + 1
        r = orig(self, *args, **kw)
        seen["rows"] = self.rows
        return r

    tracewriter.TraceWriter.flush = counted
    work = tempfile.mkdtemp(prefix="legcosim_bench_stream_")
    wall = {"off": [], "on": []}
    try:
        for _ in range(a.repeat):
            for mode, interval in (("off", "inf"), ("on", str(stream.INTERVAL_S))):
                os.environ["LEGCOSIM_STREAM_INTERVAL"] = interval
                seen.clear()
                out = os.path.join(work, mode)
                t0 = time.perf_counter()
                _, res = api.run(a.diagram, t_end=a.t_end, out=out, force=True)
                wall[mode].append(time.perf_counter() - t0)
                assert res.ok, res.reason
                if mode == "on":
                    last = dict(seen)
    finally:
        tracewriter.TraceWriter.flush = orig
        shutil.rmtree(work, ignore_errors=True)
    off, on = min(wall["off"]), min(wall["on"])
    rec = dict(diagram=os.path.basename(a.diagram), t_end=a.t_end, repeat=a.repeat,
               wall_off_s=round(off, 4), wall_on_s=round(on, 4), ratio=round(on / off, 4),
               flushes=last.get("flushes", 0), rows_streamed=last.get("rows", 0),
               rows=len(res.traces))
    if a.json:
        print(json.dumps(rec))
        return
    print(f"{rec['diagram']}, {a.t_end:g} s simulated, {rec['rows']} rows, min of {a.repeat}:")
    print(f"  not streamed {off:.3f} s, streamed {on:.3f} s: ratio {on / off:.3f} "
          f"({rec['flushes']} flushes, {rec['rows_streamed']} rows streamed)")


if __name__ == "__main__":
    main()
