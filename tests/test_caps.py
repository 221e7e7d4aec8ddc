"""Memory caps that hold per process: trace arrays alive together (runs and the results a
script keeps), FMU extraction folders unpacked together."""
from __future__ import annotations

import gc
import os
import shutil
import zipfile

import pytest

import legcosim.runner.fmu.archive as fmu_archive
from legcosim.runner import engine, tracebudget
from legcosim.runner.engine import WiringError
from legcosim.runner.fmu import FMUBlock, FMUError

from ._loops import lag_system


def test_trace_cap_counts_every_array_alive_in_the_process(monkeypatch):
    gc.collect()
    base = tracebudget.held()
    one = 1001 * 3 * 8  # 1 s at 1 ms: 1001 rows of time, u.y, lag.y
    monkeypatch.setattr(engine, "MAX_TRACE_BYTES", base + int(1.5 * one))
    a = lag_system().run(t_end=1.0)
    assert a.ok and tracebudget.held() == base + one  # the result keeps its array
    with pytest.raises(WiringError, match=r"this process already holds .* GB of traces"):
        lag_system().run(t_end=1.0)
    assert tracebudget.held() == base + one  # the refused run took nothing
    del a
    gc.collect()
    assert tracebudget.held() == base  # freed with the result
    b = lag_system().run(t_end=1.0)
    assert b.ok and len(b.traces) == 1001
    with pytest.raises(WiringError, match=r"the traces would take .* \(2001 rows x 3 columns\)"):
        lag_system().run(t_end=2.0)  # alone more than the cap


def test_unpacked_fmu_cap_counts_every_extraction_folder_of_the_process(
        faulty_fmus, work, monkeypatch):
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    shutil.copy(work / "f.fmu", work / "g.fmu")  # the same FMU, another file
    with zipfile.ZipFile(work / "f.fmu") as zf:
        size = sum(i.file_size for i in zf.infolist())
    monkeypatch.setattr(fmu_archive, "MAX_UNPACKED_BYTES", int(1.5 * size))
    a = FMUBlock("a", path=str(work / "f.fmu"))
    a2 = FMUBlock("a2", path=str(work / "f.fmu"))
    b = FMUBlock("b", path=str(work / "g.fmu"))
    a.setup()  # one fits
    try:
        a2.setup()  # a second block of the same file shares its folder: nothing more unpacked
        assert a2._unzipdir == a._unzipdir and len(fmu_archive.live_folders()) == 1
        a2.close()
        assert os.path.isdir(a._unzipdir)  # still a's
        assert len(fmu_archive.live_folders()) == 1
        with pytest.raises(FMUError, match=r"would bring this process's unpacked FMUs to "
                                           r".* GiB \(at most .* GiB; 1 unpacked now\)"):
            b.setup()  # two do not, together
        assert len(fmu_archive.live_folders()) == 1
    finally:
        a.close()
    assert fmu_archive.live_folders() == []
    b.setup()  # once the first is removed, the second fits
    folder = fmu_archive.live_folders()[0]
    assert os.path.isdir(folder)
    b.close()
    assert not os.path.exists(folder) and fmu_archive.live_folders() == []
    assert os.listdir(os.environ["TMPDIR"]) == []
