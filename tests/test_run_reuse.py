"""Many runs in one process (a threshold search's or a sweep's worker): what one run prepared
is reused by the next -- the parsed YAML files, the compiled loop's generated kernels -- and
none of it may leak from one run into another; a failing compiled run reaches its failing
tick in the compiled loop and reports it exactly as the interpreted loop does.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from legcosim.runner.api import library as api
from legcosim.runner.loader import diagram, yamlio
from legcosim.runner.engine import jit

from ._loops import assert_same_result, run_file_both

ROOT = Path(__file__).resolve().parents[1]
CONV = str(ROOT / "diagrams" / "case1_conventional.yaml")


def test_a_parsed_file_is_copied_not_shared(tmp_path):
    p = tmp_path / "d.yaml"
    p.write_text("a:\n  b: [1, 2]\n  c: {d: 3.5}\n")
    first = yamlio.load_file(str(p))
    first["a"]["b"].append(99)
    first["a"]["c"]["d"] = -1.0
    first["a"].lines["b"] = None
    second = yamlio.load_file(str(p))
    assert second == {"a": {"b": [1, 2], "c": {"d": 3.5}}}
    assert second["a"].line_of("b") == 2 and second["a"]["b"].lines == [2, 2]
    assert second["a"]["c"].file == str(p)
    p.write_text("a:\n  b: [7]\n")  # a changed file is parsed again
    assert yamlio.load_file(str(p)) == {"a": {"b": [7]}}


def test_an_override_does_not_leak_into_the_next_load():
    plain = diagram.load(CONV)
    diagram.load(CONV, overrides=["force.F=99.5", "m_st_ank.gear_eff=0.5",
                                  "gear.N_conv=12.0"])
    again = diagram.load(CONV)
    assert again.params == plain.params
    assert again.params["force"]["F"] != 99.5


@pytest.mark.skipif(not jit.available(), reason="numba is a dependency")
def test_a_failure_in_a_later_chunk_is_reported_as_the_interpreted_loop_does():
    # case1_conventional with 50 N fails near t = 0.95 s: in the fifth chunk of 2000 ticks,
    # which the compiled loop runs again up to the failing tick, the interpreted loop from it
    over = ["force.F=50", "fail.stop=true"]
    _, a, c = run_file_both(CONV, over)
    assert a.status == "failed" and a.failed_at > 0.8
    # and again in this process (the kernels made for the first run serve the second)
    _, c2 = api.run(CONV, overrides=over, engine="compiled")
    assert not c2.info["compiled_now"]
    assert_same_result(c, c2)
