"""Closing an ``fmu`` block of a pythonfmu FMU leaves the binary nothing to free at exit.

pythonfmu's binary (``legcosim export-fmu``) stays mapped after ``dlclose`` (it has
STB_GNU_UNIQUE symbols) and, at process exit, destroys its global ``shared_ptr<PyState>`` and
then assigns ``nullptr`` to it from a library destructor: a second release of freed heap memory
that sometimes aborted ``legcosim run X.ssp`` after "ok" (see runner/fmu/unload.py). Fact
checked, in a fresh process (where the binary is the first of its name, so it stays mapped):
after ``close`` the global pointer of the still mapped binary is empty, so neither exit-time
clean-up touches the heap; and the FMU computed its block (2 * 3 = 6) before. The pointer is
found through the binary's symbol table (``nm``) and its load address in /proc/self/maps.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from legcosim.runner.fmu.export.writer import export_fmu

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or not shutil.which("nm"),
                                reason="needs Linux (/proc/self/maps) and nm")

_SCRIPT = r'''
import ctypes, json, re, subprocess, sys
from legcosim.runner.fmu import FMUBlock

def load_base(name):
    with open("/proc/self/maps") as f:
        starts = [int(l.split("-")[0], 16) for l in f if name in l and l.split()[2] == "00000000"]
    return min(starts) if starts else None

blk = FMUBlock("g", path=sys.argv[1])
blk.dt = 1e-3
blk.setup()
ident = blk.model_description.coSimulation.modelIdentifier
so = f"{blk._unzipdir}/binaries/linux64/{ident}.so"
out = subprocess.run(["nm", "-C", so], capture_output=True, text=True, check=True).stdout
m = re.search(r"^([0-9a-f]+) [bBdD] \(anonymous namespace\)::pyState$", out, re.M)
if m is None:
    print(json.dumps(None)); sys.exit(0)
ptr = (ctypes.c_void_p * 2).from_address(load_base(ident + ".so") + int(m.group(1), 16))
before = [bool(ptr[0]), bool(ptr[1])]
y = blk.outputs(0.0, 3.0)[0]
blk.close()
mapped = load_base(ident + ".so") is not None
print(json.dumps({"before": before, "y": y, "mapped": mapped,
                  "after": [ptr[0], ptr[1]] if mapped else None}))
'''


def test_close_empties_the_pythonfmu_global_state_pointer(tmp_path):
    fmu = export_fmu("gain", tmp_path / "g.fmu", {"K": 2.0})
    r = subprocess.run([sys.executable, "-c", _SCRIPT, str(fmu)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    if res is None:
        pytest.skip("this pythonfmu binary has no global pyState (another pythonfmu version)")
    assert res["before"] == [True, True]  # the shared state, alive while the instance is
    assert res["y"] == 6.0
    assert res["mapped"]  # dlclose could not unload it: its clean-ups run at exit
    assert res["after"] == [None, None]  # and find nothing left to free
