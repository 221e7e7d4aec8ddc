"""The memory cap for trace arrays holds per process: every run's preallocated trace array
counts against it for as long as it lives (the run's result keeps it: its traces DataFrame
is a view of it), so runs in threads of one process, or results a script keeps, share one
budget. Sweep and threshold workers each get 1/workers of it (see runner.study.probe)."""
from __future__ import annotations

import threading
import weakref

import numpy as np

_held = {"bytes": 0}
_lock = threading.Lock()


class TraceCapError(Exception):
    """The traces would pass the cap (the engine reports it against ``log_step``)."""


def held() -> int:
    """Bytes of this process's trace arrays still alive."""
    return _held["bytes"]


def _release(nbytes: int) -> None:
    with _lock:
        _held["bytes"] -= nbytes


def allocate(n_rows: int, n_cols: int, cap: int) -> np.ndarray:
    """A NaN-filled float array of ``n_rows x n_cols``, counted until it is freed; refused
    when it alone, or with the arrays alive in this process, would pass ``cap`` bytes."""
    need = n_rows * n_cols * 8
    how = "set simulation.log_step or log fewer signals"
    if need > cap:
        raise TraceCapError(f"the traces would take {need / 1e9:.1f} GB ({n_rows} rows x "
                            f"{n_cols} columns); {how}")
    with _lock:
        if _held["bytes"] + need > cap:
            raise TraceCapError(f"the traces would take {need / 1e9:.1f} GB and this process "
                                f"already holds {_held['bytes'] / 1e9:.1f} GB of traces (runs "
                                f"or results still alive; at most {cap / 1e9:g} GB together); "
                                f"{how}")
        T = np.full((n_rows, n_cols), np.nan)
        _held["bytes"] += need
    weakref.finalize(T, _release, need)
    return T
