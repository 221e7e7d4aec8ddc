"""Every shipped diagram without FMUs runs through the compiled loop, with traces equal bit
for bit to the interpreted loop's (the same kernel statements in the same order), including
a run that fails: the failing chunk is replayed by the interpreted loop, so block, time and
reason are the same.

Each distinct diagram structure compiles once (numba's disk cache, ``$LEGCOSIM_CACHE_DIR``);
Case1 and Case2 of one actuation share their loop (only parameter values differ).
"""
from __future__ import annotations

from pathlib import Path

import pytest

from legcosim.runner import compiled

from ._loops import LEG_CASES, assert_leg_outcome, run_file_both

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is a dependency")

ROOT = Path(__file__).resolve().parents[1]
PYTHON_DIAGRAMS = sorted(p.name for p in (ROOT / "diagrams").glob("*.yaml")
                         if "type: fmu" not in p.read_text())


def test_the_shipped_python_diagrams_are_all_here():
    assert {"case1_conventional.yaml", "case2_conventional.yaml", "case1_muscle.yaml",
            "case2_muscle.yaml", "case1_mono_only.yaml",
            "case1_muscle_cocontraction.yaml"} <= set(PYTHON_DIAGRAMS)


@pytest.mark.parametrize("case", LEG_CASES)
@pytest.mark.parametrize("name", PYTHON_DIAGRAMS)
def test_compiled_equals_interpreted_bit_for_bit(name, case):
    over, t_end = LEG_CASES[case]
    _, _, c = run_file_both(str(ROOT / "diagrams" / name), over, t_end)
    hip_err = assert_leg_outcome(c, case, t_end)
    if case == "fails":
        # the last logged samples approach the 1 mm bound
        assert hip_err.iloc[-1] > 0.0005
