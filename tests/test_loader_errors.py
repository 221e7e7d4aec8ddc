"""Every loader check gives one line ``FILE:LINE: message`` pointing at the offending line."""
from __future__ import annotations

import textwrap

import pytest

from legcosim.runner.loader import diagram
from legcosim.runner.core.errors import DiagramError

HEAD = """\
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
"""

# (diagram text, line the error must point at, fragments the message must contain)
CASES = {
    "unknown block type": (HEAD + "  x: {type: gian, K: 1}\nconnections: [c.y -> g.u]\n", 6,
                           ["unknown block type 'gian'", "did you mean 'gain'"]),
    "unknown output port": (HEAD + "connections:\n  - c.yy -> g.u\n", 7,
                            ["unknown output port 'yy'", "did you mean 'y'", "known: y"]),
    "unknown input port": (HEAD + "connections:\n  - c.y -> g.uu\n", 7,
                           ["block 'g': unknown input port 'uu'"]),
    "unknown block in connection": (HEAD + "connections:\n  - cc.y -> g.u\n", 7,
                                    ["unknown block 'cc'", "did you mean 'c'"]),
    "unknown parameter": ("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n  g:\n    type: gain\n"
                          "    KK: 2.0\n", 5, ["unknown parameter 'KK'", "did you mean 'K'"]),
    "unconnected input": (HEAD + "connections: []\n", 4, ["block 'g': input 'u' is not connected"]),
    "two drivers": (HEAD + "connections:\n  - c.y -> g.u\n  - v.y[0] -> g.u\n", 8,
                    ["'g.u' has two drivers", "'c.y'", "'v.y[0]'"]),
    "width mismatch": (HEAD + "  s: {type: sum, signs: '+-'}\nconnections:\n  - c.y -> g.u\n"
                       "  - c.y -> s.u1\n  - v.y -> s.u2\n", 6, ["s", "width"]),
    "index out of range": (HEAD + "connections:\n  - v.y[5] -> g.u\n", 7,
                           ["index 5 out of range for width 2"]),
    "index of a scalar": (HEAD + "connections:\n  - c.y[0] -> g.u\n", 7, ["cannot index a scalar"]),
    "sample time not a multiple": (HEAD.replace("K: 2.0}", "K: 2.0, sample_time: 2.5e-3}") +
                                   "connections: [c.y -> g.u]\n", 4,
                                   ["sample time 0.0025 s is not an integer multiple of the step"]),
    "end time not a multiple": (HEAD.replace("t_end: 1.0", "t_end: 1.00005") +
                                "connections: [c.y -> g.u]\n", 1,
                                ["t_end 1.00005 s is not an integer multiple"]),
    "negative step": (HEAD.replace("step: 1.0e-3", "step: -1.0e-3") +
                      "connections: [c.y -> g.u]\n", 1, ["step must be a positive number"]),
    "missing type": (HEAD + "  x: {K: 1}\nconnections: [c.y -> g.u]\n", 6, ["has no 'type'"]),
    "bad connection syntax": (HEAD + "connections:\n  - c.y => g.u\n", 7,
                              ["must be 'src.port -> dst.port'"]),
    "indexed target": (HEAD + "connections:\n  - c.y -> v.y[0]\n", 7, ["cannot be indexed"]),
    "unknown top-level key": (HEAD + "conections: []\n", 6,
                              ["unknown top-level key 'conections'", "did you mean 'connections'"]),
    "unknown simulation key": ("simulation: {t_end: 1.0, step: 1.0e-3, tend: 2}\nblocks:\n"
                               "  c: {type: clock}\n", 1, ["unknown simulation setting 'tend'"]),
    "duplicate key": ("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n  c: {type: clock}\n"
                      "  c: {type: clock}\n", 4, ["duplicate key 'c' (first at line 3)"]),
    "yaml syntax": ("simulation: {t_end: 1.0, step: 1.0e-3\nblocks:\n  c: {type: clock}\n", 1,
                    ["YAML syntax error"]),
    "python tag": ("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n  c: !!python/object:os.system"
                   " {}\n", 3, ["unsupported YAML"]),
    "unknown reference": ("params: {gain: 2.0}\nsimulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n"
                          "  k: {type: constant, value: $gian}\n", 4,
                          ["unknown parameter 'gian'", "did you mean 'gain'"]),
    "bad expression": ("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n"
                       "  k: {type: constant, value: '= 2 * (3'}\n", 3, ["invalid expression"]),
    "wrong parameter kind": ("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n"
                             "  s: {type: step, t0: soon}\n", 3, ["'t0' must be a number"]),
    "unknown log signal": (HEAD + "connections: [c.y -> g.u]\nlog:\n  - g.yy\n", 8,
                           ["unknown output port 'yy'"]),
    "yaml tab": ("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n\tc: {type: clock}\n", 3,
                 ["YAML syntax error: a tab; YAML indents with spaces only"]),
    "yaml indentation": (HEAD.replace("  g: {", " g: {") + "connections: [c.y -> g.u]\n", 4,
                         ["a line indented more or less than the lines it belongs with"]),
    "yaml unclosed brace": (HEAD.replace("K: 2.0}", "K: 2.0") + "connections: [c.y -> g.u]\n",
                            4, ["a '{...}' not closed, or a missing comma", "(at line 5)"]),
    "step with a wrong unit": (HEAD.replace("step: 1.0e-3", "step: 1 kg") +
                               "connections: [c.y -> g.u]\n", 1,
                               ["simulation.step is a time in s; '1 kg' is not", "[mass]"]),
    "sample time with a wrong unit": (HEAD.replace("K: 2.0}", "K: 2.0, sample_time: 2 V}") +
                                      "connections: [c.y -> g.u]\n", 4,
                                      ["block 'g': sample_time is a time in s; '2 V' is not"]),
    "block name not an identifier": (HEAD + "  'a:b': {type: clock}\nconnections: [c.y -> g.u]\n",
                                     6, ["block name 'a:b' must be an ASCII identifier"]),
    "empty file": ("", 1, ["empty file"]),
    "not a mapping": ("- a\n- b\n", 1, ["must be a mapping"]),
    "no blocks": ("simulation: {t_end: 1.0, step: 1.0e-3}\n", 1, ["defines no blocks"]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_loader_error_is_one_line_with_file_and_line(tmp_path, name):
    text, line, fragments = CASES[name]
    p = tmp_path / "diagram.yaml"
    p.write_text(text)
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p))
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}:{line}: "), msg
    for frag in fragments:
        assert frag in msg, msg


