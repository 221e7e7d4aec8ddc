"""Round two of the hardening (issue 22) on names: no name ever runs as code or rewires a
diagram. A file name holding a newline and a Python statement runs as any other diagram under
both engines; block names that differ for YAML but not for Unicode's NFKC (``ｍotor`` beside
``motor``) or that end in a newline are refused in one line; and a hypothesis fuzz drawing
names from all of Unicode finds each diagram either running with the wiring it says or refused
in one line, with nothing changed outside the folder it was given.
"""
from __future__ import annotations

import os
import subprocess
import unicodedata

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, example, given, note, seed, settings
from hypothesis import strategies as st

from legcosim.runner.loader import diagram
from legcosim.runner.core.errors import DiagramError

from ._cli import EXE

# u steps from 0 to 2 at t = 1 ms; the lag's state follows x[k+1] = e^-5h x[k] + (1 - e^-5h) u
LAG = """simulation: {t_end: 0.005, step: 1.0e-3}
blocks:
  u:   {type: step, t0: 0.001, after: 2.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections:
  - u.y -> lag.u
"""
PWN = '__import__("os").mkdir("PWNED")'


def lag_exact(n: int) -> np.ndarray:
    """The exact ZOH discretisation of dx/dt = -5x + 5u, y = x, for the step above."""
    a = np.exp(-5.0 * 1e-3)
    x, out = 0.0, []
    for k in range(n):
        out.append(x)
        x = a * x + (1 - a) * (2.0 if k >= 1 else 0.0)
    return np.array(out)


def listing(folder) -> list[str]:
    return sorted(os.path.relpath(os.path.join(r, f), folder)
                  for r, ds, fs in os.walk(folder) for f in fs + ds)


@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("name", [f"a\n{PWN}\n#.yaml", f"'); {PWN} #.yaml",
                                  f'"""{PWN}""".yaml', f"x\r{PWN}\\\n.yaml"])
