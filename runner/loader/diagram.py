"""YAML diagrams -> a checked :class:`~runner.engine.master.System`.

A diagram file is a mapping with these keys (all optional except ``blocks``)::

    include: [params/thesis.yaml]   # fragments merged first (paths relative to this file)
    params: {F: 50, motor: {R: 0.316}}   # named values; blocks use "$motor.R" or "= 2*F"
    simulation: {t_end: 1.0, step: 1.0e-4, log_step: 1.0e-3, sample_times: {ctrl: 1.0e-3}}
    blocks:
      name: {type: TYPE, from: GROUP, sample_time: S, PARAM: VALUE, ...}
    connections: ["src.port -> dst.port", "src.vec[0:2] -> a.u, b.u"]
    log: [blk.port, ...]            # default: every output port

Included files have the same form. Later definitions win: ``params`` and ``simulation`` merge
key by key, a block defined again replaces the earlier definition, connections and logs
accumulate. ``from: GROUP`` (or a list of groups) copies the entries of the params group ``GROUP`` that
the block declares into its parameters (explicit keys win). Every error is a :class:`DiagramError` ``FILE:LINE: message``.
"""
from __future__ import annotations

from .assemble import MAX_ERRORS, MAX_TICKS, DiagramErrors, Loaded, load_yaml, types

__all__ = ["MAX_ERRORS", "MAX_TICKS", "DiagramErrors", "Loaded", "load", "types"]


def load(path: str, overrides: list[str] | tuple = (), t_end: float | None = None,
         step: float | None = None) -> Loaded:
    """Load, merge, resolve and check a diagram (a YAML file, or an SSP package: a path that
    ends in ``.ssp``); raise DiagramError on any problem."""
    if str(path).endswith(".ssp"):  # an SSP package (runner/loader/ssp.py)
        from .ssp import load_ssp

        return load_ssp(path, overrides, t_end=t_end, step=step)
    return load_yaml(path, overrides, t_end=t_end, step=step)
