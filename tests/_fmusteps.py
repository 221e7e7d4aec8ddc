"""Helper of the FMU type tests (tests/test_fmu_types.py, tests/test_fmu_third_party.py): an
``fmu`` block stepped by hand, as the engine would, with the FMU's stop request caught."""
from __future__ import annotations

from legcosim.blocks.base import TerminateSimulation


def step_block(blk, inputs_at, n, dt, final_sample=True):
    """Set up ``blk``, then for k = 0 .. n - 1 read its outputs at k dt and step it with the
    inputs ``inputs_at(k)``; with ``final_sample`` read the outputs once more at n dt. Stops
    early when the FMU asks to; the block is closed in any case. Returns the rows of outputs
    and the stop request (``None`` when there was none)."""
    rows, stop = [], None
    blk.setup()
    try:
        for k in range(n + 1 if final_sample else n):
            u = inputs_at(k)
            rows.append(blk.outputs(k * dt, *u))
            if k == n:
                break
            try:
                blk.update(k * dt, *u)
            except TerminateSimulation as e:
                stop = e
                break
    finally:
        blk.close()
    return rows, stop
