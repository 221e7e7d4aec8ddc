"""``legcosim reproduce``: registered through the ``legcosim.commands`` entry point."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run the thesis' experiment set and write a report")
    p.add_argument("--out", default="report", help="report folder (default: report/)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--quick", action="store_true", help="coarser threshold tolerance")
    p.set_defaults(fn=_cmd)


def _cmd(a) -> int:
    from . import report

    path = report.reproduce(a.out, workers=a.workers, quick=a.quick)
    print(path)
    return 0
