"""Benchmark: the cost of one doStep of a block exported by ``legcosim export-fmu``.

The block (default ``dc_motor`` in position mode; ``--block allocation`` the mono_bi
allocation) is exported to a temporary folder, loaded with fmpy's ``FMU2Slave`` in this
process (pythonfmu runs the block's Python code here), initialised, its inputs set once, and
stepped ``--steps`` times (1e-4 s each); with ``--get`` every output is read after each
doStep, as a master reads them. The time per step is the minimum over ``--repeat`` rounds.

A peer, a second instance of the same FMU, is timed in the same process, alternating round
by round with the normal one (both give the same outputs, checked at the end):

``--peer uncached`` (default) its block looks its kernel up as legcosim did before
    ``KernelBlock`` kept it from one ``setup`` to the next (the kernel text written again and
    compared on every ``outputs``/``update`` call);
``--peer copy`` its outputs are read on a deep copy of the block (what every getter did
    before a kernel block's outputs were read on the block itself; still the way for a block
    without a kernel);
``--peer none``.

    .venv/bin/python bench/export_step.py [--block dc_motor|allocation] [--get]
                                          [--peer uncached|copy|none] [--steps N] [--repeat N]
                                          [--json]
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir)
sys.path.insert(0, ROOT)
from _report import report  # noqa: E402 - bench/, beside this file

DT = 1e-4
BLOCKS = {"dc_motor": ({}, {"ref": 0.3, "load": -0.02}),
          "allocation": ({"config": "mono_bi", "T_max": [10.0, 10.0, 10.0]}, None)}


def _uncached(cls):
    """A subclass of the block class with the uncached kernel lookup (the peer)."""
    from legcosim.blocks.kernel import python_methods

    def kernel(self):
        return self._kernel()

    def kernel_methods(self):
        k = self.kernel()
        if k is None:
            return None
        d = self.__dict__
        iw, ow = self.port_widths()
        key = (k.outputs, k.update, tuple(iw), tuple(ow))
        if d.get("_kernel_key") != key:
            o, u = python_methods(k, iw, ow)
            d["_kernel_fns"], d["_kernel_key"] = (o.__get__(self), u.__get__(self)), key
        return d["_kernel_fns"]

    return type(cls.__name__, (cls,), {"kernel": kernel, "kernel_methods": kernel_methods,
                                       "__module__": __name__})


def _open(path, name):
    """An initialised FMU2Slave of the exported FMU and its input / output references."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(path)
    folder = extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.folder = folder
    ins = [v for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return fmu, ins, outs


def _slave_of(fmu_name: str):
    """The BlockSlave instance pythonfmu made for the FMU instance ``fmu_name``."""
    import gc

    from legcosim.runner.fmu.export.slave import BlockSlave

    for o in gc.get_objects():
        if isinstance(o, BlockSlave) and o.instance_name == fmu_name:
            return o
    raise RuntimeError(f"no BlockSlave named {fmu_name!r}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--block", choices=sorted(BLOCKS), default="dc_motor")
    ap.add_argument("--peer", choices=("uncached", "copy", "none"), default="uncached")
    ap.add_argument("--get", action="store_true", help="read every output after each doStep")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    from legcosim.runner.fmu.export.writer import export_fmu

    values, inputs = BLOCKS[a.block]
    with tempfile.TemporaryDirectory() as d:
        path = str(export_fmu(a.block, os.path.join(d, "x.fmu"), values))
        runs = {"this": _open(path, "this")}
        if a.peer != "none":
            runs["peer"] = _open(path, "peer")
            slave = _slave_of("peer")
            if a.peer == "uncached":
                slave._blk.__class__ = _uncached(type(slave._blk))
            else:
                slave._assigned = lambda blk: None  # every read on a copy of the block
        for fmu, ins, _outs in runs.values():
            vals = [float(inputs.get(v.name, 0.1)) if inputs else 0.1 for v in ins]
            fmu.setReal([v.valueReference for v in ins], vals)
        best = {k: float("inf") for k in runs}
        t = {k: 0.0 for k in runs}
        for _r in range(a.repeat):
            for k, (fmu, _ins, outs) in runs.items():
                get = fmu.getReal if a.get else None
                t0 = time.perf_counter()
                for _ in range(a.steps):
                    fmu.doStep(currentCommunicationPoint=t[k], communicationStepSize=DT)
                    t[k] += DT
                    if get is not None:
                        get(outs)
                best[k] = min(best[k], (time.perf_counter() - t0) / a.steps)
        ys = {k: fmu.getReal(outs) for k, (fmu, _i, outs) in runs.items()}
        same = len({tuple(y) for y in ys.values()}) == 1
        for fmu, _i, _o in runs.values():
            fmu.terminate()
            fmu.freeInstance()
            shutil.rmtree(fmu.folder, ignore_errors=True)
    out = {"block": a.block, "steps": a.steps, "repeat": a.repeat, "get": a.get,
           "what": "doStep + read outputs" if a.get else "doStep", "peer": a.peer,
           "step_us": best["this"] * 1e6,
           "peer_step_us": best["peer"] * 1e6 if "peer" in best else None,
           "same_outputs": same}
    out["ratio"] = (out["peer_step_us"] / out["step_us"]
                    if out["peer_step_us"] is not None else None)
    return report(out, a.json, (
        (None, "{block}: {what} {step_us:.2f} us (best of {repeat} x {steps} steps)"),
        ("ratio", "  peer {peer}: {peer_step_us:.2f} us, {ratio:.2f}x (same outputs: "
                  "{same_outputs})"),
    ))


if __name__ == "__main__":
    sys.exit(main())
