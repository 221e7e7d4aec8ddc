"""Streaming a run to disk while it runs: the engine's per-chunk hook (both loops), the
partial run folder a killed process leaves, and what compare/plot say about it."""
from __future__ import annotations

import numpy as np
import pytest

from legcosim.blocks.generic import Constant, StateSpace
from legcosim.runner import compiled
from legcosim.runner.engine import System


def lag_system():
    s = System(step=1e-3)
    s.add("u", Constant(value=1.0))
    s.add("lag", StateSpace(A=[[-5.0]], B=[[5.0]], C=[[1.0]]))
    s.connect("u.y", "lag.u")
    return s


def collect(engine, t_end, chunk, log_step=None):
    s = lag_system()
    s.log_step = log_step
    seen = []

    def on_chunk(T, j, columns):
        seen.append((j, T[:j].copy(), list(columns)))

    res = s.run(t_end=t_end, engine=engine, chunk=chunk, on_chunk=on_chunk)
    return res, seen


ENGINES = ["python"] + (["compiled"] if compiled.available() else [])


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("log_step", [None, 3e-3])
def test_each_chunk_hands_over_its_final_rows(engine, log_step):
    res, seen = collect(engine, 1.0, chunk=97, log_step=log_step)
    assert res.ok and res.info["engine"] == engine
    final = res.traces.to_numpy()
    n_ticks = 1000
    assert len(seen) == -(-(n_ticks + 1) // 97)  # every chunk, the last one too
    js = [j for j, _, _ in seen]
    assert js == sorted(js) and js[-1] == len(final)
    for j, rows, cols in seen:
        assert cols == list(res.traces.columns)
        # rows handed over are never rewritten later: bit-identical to the final traces
        assert np.array_equal(rows.view(np.int64), final[:j].view(np.int64))
    # the rows are the run's logged ticks, in order
    le = 1 if log_step is None else 3
    assert np.allclose(final[:, 0], np.arange(len(final)) * le * 1e-3, rtol=0, atol=1e-12)