def test_alias_bomb_is_refused(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 9):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 10)}]")
    lines.append("blocks: {c: {type: clock}}")
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p))
    assert "alias bomb" in str(e.value) or "unknown top-level key" in str(e.value)


def test_include_errors(tmp_path):
    (tmp_path / "sub").mkdir()
    main = tmp_path / "sub" / "main.yaml"
    main.write_text("include: [../outside.yaml]\nblocks: {c: {type: clock}}\n")
    (tmp_path / "outside.yaml").write_text("simulation: {t_end: 1, step: 0.5}\n")
    assert diagram.load(str(main)).step == 0.5  # a file outside the diagram's folder is fine
    main.write_text("include:\n  - missing.yaml\nblocks: {c: {type: clock}}\n")
    with pytest.raises(DiagramError, match=r"main.yaml:2: include 'missing.yaml': no such file"):
        diagram.load(str(main))
    (tmp_path / "sub" / "a.yaml").write_text("include: [b.yaml]\n")
    (tmp_path / "sub" / "b.yaml").write_text("include: [a.yaml]\n")
    main.write_text("include: [a.yaml]\nblocks: {c: {type: clock}}\n")
    with pytest.raises(DiagramError, match=r"include cycle: .*a.yaml -> b.yaml -> a.yaml"):
        diagram.load(str(main))


def test_error_inside_an_include_names_the_included_file(tmp_path):
    (tmp_path / "shared.yaml").write_text("params:\n  k: 1\nblocks:\n  g: {type: gain, K: $kk}\n")
    main = tmp_path / "main.yaml"
    main.write_text("include: [shared.yaml]\nsimulation: {t_end: 1, step: 0.1}\nblocks:\n"
                    "  c: {type: clock}\nconnections: [c.t -> g.u]\n")
    with pytest.raises(DiagramError) as e:
        diagram.load(str(main))
    assert "shared.yaml:4: " in str(e.value) and "unknown parameter 'kk'" in str(e.value)


def test_includes_params_expressions_and_overrides(tmp_path):
    (tmp_path / "p.yaml").write_text("params:\n  motor: {R: 0.5, V: 24}\n  k: 3\n")
    main = tmp_path / "main.yaml"
    main.write_text(textwrap.dedent("""\
        include: [p.yaml]
        params: {k: 4}
        simulation: {t_end: 0.01, step: 1.0e-3}
        blocks:
          i: {type: constant, value: "= motor.V / motor.R"}
          g: {type: gain, K: $k}
        connections: [i.y -> g.u]
    """))
    ld = diagram.load(str(main))
    assert ld.params["i"]["value"] == 48.0
    assert ld.params["g"]["K"] == 4  # the including file wins
    ld = diagram.load(str(main), overrides=["g.K=5", "motor.V=12"])
    assert ld.params["g"]["K"] == 5 and ld.params["i"]["value"] == 24.0
    res = ld.system.run()
    assert res.traces["g.y"].iloc[-1] == 120.0
    with pytest.raises(DiagramError, match=r"--set g.KK=1: block 'g' \(gain\): unknown "
                                           r"parameter 'KK'; did you mean 'K'"):
        diagram.load(str(main), overrides=["g.KK=1"])
    with pytest.raises(DiagramError, match="no block or parameter"):
        diagram.load(str(main), overrides=["nothing.here=1"])


def test_every_independent_problem_is_reported(tmp_path, capsys):
    from legcosim.runner.cli.commands import main

    p = tmp_path / "three.yaml"
    p.write_text(HEAD + "  x: {type: gian, K: 1}\n  y: {type: gain, KK: 1}\n"
                 "connections:\n  - c.y -> g.uu\n  - v.yy -> x.u\n  - c.y -> y.u\n")
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"{p}:6: block 'x': unknown block type 'gian'; did you mean 'gain'?",
        f"{p}:7: block 'y' (gain): unknown parameter 'KK'; did you mean 'K'? (known: K)",
        f"{p}:9: block 'g': unknown input port 'uu'; did you mean 'u'? (known: u)",
    ]  # v.yy -> x.u and c.y -> y.u name blocks already reported: not repeated


def test_a_duplicated_connection_names_the_first_one(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text(HEAD + "connections:\n  - c.y -> g.u\n  - c.y -> g.u\n")
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p))
    assert str(e.value) == (f"{p}:8: input 'g.u' has two drivers: 'c.y' and 'c.y' "
                            f"(first connected at {p}:7)")


def test_errors_are_capped(tmp_path):
    p = tmp_path / "many.yaml"
    p.write_text("simulation: {t_end: 1.0, step: 1.0e-3}\nblocks:\n" +
                 "".join(f"  b{i}: {{type: gian}}\n" for i in range(30)))
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p))
    lines = str(e.value).splitlines()  # the first MAX_ERRORS problems, in file order
    assert lines == [f"{p}:{3 + i}: block 'b{i}': unknown block type 'gian'; did you mean "
                     "'gain'?" for i in range(diagram.MAX_ERRORS)]
