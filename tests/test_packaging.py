"""The wheel is whole: one ``legcosim`` namespace with every module, diagram and FMU C source,
and it works when installed without the checkout (non-editable).

The wheel is built offline from a copy of the source tree (``pip wheel --no-build-isolation``,
so the build writes nothing into the checkout), then installed with ``pip --target`` into a
temporary folder and run from an empty folder with that folder first on ``sys.path``.
"""
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pyarrow.parquet as pq
import pytest

ROOT = Path(__file__).resolve().parent.parent
# folder of the checkout -> its place in the installed namespace
MAPPING = {"legcosim": "legcosim", "blocks": "legcosim/blocks", "runner": "legcosim/runner",
           "repro": "legcosim/repro", "diagrams": "legcosim/diagrams", "fmus": "legcosim/fmus"}
_SKIP = {".git", ".venv", "build", "out", "runs", "report", "__pycache__", ".pytest_cache",
         ".hypothesis", "legcosim.egg-info"}


def _source_files(folder: str, suffixes: tuple[str, ...]) -> list[str]:
    """Files of the checkout under ``folder`` with these suffixes, as wheel paths."""
    base = ROOT / folder
    found = []
    for p in sorted(base.rglob("*")):
        rel = p.relative_to(base)
        if any(part in _SKIP for part in rel.parts) or (folder == "fmus" and rel.parts[0] == "build"):
            continue
        if p.is_file() and p.suffix in suffixes:
            found.append(f"{MAPPING[folder]}/{rel.as_posix()}")
    return found


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("src")
    ignore = shutil.ignore_patterns(*_SKIP, "*.egg-info", "*.fmu")
    for p in ROOT.iterdir():
        if p.name in _SKIP or p.name.endswith(".egg-info"):
            continue
        if p.is_dir():
            shutil.copytree(p, src / p.name, ignore=ignore)
        else:
            shutil.copy2(p, src / p.name)
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                        "--no-index", "-q", "-w", str(out), str(src)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    (whl,) = out.glob("legcosim-*.whl")
    return whl


def test_wheel_installs_one_namespace_only(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"legcosim", next(t for t in tops if t.endswith(".dist-info"))}, tops
    assert not any(n.endswith(".fmu") for n in names)  # built artefacts do not ship
    ep = zipfile.ZipFile(wheel).read(
        next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    assert "legcosim = legcosim.runner.cli:main" in ep


def test_wheel_holds_every_module_diagram_and_fmu_source(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = (_source_files("legcosim", (".py",)) + _source_files("blocks", (".py",))
                + _source_files("runner", (".py",))
                + _source_files("repro", (".py", ".yaml"))
                + _source_files("diagrams", (".yaml", ".py"))
                + _source_files("fmus", (".c", ".h", ".json", ".yaml", ".txt", ".py")))
    # the sanity of the expectation itself: the shipped diagrams, parts, parameter files and
    # the C sources of both plants are among them
    for must in ("legcosim/__init__.py", "legcosim/diagrams/case1_muscle.yaml", "legcosim/diagrams/params/thesis.yaml",
                 "legcosim/fmus/common/instance.c", "legcosim/fmus/dc_motor/model.c",
                 "legcosim/fmus/leg_plant/fmu.yaml", "legcosim/blocks/generic/__init__.py",
                 "legcosim/repro/capacity_readings.yaml"):
        assert must in expected, must
    assert any(n.startswith("legcosim/diagrams/parts/") for n in expected)
    missing = sorted(set(expected) - names)
    assert not missing, f"not in the wheel (list the package in pyproject.toml): {missing}"


def test_installed_wheel_runs_and_builds_fmus_into_the_user_cache(wheel, tmp_path):
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                        "--target", str(site), str(wheel)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp_path / "empty"
    work.mkdir()
    cache = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(site), XDG_CACHE_HOME=str(cache))
    py = [sys.executable, "-c", "import sys, legcosim.runner.cli.commands as c; "
          f"assert c.__file__.startswith({str(site)!r}), c.__file__; sys.exit(c.main(sys.argv[1:]))"]
    diagram = site / "legcosim" / "diagrams" / "case1_muscle.yaml"
    before = sorted(p for p in site.rglob("*") if "__pycache__" not in p.parts)

    for how, out in ((str(diagram), "r_path"), ("case1_muscle", "r")):  # by path and by name
        r = subprocess.run(py + ["run", how, "--t-end", "0.02", "--out", out], cwd=work,
                           env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert "hip.x" in pq.read_schema(work / out / "traces.parquet").names
    assert (work / "r" / "traces.parquet").read_bytes() == \
        (work / "r_path" / "traces.parquet").read_bytes()

    # the shipped FMU diagram needs the FMUs: they are not built yet, and the message says where
    # build-fmus will put them
    r = subprocess.run(py + ["run", "case1_muscle_fmu", "--t-end", "0.02", "--out", "rf"],
                       cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 2 and "legcosim build-fmus" in r.stderr
    assert str(cache / "legcosim" / "fmus") in r.stderr, r.stderr

    r = subprocess.run(py + ["build-fmus"], cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    built = sorted(p.name for p in (cache / "legcosim" / "fmus").glob("*.fmu"))
    assert built == [f"{n}_fmi{v}.fmu" for n in ("dc_motor", "dc_motor_voltage",
                                                  "dc_motor_wire", "leg_plant") for v in (2, 3)]
    assert sorted(r.stdout.split()) == [str(cache / "legcosim" / "fmus" / n) for n in built]
    assert not (work / "fmus-build").exists()

    # now the shipped FMU diagram finds them, from any folder
    r = subprocess.run(py + ["run", "case1_muscle_fmu", "--t-end", "0.02", "--out", "rf"],
                       cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "hip.x" in pq.read_schema(work / "rf" / "traces.parquet").names
    after = sorted(p for p in site.rglob("*") if "__pycache__" not in p.parts)
    assert after == before  # nothing written into the installed package
