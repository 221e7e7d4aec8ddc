"""``legcosim reproduce``: registered through the ``legcosim.commands`` entry point."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run the thesis' experiment set and write a report")
    p.add_argument("--out", default="report", metavar="DIR",
                   help="report folder: README.md, figures, results")
    p.add_argument("--workers", type=int, default=None, help="parallel runs (default: cores)")
    p.add_argument("--quick", action="store_true", help="a first look: thresholds to 4 N "
                   "(not 0.5 N), fewer figures; no calibration, sensitivity, capacity "
                   "readings, Case2-limit variants, #1/#3 capacity sweep, future-work or "
                   "mono-only threshold runs")
    p.set_defaults(fn=_cmd)


def _cmd(a) -> int:
    from . import report

    bar = None
    if sys.stderr.isatty():  # progress on a terminal only: pipes stay clean
        from tqdm import tqdm

        bar = tqdm(unit="run", leave=False, desc="reproduce")

    def progress(step):
        if bar.desc != step:
            bar.set_description_str(step, refresh=False)
        bar.update(1)
    try:
        path = report.reproduce(a.out, workers=a.workers, quick=a.quick,
                                progress=progress if bar is not None else None)
    finally:
        if bar is not None:
            bar.refresh()  # the last count, whatever tqdm's redraw interval skipped
            bar.close()
    print(path)
    return 0
