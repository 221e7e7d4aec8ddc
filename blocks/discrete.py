"""Discretisation shared by the blocks (one implementation, used by the generic linear systems
and by the DC motor and muscle blocks of ``blocks.leg``)."""
from __future__ import annotations

import numpy as np


_ZOH: dict = {}  # (A, B, dt) bytes -> (Phi, Gamma): a muscle leg sets up 15 equal motors


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``dx/dt = A x + B u`` over a period ``dt``:

        expm([[A, B], [0, 0]] dt) = [[Phi, Gamma], [0, I]],   x_{k+1} = Phi x_k + Gamma u_k

    (Van Loan's block form; ``scipy.linalg.expm`` is scaling and squaring with a Pade
    approximant, accurate to double precision). Returns C-contiguous ``(Phi, Gamma)``.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    key = (A.shape, B.shape, A.tobytes(), B.tobytes(), float(dt))
    hit = _ZOH.get(key)
    if hit is not None:  # the same matrices again: copies of the same result
        return hit[0].copy(), hit[1].copy()
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    import scipy.linalg  # imported on use: the CLI starts without scipy

    E = scipy.linalg.expm(M * dt)
    Phi, Gam = np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])
    if len(_ZOH) > 256:
        _ZOH.clear()
    _ZOH[key] = (Phi.copy(), Gam.copy())
    return Phi, Gam
