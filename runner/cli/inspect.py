"""``legcosim inspect FMU``: registered through the ``legcosim.commands`` entry point.

Prints the FMU's variables and what the ``fmu`` block makes of each (the thin CLI over
:func:`legcosim.runner.fmu.inspect.inspect_fmu`).
"""
from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("inspect", help="list an FMU's variables and the port or parameter "
                       "each becomes in the fmu block (or why not)")
    p.add_argument("fmu", help="the .fmu file")
    p.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    p.set_defaults(fn=_cmd)


def _cmd(a) -> int:
    from legcosim.blocks.base import BlockError

    from legcosim.runner.fmu.inspect import inspect_fmu

    try:
        info = inspect_fmu(a.fmu)
    except BlockError as e:
        print(f"{a.fmu}: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(info, indent=1))
        return 0
    about = f": {info['description']}" if info["description"] else ""
    print(f"{info['model_name']} (FMI {info['fmi_version']}){about}")
    if info["refused"] is not None:
        print(f"REFUSED by the fmu block: {info['refused']}")
    elif info["tolerated"]:
        print("the fmu block runs it with a warning (strict: true refuses it): "
              + "; ".join(" ".join(str(x).split()) for x in info["tolerated"]))
    else:
        print("the fmu block runs it")
    cols = ("name", "type", "causality", "variability", "initial", "start", "unit", "becomes")
    rows = [[str(r[c]) for c in cols] for r in info["variables"]]
    width = [max([len(c)] + [min(len(r[i]), 24) for r in rows]) for i, c in enumerate(cols[:-1])]
    print("  ".join(c.ljust(w) for c, w in zip(cols, width)) + "  becomes")
    for r in rows:
        print("  ".join(x.ljust(w) for x, w in zip(r, width)) + "  " + r[-1])
    return 0 if info["refused"] is None else 1
