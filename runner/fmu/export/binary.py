"""The binary of an FMU that ``legcosim export-fmu`` writes, and where its Python is.

pythonfmu's generic binary calls the Python C API but does not link libpython: it runs only in
a process that has a Python already (fmpy, legcosim). An importer without one (fmusim, any C
master) stops on its undefined ``Py*`` symbols. So the FMU's binary ``<model>.so`` is a small
library (:data:`SHIM`) that *needs* libpython (the shared library of the Python that exports,
found by path) and pythonfmu's binary beside it (as ``libpythonfmu2-lcs.so``, its soname
rewritten to that: see :data:`PYTHONFMU_LIB`; found through ``$ORIGIN``): the dynamic loader loads both with it, pythonfmu's calls resolve against that
libpython, and the FMI functions are pythonfmu's (``dlsym`` on the FMU's handle searches its
dependencies). Its one function, run when it is loaded, makes libpython's symbols global (the
Python extension modules an interpreter loads, ``math`` and the others, look for them there)
and, when no interpreter runs in the process yet and ``PYTHONHOME`` is unset, sets
``PYTHONHOME`` to the exporting Python's prefix, so that the interpreter pythonfmu starts
finds its own standard library. In a Python process the libpython already loaded is that one
(the same soname), so fmpy and the ``fmu`` block load it as before. The generated script adds
the exporting environment's site folders to ``sys.path`` when it cannot import legcosim, so
that the FMU runs wherever that environment is. Without a C compiler (``$CC``, default
``gcc``) or a shared libpython, the FMU carries pythonfmu's binary alone (it then runs in
Python processes only) and :func:`native` says so. Linux only.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

__all__ = ["libpython", "native", "site_dirs"]

PYTHONFMU_SONAME = b"libpythonfmu-export.so"
# pythonfmu's binary in the FMU, under a soname of its own: pythonfmu3's binary has the same
# soname as pythonfmu's, and the dynamic loader satisfies a dependency by a soname already
# loaded, so an FMI 3.0 pythonfmu3 FMU loaded first would stand in for it
PYTHONFMU_LIB = "libpythonfmu2-lcs.so"
PYTHONFMU3_LIB = "libpythonfmu3-lcs.so"  # pythonfmu3's, likewise

SHIM = r"""/* The binary of an FMU exported by legcosim (runner/fmu/export/binary.py): no FMI code of its
 * own; it needs libpython and pythonfmu's binary, whose FMI functions the importer finds. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>

extern int Py_IsInitialized(void);

__attribute__((constructor)) static void legcosim_python(void) {
    /* Python's extension modules find the C API in the global scope */
    dlopen(LCS_LIBPYTHON, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
    if (!Py_IsInitialized()) setenv("PYTHONHOME", LCS_PYTHONHOME, 0);
}
"""


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def libpython() -> Path | None:
    """The shared libpython of this Python, or None (a static build)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    for d in (sysconfig.get_config_var("LIBDIR"), sys.base_prefix + "/lib"):
        if d and name and (Path(d) / name).is_file():
            return Path(d) / name
    return None


def site_dirs() -> list[str]:
    """The site folders of the exporting environment (where legcosim and pythonfmu are)."""
    import site

    dirs = list(site.getsitepackages())
    user = site.getusersitepackages()
    if isinstance(user, str) and os.path.isdir(user):
        dirs.append(user)
    return [d for d in dirs if os.path.isdir(d)]


def native(plat: str, lib: Path, ident: str, fmi: int = 2
           ) -> tuple[list[tuple[str, bytes]], str]:
    """``(entries, how)``: the zip entries of the FMU's binaries for pythonfmu's (``fmi`` 3:
    pythonfmu3's) binary ``lib`` and the model identifier ``ident``; ``how`` is
    ``"libpython"`` (it loads its own Python) or why not."""
    name = PYTHONFMU3_LIB if fmi == 3 else PYTHONFMU_LIB
    alone = [(f"binaries/{plat}/{ident}{lib.suffix}", lib.read_bytes())]
    py = libpython()
    cc = os.environ.get("CC", "gcc")
    if "linux" not in plat or lib.suffix != ".so":
        return alone, f"pythonfmu's binary alone ({plat}: linking libpython is done on Linux)"
    if py is None:
        return alone, "pythonfmu's binary alone (this Python has no shared libpython)"
    if shutil.which(cc) is None:
        return alone, f"pythonfmu's binary alone (no C compiler {cc!r} to link libpython)"
    data = lib.read_bytes()
    if data.count(PYTHONFMU_SONAME + b"\0") != 1:
        return alone, "pythonfmu's binary alone (its soname is not the expected one)"
    # the soname string in .dynstr, rewritten in place (no longer, NUL-padded)
    new = name.encode()
    data = data.replace(PYTHONFMU_SONAME + b"\0",
                        new + b"\0" * (len(PYTHONFMU_SONAME) + 1 - len(new)))
    with tempfile.TemporaryDirectory(prefix="legcosim_export_") as tmp:
        t = Path(tmp)
        (t / name).write_bytes(data)
        (t / "shim.c").write_text(SHIM)
        out = t / f"{ident}.so"
        home = sys.base_exec_prefix if sys.base_exec_prefix == sys.base_prefix else \
            f"{sys.base_prefix}:{sys.base_exec_prefix}"
        cmd = [cc, "-shared", "-fPIC", "-O2", "-o", str(out), str(t / "shim.c"),
               f"-DLCS_LIBPYTHON={_c_string(py.name)}", f"-DLCS_PYTHONHOME={_c_string(home)}",
               "-Wl,--no-as-needed", str(py), str(t / name), "-ldl",
               "-Wl,-rpath,$ORIGIN", f"-Wl,-rpath,{py.parent}"]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as e:
            return alone, f"pythonfmu's binary alone (cannot run {cc!r}: {e})"
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or ["?"])[0]
            return alone, f"pythonfmu's binary alone (linking failed: {first})"
        return [(f"binaries/{plat}/{ident}.so", out.read_bytes()),
                (f"binaries/{plat}/{name}", data)], "libpython"
