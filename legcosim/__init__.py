"""legcosim: block-diagram co-simulation (Python blocks and FMI 2.0/3.0 FMUs).

The Python API does what the command line does::

    >>> import legcosim
    >>> r = legcosim.run("case1_muscle", set={"force.F": 50}, t_end=0.05)
    >>> r.status, r.traces.index.name, r.traces.attrs["units"]["hip.x"]
    ('ok', 'time', 'm')
    >>> round(float(r.traces["hip.x"].iloc[-1]), 4)    # the hip at t = 0.05 s
    -0.0682

- :func:`run` runs a diagram (a file, or a shipped diagram's name) and returns a
  :class:`~legcosim.runner.api.python.Run`: ``.traces`` (a pandas DataFrame indexed by time,
  units in ``.traces.attrs["units"]``), ``.status``, ``.failed_at``, ``.reason``, ``.meta``
  (what ``run.json`` says), ``.figure(...)`` (as ``legcosim plot``);
- :func:`load` loads and checks a diagram without running it;
- :func:`read` reads a run folder written by ``legcosim run --out`` (or ``run(out=...)``);
- :func:`compare` compares two runs (``.passed``, ``.table``, ``.first``, ``.summary()``);
- :func:`sweep` runs a grid of parameter sets: one result row per run.

Invalid input raises :class:`DiagramError` (``str()`` is ``FILE:LINE: message``); a run that
fails is a result with ``status == "failed"``. Nothing is imported until it is used.
"""
from __future__ import annotations

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("legcosim")
except _metadata.PackageNotFoundError:  # a source tree that is not installed
    __version__ = "unknown"

__all__ = ["run", "load", "read", "compare", "sweep", "DiagramError", "__version__"]


def __getattr__(name: str):
    """``run``, ``load``, ``read``, ``compare``, ``sweep`` and ``DiagramError`` on first use
    (``import legcosim`` stays cheap for the command line)."""
    if name in ("run", "load", "read", "compare", "sweep"):
        from .runner.api import python as pyapi

        return getattr(pyapi, name)
    if name == "DiagramError":
        from .runner.core.errors import DiagramError

        return DiagramError
    raise AttributeError(f"module 'legcosim' has no attribute '{name}'")


def __dir__():
    return sorted(__all__)
