"""One run of case1_muscle with the bounded-QP allocation (both ``allocation`` blocks
``config=qp``, 1 s simulated) in three ways, side by side in this process:

``scipy``        the interpreted loop with the QP solved as before its kernel: the closed form
                 when it is within the bounds, else scipy (lsq_linear + SLSQP + exact polish,
                 ``BoundedQP.solve_scipy``);
``interpreted``  the interpreted loop running the QP kernel in Python;
``compiled``     the compiled loop (the kernel compiled with the diagram; the compile or cache
                 load is not part of the wall).

and, for reference, the same diagram with the 2-norm allocation (``mono_bi``, as shipped)
interpreted and compiled. Walls are the engine's (what ``run.json`` reports), the best of
``--repeat`` rounds; ``max_rel_diff`` is the largest difference between the scipy run's traces
and the compiled kernel's (relative to max(1, |trace|)).

    python bench/qp_allocation.py [--json] [--repeat N] [--force F]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from legcosim.blocks.leg import allocation, qp
from legcosim.runner.api import library as api

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _report import report  # noqa: E402 - bench/, beside this file

DIAGRAM = os.path.join(HERE, "..", "diagrams", "case1_muscle.yaml")
QP = ["alloc_st.config=qp", "alloc_sw.config=qp"]
_SOLVERS: dict = {}


def scipy_bounded_qp(B, n, m, xlo, tau, x, w, start):
    """``qp.bounded_qp`` (the block's QP in x = T/M: B = A diag(M), xlo <= x <= 1) as the
    block did it before the kernel: the closed form when it is within the bounds, else scipy
    (``BoundedQP.solve_scipy``), on the same problem (A = B, M = 1, lo = xlo)."""
    key = (tuple(B), tuple(xlo))
    q = _SOLVERS.get(key)
    if q is None:
        q = _SOLVERS[key] = qp.BoundedQP(np.reshape(B, (m, n)), np.ones(n), xlo)
    x0 = q._K @ np.asarray(tau)
    if np.all(x0 <= q.hi) and np.all(x0 >= q.lo):
        x[:n] = x0
    else:
        x[:n] = q.solve_scipy(np.asarray(tau))
    return 0.0


def one(over, engine, scipy=False):
    kernel = allocation.bounded_qp  # the name the block's kernel calls (the python engine)
    if scipy:
        allocation.bounded_qp = scipy_bounded_qp
    try:
        _, r = api.run(DIAGRAM, overrides=over, engine=engine)
    finally:
        allocation.bounded_qp = kernel
    return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--force", type=float, default=69.0)
    a = ap.parse_args(argv)
    base = [f"force.F={a.force!r}"]
    runs = {"scipy": (base + QP, "python", True), "interpreted": (base + QP, "python", False),
            "compiled": (base + QP, "compiled", False),
            "mono_bi_interpreted": (base, "python", False),
            "mono_bi_compiled": (base, "compiled", False)}
    one(base + QP, "compiled")  # compile or load the loops before timing
    one(base, "compiled")
    wall = {k: float("inf") for k in runs}
    last = {}
    for _ in range(a.repeat):  # interleaved rounds: load changes hit every variant alike
        for k, (over, engine, scipy) in runs.items():
            r = one(over, engine, scipy)
            wall[k] = min(wall[k], r.wall_s)
            last[k] = r
    x, y = last["scipy"].traces.to_numpy(), last["compiled"].traces.to_numpy()
    diff = (float(np.max(np.abs(x - y) / np.maximum(1.0, np.max(np.abs(x), axis=0))))
            if x.shape == y.shape else None)
    out = {"force": a.force, "status": {k: r.status for k, r in last.items()},
           "wall_s": {k: round(v, 4) for k, v in wall.items()},
           "scipy_over_interpreted": round(wall["scipy"] / wall["interpreted"], 2),
           "scipy_over_compiled": round(wall["scipy"] / wall["compiled"], 1),
           "interpreted_over_compiled": round(wall["interpreted"] / wall["compiled"], 1),
           "qp_over_mono_bi_interpreted": round(wall["interpreted"] /
                                                wall["mono_bi_interpreted"], 2),
           "qp_over_mono_bi_compiled": round(wall["compiled"] / wall["mono_bi_compiled"], 2),
           "max_rel_diff": diff}
    return report(out, a.json, TEXT)


#: the text report of main()'s result (bench/_report.py)
TEXT = ((None, "case1_muscle with allocation qp, 1 s simulated, force.F = {force} N: {status}"),
        (None, "engine wall [s], best of the rounds: {wall_s}"),
        (None, "scipy path / kernel interpreted: {scipy_over_interpreted}x; "
               "scipy path / kernel compiled: {scipy_over_compiled}x; "
               "interpreted / compiled: {interpreted_over_compiled}x"),
        (None, "QP / mono_bi: interpreted {qp_over_mono_bi_interpreted}x, "
               "compiled {qp_over_mono_bi_compiled}x"),
        ("max_rel_diff", "largest trace difference, scipy path vs compiled kernel: "
                         "{max_rel_diff:.1e}"))


if __name__ == "__main__":
    raise SystemExit(main())
