"""``blocks.kernel.inline``: a kernel helper so marked is compiled into each function that
calls it (numba's ``inline="always"``, runner/jit.py ``options``), runs as it is in Python,
and is part of the kernel's cache key (marking or unmarking it is a new digest). Used by the
bounded-QP kernel (blocks/leg/qp.py) for the helpers that run for every active set."""
from __future__ import annotations

import numpy as np

from legcosim.blocks.kernel import inline
from legcosim.runner.engine import jit


@inline
def _twice(x):
    return 2.0 * x


def _thrice(x):
    return 3.0 * x


def inl_outputs(p, s, u, y, t):
    y[0] = _twice(u[0]) + _thrice(u[1])


def test_a_helper_marked_inline_is_compiled_into_its_caller(tmp_path, monkeypatch):
    monkeypatch.setenv("LEGCOSIM_CACHE_DIR", str(tmp_path / "cache"))
    assert jit.options(_twice)["inline"] == "always" and "inline" not in jit.options(_thrice)
    assert _twice(1.5) == 3.0  # Python runs it as it is
    y = np.zeros(1)
    inl_outputs(np.zeros(0), np.zeros(0), np.array([1.25, 0.5]), y, 0.0)
    assert y[0] == 4.0
    jit.address(inl_outputs, jit.OUTPUTS)
    disp = jit._DONE[(id(inl_outputs), jit.OUTPUTS)][1]
    yc = np.zeros(1)
    disp(np.zeros(0), np.zeros(0), np.array([1.25, 0.5]), yc, 0.0)
    assert yc[0] == y[0]
    typed = str(disp.overloads[disp.signatures[0]].type_annotation)  # numba's typed IR
    assert "global(_twice" not in typed  # inlined by numba: its body, no call
    assert "global(_thrice" in typed     # called (LLVM may inline it later, or not)


def test_the_inline_mark_is_part_of_the_digest():
    d1 = jit.digest(inl_outputs)
    try:
        _thrice.__kernel_inline__ = True
        jit._KEYS.pop(id(inl_outputs), None)
        assert jit.digest(inl_outputs) != d1
    finally:
        del _thrice.__kernel_inline__
        jit._KEYS.pop(id(inl_outputs), None)
    assert jit.digest(inl_outputs) == d1