def test_a_file_name_never_runs_as_code(tmp_path, engine, name):
    (tmp_path / name).write_text(LAG)
    r = subprocess.run([EXE, "run", name, "--engine", engine, "--out", "o", "-q"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "PWNED").exists() and not os.path.exists("PWNED")
    df = pd.read_parquet(tmp_path / "o" / "traces.parquet")
    np.testing.assert_allclose(df["lag.y"].to_numpy(), lag_exact(6), rtol=1e-12, atol=1e-15)
    assert sorted(os.listdir(tmp_path)) == sorted([name, "o"])


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_file_name_that_fails_to_load_is_one_line(tmp_path, engine):
    name = f"a\n{PWN}\n#.yaml"
    (tmp_path / name).write_text("blocks: {a: 3}\n")
    r = subprocess.run([EXE, "run", name, "--engine", engine, "--out", "o"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("a\\n__import__"), r.stderr
    assert sorted(os.listdir(tmp_path)) == [name]


@pytest.mark.parametrize("names,bad", [
    (["motor", "ｍotor"], "ｍotor"),        # fullwidth m: NFKC folds it onto "motor"
    (["motor", "moｔor"], "moｔor"),
    (["motor", "motor\n"], "motor\\n"),    # "$" in a regex would let the newline through
    (["motor", "motor\u0301"], "motor\u0301"),  # a combining accent
    (["motor", "MOTOR"], None),            # different for everyone: both fine
])
def test_names_equal_for_unicode_are_refused_in_one_line(tmp_path, names, bad):
    blocks = {n: {"type": "constant", "value": float(i + 1)} for i, n in enumerate(names)}
    blocks["g"] = {"type": "gain", "K": 1.0}
    doc = {"simulation": {"t_end": 0.002, "step": 1e-3}, "blocks": blocks,
           "connections": [f"{names[1]}.y -> g.u"]}
    p = tmp_path / "d.yaml"
    p.write_text(yaml.safe_dump(doc, allow_unicode=True))
    for engine in ("python", "compiled"):
        r = subprocess.run([EXE, "run", str(p), "--engine", engine, "--out",
                            str(tmp_path / engine), "-q"], capture_output=True, text=True,
                           timeout=120)
        if bad is None:
            assert r.returncode == 0, r.stderr
            df = pd.read_parquet(tmp_path / engine / "traces.parquet")
            assert (df["g.y"] == 2.0).all() and (df["motor.y"] == 1.0).all()
            continue
        assert r.returncode == 2
        assert r.stderr.count("\n") == 1 and f"block name '{bad}'" in r.stderr, r.stderr
        assert "ASCII identifier" in r.stderr
        assert not (tmp_path / engine).exists()


# -- the fuzz ---------------------------------------------------------------------------------
def _variants(s: str) -> list[str]:
    return [unicodedata.normalize("NFKC", s), s.upper(), s + "\n", s + "\u0301",
            "".join(chr(0xFEE0 + ord(c)) if "!" <= c <= "~" else c for c in s)]


chars = st.characters(exclude_categories=("Cs",))  # all of Unicode but lone surrogates
WORDS = ["motor", "a", "_x", "k-1", "__import__", "exec", "'", '"', "\n", "\r", "\\", ".",
         "[0]", "os.system('id')", "ｍotor", "e\u0301", "\u200b", "\x00", "#", ":", "- ",
         "${x}", "$a", "= 1", "y"]
words = st.sampled_from(WORDS)
names = st.one_of(words, st.text(chars, min_size=1, max_size=6),
                  st.tuples(words, st.text(chars, max_size=3), words).map("".join))


@st.composite
def named_diagrams(draw):
    a = draw(names)
    b = draw(st.one_of(names, st.sampled_from(_variants(a))))
    port = draw(st.one_of(st.just("y"), names))
    stem = draw(st.one_of(st.just("d"), names))
    return a, b, port, stem


FUZZ_SEED = 22


def q(text: str) -> str:
    """``text`` as a YAML double-quoted scalar in ASCII: every other character escaped as
    ``\\UXXXXXXXX``, so that any code point reaches the loader exactly as drawn."""
    return '"' + "".join(c if " " <= c <= "~" and c not in '"\\' else f"\\U{ord(c):08x}"
                         for c in text) + '"'


@seed(FUZZ_SEED)  # fixed: the same 2000 examples on every run (hypothesis prints the failing one)
@settings(max_examples=2000, deadline=None, database=None, print_blob=True, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(named_diagrams())
@example(("motor", "motor", "\ry", "d"))  # a port with a control character: not port y
@example(("motor", "motor", "y\r", "d"))  # (at its end too: only blanks are stripped)
@example(("motor", "ｍotor", "y", "d"))
@example(("a\n", "b", "y", f"a\n{PWN}\n#"))
def test_fuzzed_names_run_with_their_wiring_or_are_refused_in_one_line(tmp_path, monkeypatch,
                                                                       case):
    a, b, port, stem = case
    note(f"fuzz seed {FUZZ_SEED}: @seed({FUZZ_SEED}) on this test replays these examples")
    here = tmp_path / "cwd"
    here.mkdir(exist_ok=True)
    monkeypatch.chdir(here)  # a name that ran as code would leave something here
    fname = f"{stem}.yaml"
    if "/" in fname or "\x00" in fname or len(fname.encode("utf-8", "surrogatepass")) > 255:
        fname = "d.yaml"  # no file system holds such a name: the name is tried as a block's
    path = tmp_path / fname
    second = "" if a == b else f"  {q(b)}: {{type: constant, value: 2.0}}\n"
    path.write_text("simulation: {t_end: 0.002, step: 1.0e-3}\nblocks:\n"
                    f"  {q(a)}: {{type: constant, value: 1.0}}\n{second}"
                    "  g: {type: gain, K: 3.0}\n"
                    f"connections: [{q(f'{b}.{port} -> g.u')}]\n", encoding="ascii")
    try:
        try:
            ld = diagram.load(str(path))
        except DiagramError as e:
            text = str(e)  # one line per problem, each printable (a name's newline escaped)
            assert text and all(line.isprintable() for line in text.split("\n")), text
            assert len(text.split("\n")) <= 3, text
            return
        res = ld.system.run(engine="python")
        assert res.status == "ok", res.reason
        # it ran: the names were plain ASCII identifiers, the port the constant's own, and the
        # gain reads the block the connection names
        assert port == "y"
        for n in {a, b}:
            assert n.isascii() and n.replace("-", "_").isidentifier(), n
        cols, table = list(res.columns), res.table
        want_g = 2.0 if a != b else 1.0  # the block the connection names, times K = 3
        assert np.all(table[:, cols.index("g.y")] == 3.0 * want_g)
        assert np.all(table[:, cols.index(f"{a}.y")] == 1.0)
    finally:
        assert listing(here) == []
        path.unlink()


# -- numbers: checked once, at load time, the same for both engines ---------------------------
@pytest.mark.parametrize("engine", ["python", "compiled"])
@pytest.mark.parametrize("value,argv,said", [
    ("100000000000000000000", [], "d.yaml:4: integer 100000000000000000000 is outside the "
                                  "64-bit range"),
    ("2.0", ["--set", "g.K=-9223372036854775809"], "--set g.K=-9223372036854775809: integer "
                                                   "-9223372036854775809 is outside the 64-bit"),
    ("'= 10**19'", [], "d.yaml:4: block 'g': parameter 'K': the value 10000000000000000000 "
                       "is outside the 64-bit integer range"),
    ("'= (-1)**0.5'", [], "d.yaml:4: block 'g' (gain): parameter 'K' must be a number"),
    (".nan", [], "d.yaml:4: block 'g' (gain): parameter 'K' must be finite, got nan"),
    ("-.inf", [], "d.yaml:4: block 'g' (gain): parameter 'K' must be finite, got -inf"),
])
def test_numbers_a_block_cannot_take_are_one_line_under_both_engines(tmp_path, engine, value,
                                                                      argv, said):
    (tmp_path / "d.yaml").write_text("simulation: {t_end: 0.003, step: 1.0e-3}\nblocks:\n"
                                     "  c: {type: constant, value: 1.0}\n"
                                     f"  g: {{type: gain, K: {value}}}\n"
                                     "connections: [c.y -> g.u]\n")
    r = subprocess.run([EXE, "run", "d.yaml", "--engine", engine, "--out", "o", *argv],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(said), r.stderr
    assert sorted(os.listdir(tmp_path)) == ["d.yaml"]


def test_the_largest_int64_still_loads_and_both_engines_agree(tmp_path):
    (tmp_path / "d.yaml").write_text("simulation: {t_end: 0.003, step: 1.0e-3}\nblocks:\n"
                                     "  c: {type: constant, value: 1.0}\n"
                                     "  g: {type: gain, K: 9223372036854775807}\n"
                                     "connections: [c.y -> g.u]\n")
    ys = []
    for engine in ("python", "compiled"):
        ld = diagram.load(str(tmp_path / "d.yaml"))
        res = ld.system.run(engine=engine)
        ys.append(res.table[:, list(res.columns).index("g.y")])
    assert np.array_equal(ys[0], ys[1]) and ys[0][0] == float(2 ** 63 - 1)
