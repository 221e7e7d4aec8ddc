"""Benchmark: the whole process of ``legcosim run`` on one co-simulation FMU against
``fmpy simulate`` of the same FMU (issue #23's speed point).

Both are started as new processes, the FMU alone, its inputs at their start values (a
diagram of one ``fmu`` block, every output logged), the same end time and communication
step, and both write their results (legcosim ``traces.parquet`` + ``run.json``, fmpy a CSV
file). The FMU is ``--fmu PATH``, or by default the project's ``dc_motor`` FMU (FMI 3.0),
built into a temporary folder. Each command runs ``--repeat`` times (after one untimed
warm-up, which fills legcosim's kernel cache); the minimum and the median are reported with
the machine's load average (a shared machine: its load changes the figures).

    .venv/bin/python bench/fmu_process.py
    .venv/bin/python bench/fmu_process.py --fmu VanDerPol.fmu --t-end 20 --step 0.01 --json
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import report  # noqa: E402

BIN = Path(sys.executable).parent


def timed(cmd: list[str], repeat: int, cwd: str) -> list[float]:
    subprocess.run(cmd, check=True, capture_output=True, cwd=cwd)  # warm-up
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=cwd)
        out.append(time.perf_counter() - t0)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", help="a co-simulation FMU (default: dc_motor, FMI 3.0, built)")
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--engine", default="auto", choices=("auto", "python", "compiled"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from fmpy import read_model_description

    with tempfile.TemporaryDirectory(prefix="bench_fmu_process_") as tmp:
        if a.fmu is None:
            from legcosim.runner.fmu.make import build as fmubuild
            fmu = str(fmubuild.build_fmu(fmubuild.FMUS_DIR / "dc_motor", tmp, 3))
        else:
            fmu = str(Path(a.fmu).resolve())
        md = read_model_description(fmu)
        outs = [v.name for v in md.modelVariables if v.causality == "output"]
        diagram = Path(tmp) / "one_fmu.yaml"
        diagram.write_text(f"simulation: {{t_end: {a.t_end!r}, step: {a.step!r}}}\n"
                           f"blocks:\n  f: {{type: fmu, path: {fmu}}}\n"
                           )
        lcs = [str(BIN / "legcosim"), "run", str(diagram), "--out", "run", "--force", "-q",
               "--engine", a.engine]
        fp = [str(BIN / "fmpy"), "simulate", fmu, "--stop-time", repr(a.t_end),
              "--step-size", repr(a.step), "--output-interval", repr(a.step),
              "--output-file", "fmpy.csv"]
        load0 = os.getloadavg()
        t_l = timed(lcs, a.repeat, tmp)
        t_f = timed(fp, a.repeat, tmp)
        load1 = os.getloadavg()
    out = dict(fmu=Path(fmu).name, model=md.modelName, fmi=md.fmiVersion, outputs=len(outs),
               t_end=a.t_end, step=a.step, steps=round(a.t_end / a.step), repeat=a.repeat,
               engine=a.engine,
               legcosim_min=min(t_l), legcosim_median=statistics.median(t_l),
               fmpy_min=min(t_f), fmpy_median=statistics.median(t_f),
               ratio_min=min(t_l) / min(t_f),
               load_before=list(load0), load_after=list(load1))
    return report(out, a.json, (
        (None, "{model} (FMI {fmi}, {fmu}): {steps} steps of {step:g} s to {t_end:g} s, "
               "{outputs} outputs; best / median of {repeat}"),
        (None, "  legcosim run (--engine {engine}): {legcosim_min:.3f} s / "
               "{legcosim_median:.3f} s"),
        (None, "  fmpy simulate:                  {fmpy_min:.3f} s / {fmpy_median:.3f} s"),
        (None, "  legcosim / fmpy (best):         {ratio_min:.2f}"),
        (None, "  load average (1, 5, 15 min) before {load_before}, after {load_after}"),
    ))


if __name__ == "__main__":
    sys.exit(main())
