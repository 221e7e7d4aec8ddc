"""Benchmark: Model Exchange FMUs in the ``fmu`` block (runner/fmu/me.py), accuracy and speed
of its two solvers against fmpy's own Model Exchange loop.

1. ``ball``: the ME-only bouncing ball of the tests (tests/fmu_src/ball2, FMI 2.0; built into
   a temporary folder), 3 s at a 0.01 s master step with a held input: the block stepped in
   a bare Python loop with ``solver: cvode`` (at ``rtol`` 1e-6 and 1e-10) and ``rk4``, and
   ``fmpy.simulate_fmu(fmi_type="ModelExchange")`` (CVode) at the same output points and
   tolerance. Accuracy: the largest error of the bounce times against their closed form.
2. ``leg``: ``case1_muscle_fmu`` (F = 50 N, 0.4 s) with both leg plants as co-simulation
   (their own RK4) and as Model Exchange (``rk4``; ``cvode`` at rtol 1e-8 and 1e-10): the
   wall time of ``legcosim.run`` and the largest hip difference to the co-simulation run.

    .venv/bin/python bench/fmu_me.py [--repeat N]

Times are the minimum of ``--repeat`` runs (default 3).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def best(fn, repeat):
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def ball(repeat):
    import fmpy

    from legcosim.runner.fmu import FMUBlock
    from legcosim.runner.fmu.make.own import build_from_description
    from tests.test_fmu_me import analytic_events

    exact = np.array([t for t, _ in analytic_events()])
    with tempfile.TemporaryDirectory() as tmp:
        path = str(build_from_description(ROOT / "tests" / "fmu_src" / "ball2", tmp))
        rows = []
        for label, opts in (("cvode rtol 1e-6", {"rtol": 1e-6}),
                            ("cvode rtol 1e-10", {"rtol": 1e-10}),
                            ("rk4", {"solver": "rk4"})):
            def run():
                b = FMUBlock("ball", dt=0.01, path=path, **opts)
                b.setup()
                for k in range(300):
                    b.outputs(k * 0.01, 0.0)
                    b.update(k * 0.01, 0.0)
                ev = [t for t, kind in b.events if kind in ("state", "time")]
                b.close()
                return np.array(ev)
            s, ev = best(run, repeat)
            rows.append((f"legcosim {label}", s, np.max(np.abs(ev - exact))))
        for rtol in (1e-6, 1e-10):
            def run():
                r = fmpy.simulate_fmu(path, fmi_type="ModelExchange", stop_time=3.0,
                                      output_interval=0.01, relative_tolerance=rtol,
                                      record_events=True)
                t = r["time"]
                ev = t[1:][np.diff(t) == 0]
                return ev[np.abs(ev - 2.0) > 1e-9]  # (without the step event at 2.0)
            s, ev = best(run, repeat)
            rows.append((f"fmpy cvode rtol {rtol:g}", s, np.max(np.abs(ev - exact))))
    print("ball (ME-only, FMI 2.0, 3 s at 0.01 s):")
    print(f"  {'run':24} {'wall s':>8} {'bounce-time error s':>20}")
    for name, s, err in rows:
        print(f"  {name:24} {s:8.3f} {err:20.2e}")


def leg(repeat):
    import legcosim

    d = str(ROOT / "diagrams" / "case1_muscle_fmu.yaml")
    base = {"force.F": 50.0}
    s_cs, cs = best(lambda: legcosim.run(d, set=base, t_end=0.4), repeat)
    print("case1_muscle_fmu, F = 50 N, 0.4 s (both leg plants):")
    print(f"  {'plants':28} {'wall s':>8} {'hip vs CS m':>12}")
    print(f"  {'co-simulation (own RK4)':28} {s_cs:8.2f} {'':>12}")
    for label, opts in (("ME rk4", {"solver": "rk4"}),
                        ("ME cvode rtol 1e-8", {"rtol": 1e-8}),
                        ("ME cvode rtol 1e-10", {"rtol": 1e-10})):
        s = dict(base)
        for p in ("plant_st", "plant_sw"):
            s[f"{p}.fmi_type"] = "ModelExchange"
            s.update({f"{p}.{k}": v for k, v in opts.items()})
        sec, me = best(lambda: legcosim.run(d, set=s, t_end=0.4), repeat)
        err = max(np.max(np.abs(cs.traces[c].to_numpy() - me.traces[c].to_numpy()))
                  for c in ("hip.x", "hip.z"))
        print(f"  {label:28} {sec:8.2f} {err:12.2e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    ball(a.repeat)
    leg(a.repeat)


if __name__ == "__main__":
    main()
