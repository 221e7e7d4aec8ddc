"""Fuzzing the loader: whatever the text, the only exception that escapes is DiagramError."""
from __future__ import annotations

import glob
import os
import re

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from legcosim.runner.loader import diagram
from legcosim.runner.core.errors import DiagramError

HERE = os.path.dirname(__file__)
DIAGRAMS = sorted(glob.glob(os.path.join(HERE, "..", "diagrams", "*.yaml")))

TYPES = ["constant", "gain", "sum", "state_space", "pid", "mux", "demux", "index", "clock",
         "bound_monitor", "unit_delay", "nope", 3, None]
PORTS = ["y", "u", "u1", "u2", "e", "t", "ref", "y1", "zz"]
scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 5),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                    st.sampled_from(["$x", "= 1/0", "= 2**2000", "=", "$", "= x.y", "+-"]))
values = st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                   st.dictionaries(st.text(max_size=4), c,
                                                                   max_size=3)), max_leaves=8)
names = st.sampled_from(["a", "b", "c", "d"])


@st.composite
def diagrams(draw):
    blocks = {}
    for n in draw(st.lists(names, max_size=4, unique=True)):
        spec = {"type": draw(st.sampled_from(TYPES))}
        for k in draw(st.lists(st.sampled_from(["value", "K", "signs", "A", "B", "C", "tol",
                                                "sample_time", "widths", "select", "x0"]),
                               max_size=3, unique=True)):
            spec[k] = draw(values)
        blocks[n] = spec
    conns = [f"{draw(names)}.{draw(st.sampled_from(PORTS))}"
             f"{draw(st.sampled_from(['', '[0]', '[1:2]', '[9]', '[']))} -> "
             f"{draw(names)}.{draw(st.sampled_from(PORTS))}"
             for _ in range(draw(st.integers(0, 5)))]
    doc = {"simulation": {"t_end": draw(st.sampled_from([1.0, 0.0, -1, "x", 0.0105, 1e-3])),
                          "step": draw(st.sampled_from([1e-3, 0, -1e-3, "s", 3e-3]))},
           "blocks": blocks, "connections": conns}
    if draw(st.booleans()):
        doc["params"] = draw(st.dictionaries(st.sampled_from(["x", "y", "k"]), values,
                                             max_size=3))
    if draw(st.booleans()):
        doc["log"] = draw(st.lists(st.sampled_from(["a.y", "b.u", "x", "c.y[0]"]), max_size=2))
    return yaml.safe_dump(doc)


def _assert_error_lines(e):
    """One FILE:LINE: message line per independent problem, none said twice."""
    lines = str(e).splitlines()
    assert lines and all(re.match(r"^\S+?(:\d+)?: \S", x) for x in lines), str(e)
    assert len(lines) == len(set(lines)) and len(lines) <= diagram.MAX_ERRORS + 1, str(e)


def _check(tmp_path, text):
    p = tmp_path / "fuzz.yaml"
    p.write_text(text)
    try:
        ld = diagram.load(str(p))
    except DiagramError as e:
        _assert_error_lines(e)
        return
    res = ld.system.run(t_end=min(ld.t_end, 20 * ld.step))
    assert res.status in ("ok", "failed")


@settings(max_examples=700, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(diagrams())
def test_generated_diagrams_only_raise_diagram_errors(tmp_path, text):
    _check(tmp_path, text)


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.data())
def test_mutated_real_diagrams_only_raise_diagram_errors(tmp_path, data):
    sources = DIAGRAMS or [os.path.join(HERE, "..", "bench", "motor_loop.yaml")]
    src = data.draw(st.sampled_from([s for s in sources if os.path.exists(s)] or [None]))
    if src is None:
        return
    text = open(src).read()
    lines = text.splitlines()
    op = data.draw(st.sampled_from(["drop", "dup", "swap", "char", "truncate"]))
    if lines:
        i = data.draw(st.integers(0, len(lines) - 1))
        if op == "drop":
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "swap" and len(lines) > 1:
            j = data.draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "char" and lines[i]:
            k = data.draw(st.integers(0, len(lines[i]) - 1))
            c = data.draw(st.sampled_from(list(":[]{}-,#&*!|>'\"%@` \t0x.$=")))
            lines[i] = lines[i][:k] + c + lines[i][k + 1:]
        elif op == "truncate":
            lines = lines[:i]
    # keep includes resolvable: write the mutant beside the original
    p = os.path.join(os.path.dirname(src), f".fuzz-{os.getpid()}.yaml")
    try:
        with open(p, "w") as f:
            f.write("\n".join(lines) + "\n")
        try:
            ld = diagram.load(p)
        except DiagramError as e:
            _assert_error_lines(e)
            return
        ld.system.run(t_end=min(ld.t_end, 10 * ld.step))
    finally:
        os.unlink(p)


def test_a_problem_two_checks_find_is_said_once(tmp_path):
    # a stray comma in a fan-out: the empty endpoint is found by two checks, once in the output
    p = tmp_path / "d.yaml"
    p.write_text("simulation: {t_end: 0.01, step: 1.0e-3}\nblocks:\n"
                 "  c: {type: constant, value: 1.0}\nconnections:\n  - c.y -> ,nope.u\n")
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p))
    lines = str(e.value).splitlines()
    assert sorted(lines) == sorted(set(lines)) and any("'nope'" in x for x in lines), lines
    assert any("'' is not of the form" in x for x in lines), lines
