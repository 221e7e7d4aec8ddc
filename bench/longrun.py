"""Benchmark (issue #26): long runs, what a simulated second costs and how much memory a run
takes, by its length.

For each ``--t-end``, ``legcosim run DIAGRAM --set fail.stop=false --t-end T --out DIR
--force -q`` in a new process, as a user runs it (after one warm-up run, so the kernels come
from the compile cache): the step loop's time (``wall_s`` of run.json; ``trace_s``: the part
of it spent handing rows to the trace writer), the whole process's wall time, its peak RSS
(the child's ``ru_maxrss``), the size of ``traces.parquet`` and, with ``--csv``, of
``traces.csv`` and the process time of that run (a second run with ``--csv``). Each figure
is the best of ``--repeat`` runs (the least disturbed on a shared machine: the smallest
time, the median peak RSS). Then the issue's measures: ``(process(30) - process(1))
/ (wall_s(30) - wall_s(1))`` (target <= 2) and the peak RSS of 30 s against 1 s (target
<= 300 MB and <= 60 MB more), and of the longest run (600 s: < 400 MB).

    .venv/bin/python bench/longrun.py                       # 1, 20, 30, 60 s
    .venv/bin/python bench/longrun.py --t-end 1 30 600      # with the 600 s run
    .venv/bin/python bench/longrun.py --csv --json          # the CSV too; one JSON object
    .venv/bin/python bench/longrun.py --no-traces           # and the runs without a file
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _report import report  # noqa: E402

EXE = os.path.join(os.path.dirname(sys.executable), "legcosim")
MB = 1e6


def one_run(diagram: str, sets: list[str], t_end: float, out: str, csv: bool) -> dict:
    """One ``legcosim run`` in a new process: its figures."""
    argv = [EXE, "run", diagram, "--t-end", f"{t_end:g}", "--out", out, "--force", "-q"]
    for s in sets:
        argv += ["--set", s]
    if csv:
        argv.append("--csv")
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = p.stderr.read().decode(errors="replace")
    _, status, ru = os.wait4(p.pid, 0)
    process = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(argv)}: exit {p.returncode}\n{err}")
    with open(os.path.join(out, "run.json")) as f:
        meta = json.load(f)
    size = {f["name"]: f["bytes"] for f in meta["files"]}
    rows = meta.get("rows", meta["files"][0]["rows"])  # (a legcosim before #26: no "rows")
    return dict(wall_s=meta["wall_s"], trace_s=meta.get("trace_s", 0.0), process_s=process,
                rss_mb=ru.ru_maxrss * 1024 / MB, rows=rows,
                parquet_mb=size["traces.parquet"] / MB,
                csv_mb=size.get("traces.csv", 0) / MB if csv else None)


NO_TRACES = """\
import sys
import pyarrow.parquet  # noqa: F401 - imported as by a run that writes its traces
from legcosim.runner.loader import diagram
loaded = diagram.load(sys.argv[1], overrides=sys.argv[3:], t_end=float(sys.argv[2]))
res = loaded.system.run(on_chunk=lambda T, j, columns: None, keep=False)
print(res.wall_s, res.info["rows"])
"""


def no_traces_run(diagram: str, sets: list[str], t_end: float) -> dict:
    """The same run in a new process, its rows handed to a hook that drops them: the
    simulation's own time and peak RSS (pyarrow imported, as a run that writes imports it)."""
    p = subprocess.Popen([sys.executable, "-c", NO_TRACES, diagram, f"{t_end:g}", *sets],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out = p.stdout.read().decode()
    err = p.stderr.read().decode(errors="replace")
    _, status, ru = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"the run without traces failed:\n{err}")
    return dict(wall_s=float(out.split()[0]), rss_mb=ru.ru_maxrss * 1024 / MB)


