"""Every shipped diagram without FMUs runs through the compiled loop, with traces equal bit
for bit to the interpreted loop's (the same kernel statements in the same order), including
a run that fails: the failing chunk is replayed by the interpreted loop, so block, time and
reason are the same.

Each distinct diagram structure compiles once (numba's disk cache, ``$LEGCOSIM_CACHE_DIR``);
Case1 and Case2 of one actuation share their loop (only parameter values differ).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legcosim.runner import api, compiled

from ._loops import assert_leg_outcome

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is a dependency")

ROOT = Path(__file__).resolve().parents[1]
PYTHON_DIAGRAMS = sorted(p.name for p in (ROOT / "diagrams").glob("*.yaml")
                         if "type: fmu" not in p.read_text())
# A force on the hip from t = 0.02 s. Every leg holds 30 N within the shipped 1 cm tolerance
# over 0.12 s; with 100 N and 1 mm every leg fails within 0.05 s (the monitor stops the run:
# in the compiled loop a StopSimulation, replayed by the interpreted loop)
CASES = {"holds": (["force.F=30", "force.t_on=0.02"], 0.12),
         "fails": (["force.F=100", "force.t_on=0.02", "failure.tol=0.001"], 0.12)}


def test_the_shipped_python_diagrams_are_all_here():
    assert {"case1_conventional.yaml", "case2_conventional.yaml", "case1_muscle.yaml",
            "case2_muscle.yaml", "case1_mono_only.yaml",
            "case1_muscle_cocontraction.yaml"} <= set(PYTHON_DIAGRAMS)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("name", PYTHON_DIAGRAMS)
def test_compiled_equals_interpreted_bit_for_bit(name, case):
    path = str(ROOT / "diagrams" / name)
    over, t_end = CASES[case]
    loaded, a = api.run(path, overrides=over, t_end=t_end, engine="python")
    why = compiled.why_not(loaded.system, loaded.system.compile()["order"])
    assert why is None
    _, c = api.run(path, overrides=over, t_end=t_end, engine="compiled")
    assert a.info["engine"] == "python" and c.info["engine"] == "compiled"
    assert (a.status, a.failed_at, a.failed_block, a.reason) == \
        (c.status, c.failed_at, c.failed_block, c.reason)
    assert list(a.traces.columns) == list(c.traces.columns)
    x, y = a.traces.to_numpy(), c.traces.to_numpy()
    assert x.shape == y.shape and np.array_equal(x.view(np.int64), y.view(np.int64))
    hip_err = assert_leg_outcome(c, case, t_end)
    if case == "fails":
        # the last logged samples approach the 1 mm bound
        assert hip_err.iloc[-1] > 0.0005
