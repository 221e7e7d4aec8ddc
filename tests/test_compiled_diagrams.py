"""Every shipped diagram without FMUs runs through the compiled loop, with traces equal bit
for bit to the interpreted loop's (the same kernel functions, the same operations in the same
order), including a run that fails: both stop at the same tick in the same block with the
same reason. And what a user runs from the command line runs compiled: a shipped diagram, the
README's own block, a diagram of generic blocks.

Each kernel function compiles once (numba's disk cache, ``$LEGCOSIM_CACHE_DIR``): every
diagram after the first finds the functions it shares with it in the cache.
"""
from __future__ import annotations

from pathlib import Path

import pytest

import json
import re
import subprocess
import sys

from legcosim.runner.engine import jit

from ._loops import LEG_CASES, assert_leg_outcome, run_file_both

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba is a dependency")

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


GENERIC = """
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  src: {type: sine, amplitude: 2.0, freq: 1.0}
  d: {type: unit_delay}
  int: {type: integrator}
connections: [src.y -> d.u, d.y -> int.u]
"""


def _readme_files() -> dict[str, str]:
    text = (ROOT / "README.md").read_text()
    out = {}
    for b in re.findall(r"```(?:yaml|python)\n(.*?)```", text, flags=re.S):
        m = re.match(r"# ([\w.]+\.(?:yaml|py))\b", b)
        if m and m.group(1) in ("leg.yaml", "my_blocks.py"):
            out[m.group(1)] = b
    return out


def test_what_a_user_runs_runs_compiled_the_second_time(tmp_path):
    """The second run of a shipped diagram, of the README's own-block example and of a
    sine -> unit_delay -> integrator diagram: ``"engine": "compiled"``, no block in Python."""
    files = _readme_files()
    assert set(files) == {"leg.yaml", "my_blocks.py"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "generic.yaml").write_text(GENERIC)
    exe = [sys.executable, "-m", "legcosim.runner.cli"]
    for diagram, extra in (("case1_conventional", ["--t-end", "0.2"]), ("leg.yaml", []),
                           ("generic.yaml", [])):
        for _ in range(2):
            r = subprocess.run(exe + ["run", diagram, "--out", "o", "--force"] + extra,
                               cwd=tmp_path, capture_output=True, text=True)
            assert r.returncode in (0, 1), r.stderr
        meta = json.loads((tmp_path / "o" / "run.json").read_text())
        assert meta["engine"] == "compiled" and "interpreted" not in meta, (diagram, meta)
        assert meta["process_s"] > meta["wall_s"] > 0.0
    # x(1 s) = dt sum_{m=0}^{998} 2 sin(2 pi m dt): a whole period of the delayed sine but
    # its last sample, so -2 dt sin(2 pi 0.999) = 2 dt sin(2 pi dt)
    import math

    import pandas as pd

    tr = pd.read_parquet(tmp_path / "o" / "traces.parquet")
    assert tr["int.y"].iloc[-1] == pytest.approx(2e-3 * math.sin(2 * math.pi * 1e-3), rel=1e-9)
