"""Memory caps that hold per process: trace arrays alive together (runs and the results a
script keeps), FMU extraction folders unpacked together; the removal of the extraction
folders that dead processes left."""
from __future__ import annotations

import gc
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

import legcosim.runner.fmu.archive as fmu_archive
from legcosim.runner.engine import master as engine, tracebudget
from legcosim.runner.engine.master import WiringError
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


def test_folders_of_dead_processes_are_removed_once_per_process(faulty_fmus, work):
    """The first extraction of a process removes the extraction folders whose process is
    gone and keeps those of live processes (its parent's, its own); later extractions of
    the process do not look again, the next process does."""
    shutil.copy(faulty_fmus[("faulty_native", 2)], work / "f.fmu")
    tmp = os.environ["TMPDIR"]
    child = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    dead = int(child.stdout)  # a process that has ended

    def folder(pid, tag):
        os.mkdir(os.path.join(tmp, f"legcosim_fmu_{pid}_{tag}"))
        return f"legcosim_fmu_{pid}_{tag}"

    live = {folder(os.getppid(), "parent"), folder(os.getpid(), "own")}
    folder(dead, "a")
    fmu_archive.remove(fmu_archive.extract(work / "f.fmu"))
    assert set(os.listdir(tmp)) == live
    later = folder(dead, "b")  # left after this process looked
    fmu_archive.remove(fmu_archive.extract(work / "f.fmu"))
    assert set(os.listdir(tmp)) == live | {later}
    code = ("from pathlib import Path; from legcosim.runner.fmu import archive; "
            "archive.remove(archive.extract(Path('f.fmu')))")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=work)
    assert set(os.listdir(tmp)) == live  # the next process removed it
    for name in live:
        os.rmdir(os.path.join(tmp, name))
