"""Closing an ``fmu`` block of a pythonfmu FMU leaves the binary nothing to free at exit.

pythonfmu's binary (``legcosim export-fmu``) stays mapped after ``dlclose`` (it has
STB_GNU_UNIQUE symbols) and, at process exit, destroys its global ``shared_ptr<PyState>`` and
then assigns ``nullptr`` to it from a library destructor: a second release of freed heap memory
that sometimes aborted ``legcosim run X.ssp`` after "ok" (see runner/fmu/unload.py). Fact
checked: after ``close`` the global pointer of the (still mapped) binary is empty, so neither
exit-time clean-up touches the heap; and the FMU still computes its block (2 * 3 = 6) before.
The pointer is found through the binary's symbol table (``nm``) and its load address in
/proc/self/maps.
"""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import sys

import pytest

from legcosim.runner.export_fmu import export_fmu
from legcosim.runner.fmu import FMUBlock

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or not shutil.which("nm"),
                                reason="needs Linux (/proc/self/maps) and nm")


def _py_state_offset(so: str) -> int:
    out = subprocess.run(["nm", "-C", so], capture_output=True, text=True, check=True).stdout
    m = re.search(r"^([0-9a-f]+) [bBdD] \(anonymous namespace\)::pyState$", out, re.M)
    if m is None:
        pytest.skip("this pythonfmu binary has no global pyState (another pythonfmu version)")
    return int(m.group(1), 16)


def _load_base(so_name: str) -> int:
    with open("/proc/self/maps") as f:
        starts = [int(line.split("-")[0], 16) for line in f
                  if so_name in line and line.split()[2] == "00000000"]
    assert starts, f"{so_name} is not mapped"
    return min(starts)


def test_close_empties_the_pythonfmu_global_state_pointer(tmp_path):
    fmu = export_fmu("gain", tmp_path / "g.fmu", {"K": 2.0})
    blk = FMUBlock("g", path=str(fmu))
    blk.dt = 1e-3
    blk.setup()
    try:
        ident = blk.model_description.coSimulation.modelIdentifier
        so = f"{blk._unzipdir}/binaries/linux64/{ident}.so"
        offset = _py_state_offset(so)
        ptr = (ctypes.c_void_p * 2).from_address(_load_base(f"{ident}.so") + offset)
        assert ptr[0] and ptr[1]  # the shared state, alive while the instance is
        assert blk.outputs(0.0, 3.0)[0] == 6.0
    finally:
        blk.close()
    # still mapped (dlclose cannot unload it), and the pointer empty: nothing left to free
    assert _load_base(f"{ident}.so") + offset == ctypes.addressof(ptr)
    assert ptr[0] is None and ptr[1] is None