def best_run(args, t_end: float, work: str, csv: bool) -> dict:
    """``--repeat`` runs: the smallest times, the median sizes and peak RSS."""
    runs = [one_run(args.diagram, args.set, t_end, os.path.join(work, "r"), csv)
            for _ in range(args.repeat)]
    rec = {}
    for k in runs[0]:
        vals = [r[k] for r in runs]
        rec[k] = None if vals[0] is None else min(vals) if k.endswith("_s") else \
            statistics.median(vals)
    rec["rows"] = int(rec["rows"])
    return rec


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--diagram", default="case1_muscle")
    ap.add_argument("--set", action="append", default=None,
                    help="as for legcosim run (default: fail.stop=false, so the leg "
                    "runs however long)")
    ap.add_argument("--t-end", type=float, nargs="+", default=[1.0, 20.0, 30.0, 60.0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--csv", action="store_true", help="also a run with --csv per t_end")
    ap.add_argument("--no-traces", action="store_true", help="also each run without a trace "
                    "file (its rows dropped): the simulation's own peak RSS")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    args.set = ["fail.stop=false"] if args.set is None else args.set
    work = tempfile.mkdtemp(prefix="legcosim_bench_longrun_")
    load0 = os.getloadavg()
    try:
        one_run(args.diagram, args.set, min(args.t_end), os.path.join(work, "r"), False)
        rows = []
        for t in args.t_end:
            rec = dict(t_end=t, **best_run(args, t, work, False))
            if args.csv:
                c = best_run(args, t, work, True)
                rec.update(csv_mb=c["csv_mb"], csv_process_s=c["process_s"])
            if args.no_traces:
                n = [no_traces_run(args.diagram, args.set, t) for _ in range(args.repeat)]
                rec.update(bare_wall_s=min(x["wall_s"] for x in n),
                           bare_rss_mb=statistics.median(x["rss_mb"] for x in n))
            rows.append(rec)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    by = {r["t_end"]: r for r in rows}
    out = dict(diagram=args.diagram, set=args.set, repeat=args.repeat, machine=machine(),
               date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               load=[round(x, 2) for x in load0 + os.getloadavg()], rows=rows,
               cost_ratio=None, cost_ratio_stepping=None, cost_ratio_bare=None, rss_30_mb=None,
               rss_delta_mb=None, longest=None)
    if 1.0 in by and 30.0 in by:
        a, b = by[1.0], by[30.0]
        dp = b["process_s"] - a["process_s"]
        out["cost_ratio"] = round(dp / (b["wall_s"] - a["wall_s"]), 3)
        # the same over the stepping alone: wall_s without the time the loop spent handing
        # rows over (trace_s: copying them, waiting for a flush to reach the disk)
        out["cost_ratio_stepping"] = round(dp / ((b["wall_s"] - b["trace_s"])
                                                 - (a["wall_s"] - a["trace_s"])), 3)
        if args.no_traces:  # and over the loop of a run that writes no trace file
            out["cost_ratio_bare"] = round(dp / (b["bare_wall_s"] - a["bare_wall_s"]), 3)
        out["rss_30_mb"], out["rss_delta_mb"] = round(b["rss_mb"], 1), \
            round(b["rss_mb"] - a["rss_mb"], 1)
    last = rows[-1]
    out["longest"] = f"{last['t_end']:g} s: peak RSS {last['rss_mb']:.0f} MB"
    if args.json:
        return report(out, True, ())
    print(f"{args.diagram} --set {' '.join(args.set)}; {out['machine']}; {out['date']}; load "
          f"{out['load'][0]:.2f} before, {out['load'][3]:.2f} after; best of {args.repeat}")
    head = "| t_end | rows | loop (`wall_s`) | of it, traces (`trace_s`) | whole process | " \
           "peak RSS | traces.parquet |" + (" traces.csv | process with --csv |"
                                            if args.csv else "") + \
        (" no trace file: loop, peak RSS |" if args.no_traces else "")
    print(head)
    print("|" + "---|" * head.count(" |"))
    for r in rows:
        line = (f"| {r['t_end']:g} s | {r['rows']} | {r['wall_s']:.3f} s | "
                f"{r['trace_s']:.3f} s | {r['process_s']:.2f} s | {r['rss_mb']:.0f} MB | "
                f"{r['parquet_mb']:.1f} MB |")
        if args.csv:
            line += f" {r['csv_mb']:.1f} MB | {r['csv_process_s']:.2f} s |"
        if args.no_traces:
            line += f" {r['bare_wall_s']:.3f} s, {r['bare_rss_mb']:.0f} MB |"
        print(line)
    if out["cost_ratio"] is not None:
        print(f"(process(30) - process(1)) / (wall_s(30) - wall_s(1)) = {out['cost_ratio']:.2f} "
              f"(target <= 2; over wall_s - trace_s: {out['cost_ratio_stepping']:.2f}"
              + (f", over the loop without a trace file: {out['cost_ratio_bare']:.2f}"
                 if args.no_traces else "") + "); "
              f"peak RSS 30 s {out['rss_30_mb']:.0f} MB, "
              f"{out['rss_delta_mb']:+.0f} MB over 1 s (targets <= 300 MB, <= 60 MB)")
    print(f"longest run: {out['longest']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
