"""Blocks of one FMU file share its extraction folder and fmpy's function table
(runner/fmu/shared.py): the instances stay independent, the library stays loaded while any
of them lives, and the last close removes the folder and unloads the library."""
from __future__ import annotations

import math
import os
import sys

import pytest

from legcosim.runner.fmu import FMUBlock
from legcosim.runner.fmu import shared


def _mapped(folder: str) -> bool:
    with open("/proc/self/maps") as f:
        return any(folder in line for line in f)


@pytest.mark.parametrize("version", (2, 3))
def test_first_instance_closed_the_others_go_on_and_the_last_unloads(test_fmus, version):
    dt, tau = 1e-3, 0.02
    path = str(test_fmus[("lag", version)])
    blocks = [FMUBlock(f"l{i}", dt=dt, path=path, tau=tau) for i in range(3)]
    for b in blocks:
        b.setup()
    folder = blocks[0]._unzipdir
    assert {b._unzipdir for b in blocks} == {folder}
    assert shared.shared_folders()[folder] == 3
    # one function table, three library references (each slave's own dlopen)
    assert blocks[1]._slave._functions is blocks[0]._slave._functions
    assert blocks[1]._slave.dll is not blocks[0]._slave.dll
    for k in range(50):
        for i, b in enumerate(blocks):
            b.update(k * dt, float(i))
    blocks[0].close()  # the instance whose fmpy object the others copied
    assert os.path.isdir(folder)
    for k in range(50, 100):
        for i, b in enumerate(blocks[1:], 1):
            b.update(k * dt, float(i))
    t = 100 * dt
    for i, b in enumerate(blocks[1:], 1):  # y' = (u - y)/tau from 0: the exact ZOH samples
        assert b.outputs(t)[0] == pytest.approx(i * (1 - math.exp(-t / tau)), abs=1e-13)
    blocks[1].close()
    blocks[2].close()
    assert not os.path.exists(folder) and folder not in shared.shared_folders()
    if sys.platform.startswith("linux"):
        assert not _mapped(folder)  # every dlopen was matched by a dlclose
    again = FMUBlock("again", dt=dt, path=path, tau=tau)  # a fresh load after the unload
    again.setup()
    assert again._unzipdir != folder
    again.update(0.0, 1.0)
    assert again.outputs(dt)[0] == pytest.approx(1 - math.exp(-dt / tau), abs=1e-13)
    again.close()


def test_a_rebuilt_file_is_not_shared_with_the_old_one(test_fmus, tmp_path):
    src = test_fmus[("lag", 2)]
    p = tmp_path / "lag.fmu"
    p.write_bytes(src.read_bytes())
    a = FMUBlock("a", dt=1e-3, path=str(p))
    a.setup()
    st = os.stat(p)  # rebuilt: the same content, a later modification time
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    b = FMUBlock("b", dt=1e-3, path=str(p))
    b.setup()
    try:
        assert a._unzipdir != b._unzipdir
    finally:
        a.close()
        b.close()
