"""The runner: everything between a diagram file and its traces, laid out by concern.

``core`` (shared pieces) <- ``engine`` (the master and its loop) <- ``loader`` (diagram files)
and ``store`` (run folders) <- ``fmu`` (the ``fmu`` block, FMU builds and exports) <-
``study`` (thresholds, sweeps) and ``view`` (plot, compare, show, draw) <- ``api`` (the
library) <- ``cli`` (the command). Each sub-package's docstring says what it owns and what it
may import; ARCHITECTURE.md draws it, tests/test_architecture.py checks it.
"""
import importlib
import importlib.abc
import importlib.util
import sys

# Module paths of earlier versions that files outside this package name: an FMU exported by
# ``legcosim export-fmu`` imports its slave class by module path at run time, so an FMU
# exported before the runner was laid out by concern keeps running.
_MOVED = {
    "legcosim.runner.fmu_slave": "legcosim.runner.fmu.export.slave",
    "legcosim.runner.fmu_slave3": "legcosim.runner.fmu.export.slave3",
}


class _Moved(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports a moved module under its earlier path as the module itself."""

    def find_spec(self, name, path=None, target=None):
        if name in _MOVED:
            return importlib.util.spec_from_loader(name, self)
        return None

    def create_module(self, spec):
        return importlib.import_module(_MOVED[spec.name])

    def exec_module(self, module):
        pass


if not any(isinstance(f, _Moved) for f in sys.meta_path):
    sys.meta_path.append(_Moved())
