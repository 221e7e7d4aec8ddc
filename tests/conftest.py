"""Session fixtures: FMUs built once per test session into a temporary directory.

``test_fmus`` builds the small test FMUs of ``tests/fmu_src`` (lag, oscillator, lagvec) for
FMI 2.0 and 3.0; ``faulty_fmus`` builds the deliberately faulty ones there (``faulty_*``:
tests/test_fmu_faults.py); ``project_fmus`` builds the FMUs of ``fmus/`` (the plant models: ``dc_motor``,
``dc_motor_wire``, ``dc_motor_voltage``, ``leg_plant``).
These return a dict ``{(name, fmi_version): Path}``; ``types_fmus`` builds the hand-written
FMUs ``tests/fmu_src/types2`` and ``types3`` (every variable type) as ``{name: str path}``;
``me_fmus`` the Model Exchange-only bouncing balls ``ball2`` / ``ball3``.
A machine without a C compiler skips the tests that need them.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from legcosim.runner.fmu.make import build as fmubuild
from legcosim.runner.fmu.make.own import build_from_description

FMU_SRC = Path(__file__).resolve().parent / "fmu_src"


def _build(root: Path, out: Path, faulty: bool | None = None) -> dict:
    """Build the FMU sources under ``root``; ``faulty`` True/False: only / all but the
    ``faulty_*`` folders (None: every folder)."""
    if shutil.which(os.environ.get("CC", "gcc")) is None:
        pytest.fail("no C compiler to build the test FMUs (set CC or install gcc)")
    built = {}
    for src in fmubuild.fmu_sources(root):
        if faulty is not None and src.name.startswith("faulty_") != faulty:
            continue
        for name in fmubuild.fmu_names(src):  # the variants of an fmu.yaml, or the folder
            for v in (2, 3):
                built[(name, v)] = fmubuild.build_fmu(src, out, v, name)
    return built


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict:
    return _build(FMU_SRC, tmp_path_factory.mktemp("test_fmus"), faulty=False)


@pytest.fixture(scope="session")
def faulty_fmus(tmp_path_factory) -> dict:
    return _build(FMU_SRC, tmp_path_factory.mktemp("faulty_fmus"), faulty=True)


@pytest.fixture(scope="session")
def project_fmus(tmp_path_factory) -> dict:
    return _build(fmubuild.FMUS_DIR, tmp_path_factory.mktemp("project_fmus"))


@pytest.fixture(scope="session")
def types_fmus(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("types_fmus")
    return {n: str(build_from_description(FMU_SRC / n, out)) for n in ("types2", "types3")}


@pytest.fixture(scope="session")
def me_fmus(tmp_path_factory) -> dict:
    """The hand-written Model Exchange-only FMUs ``tests/fmu_src/ball2`` (FMI 2.0) and
    ``ball3`` (FMI 3.0), as ``{2: path, 3: path}``."""
    out = tmp_path_factory.mktemp("me_fmus")
    return {v: build_from_description(FMU_SRC / f"ball{v}", out) for v in (2, 3)}


@pytest.fixture
def work(tmp_path, monkeypatch):
    """The cwd, and a private temp folder (this process's and its workers') that the tests
    check ends up empty: no extraction folder or worker file may be left behind."""
    import tempfile

    d = tmp_path / "work"
    d.mkdir()
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.chdir(d)
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    return d
