"""Build a hand-written FMU: a folder with its own ``modelDescription.xml`` and C sources that
implement the FMI functions themselves (no shared glue, no ``variables.json``), as the test
FMUs ``tests/fmu_src/types2`` and ``types3`` are."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .build import FMUBuildError, _platform_dir, _version, _write_fmu, compile_library

__all__ = ["build_from_description"]


def build_from_description(src_dir: str | os.PathLike, out_dir: str | os.PathLike) -> Path:
    """Build ``<out_dir>/<folder>.fmu`` from a folder holding a hand-written
    ``modelDescription.xml`` and the C sources of a self-contained FMU (one that implements
    the FMI functions itself; none of the shared glue): the sources are compiled into the
    platform binary and zipped with the description under ``sources/``. Return the path."""
    import fmpy
    from xml.etree import ElementTree

    src = Path(src_dir).resolve()
    md_path = src / "modelDescription.xml"
    if not md_path.is_file():
        raise FMUBuildError(f"{md_path} not found")
    root = ElementTree.parse(md_path).getroot()
    version = _version(root.get("fmiVersion", "")[:1])
    # the co-simulation interface's identifier, else the model exchange one (an ME-only FMU)
    idents = [el.get("modelIdentifier") for el in (root.find("CoSimulation"),
                                                    root.find("ModelExchange"))
              if el is not None and el.get("modelIdentifier")]
    if not idents:
        raise FMUBuildError(f"{md_path}: no CoSimulation or ModelExchange modelIdentifier")
    ident = idents[0]
    sources = sorted(f for f in src.iterdir() if f.suffix in (".c", ".h"))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fmu_path = out / f"{src.name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"fmubuild_{ident}_") as tmp:
        lib = Path(tmp) / (ident + fmpy.sharedLibraryExtension)
        compile_library([f for f in sources if f.suffix == ".c"], [src], lib)
        entries = [("modelDescription.xml", md_path.read_bytes()),
                   (f"binaries/{_platform_dir(version)}/{lib.name}", lib.read_bytes())]
        entries += [(f"sources/{f.name}", f.read_bytes()) for f in sources]
        _write_fmu(entries, Path(tmp) / fmu_path.name, fmu_path)
    return fmu_path
