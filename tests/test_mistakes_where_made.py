"""Mistakes are caught where they are made: a unit in a params group is converted at the
user's line (and a wrong one reported there), a typo in an own block's unit at the class's
line when it is loaded, a YAML error at the line that opened it; every unit in run.json is
one unit, or a list of one per element, never ``a|b``."""
from __future__ import annotations

import json

import pytest

from legcosim.runner.loader import diagram
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError


def _load(tmp_path, text, name="mine.yaml", **files):
    for f, t in files.items():
        (tmp_path / f).write_text(t)
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_a_unit_in_a_params_group_is_converted_where_it_is_written(tmp_path):
    p = _load(tmp_path, "include: [legcosim:case1_muscle.yaml]\nparams:\n  motor: {i_max: 6 A}\n")
    ld, base = diagram.load(p), diagram.load("case1_muscle")
    assert ld.params["m_e4"]["i_max"] == 6.0 and base.params["m_e4"]["i_max"] == 5.0
    # T_max = Kt i_max N r_j / r_p reads the converted number: 6/5 of the shipped one
    assert ld.params["alloc_st"]["T_max"][0] == pytest.approx(
        base.params["alloc_st"]["T_max"][0] * 6 / 5, rel=1e-12)
    mA = _load(tmp_path, "include: [legcosim:case1_muscle.yaml]\nparams:\n  motor: {i_max: "
               "6000 mA}\n", "ma.yaml")
    assert diagram.load(mA).params["m_st_e1"]["i_max"] == pytest.approx(6.0)
    assert diagram.load("case1_muscle", overrides=["motor.i_max=5.5 A"]) \
        .params["m_f4"]["i_max"] == 5.5


def test_a_wrong_unit_in_params_is_reported_at_the_users_line(tmp_path, capsys):
    p = _load(tmp_path, "include: [legcosim:case1_muscle.yaml]\nparams:\n  motor:\n"
              "    i_max: 6 V\n")
    with pytest.raises(DiagramError) as e:
        diagram.load(p)
    assert str(e.value) == (
        f"{p}:4: params motor.i_max: block 'm_e4' (dc_motor) takes it as 'i_max' in A "
        "(from: motor); '6 V' is not (V is [mass] * [length] ** 2 / [time] ** 3 / "
        "[current]; A is [current])")
    # read through $limits.T_muscle by shipped parts: still the user's line, once per reader
    q = _load(tmp_path, "include: [legcosim:case1_muscle.yaml]\nparams:\n  limits:\n"
              "    T_muscle: 4 s\n", "q.yaml")
    capsys.readouterr()
    assert main(["validate", q]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"{q}:4: params limits.T_muscle: block 'alloc_st' reads it as "
                             "'T_max' in N m (legcosim:parts/muscle_stance.yaml:")
    assert all(line.startswith(f"{q}:4: ") for line in err) and len(err) == 2
    # a unit in a value no block takes with from:, used in arithmetic: it says where
    r = _load(tmp_path, "include: [legcosim:case1_muscle.yaml]\nparams:\n  mine: {k: 3 cm}\n"
              "blocks:\n  g: {type: gain, K: '= 2 * mine.k'}\nconnections: [hip.x -> g.u]\n",
              "r.yaml")
    with pytest.raises(DiagramError, match=r"r.yaml:5: block 'g': parameter 'K': arithmetic "
                       r"on a non-number \('3 cm'\) \('mine.k' = '3 cm' at .*r.yaml:3: a unit "
                       "in params is converted where a block takes its group with from:"):
        diagram.load(r)


BLOCK = '''from legcosim.blocks import Block, Kernel, KernelBlock, Param, Port


def lever_outputs(p, s, u, y, t):
    y[0] = u[0] / p[0]


class Lever(KernelBlock, Block):
    """A lever."""

    type_name = "lever"
    kind = "function"
    in_ports = (Port("tau", 1, "N m", "torque at the pivot"),)
    out_ports = (Port("F", 1, "N.mmm", "force at the tip"),)
    params = (Param("r", 0.1, "meterz", "lever length"),)
    KERNEL = Kernel(outputs=lever_outputs)

    def pack(self):
        return [self.r], []
'''


def test_an_own_blocks_unit_is_checked_when_it_is_loaded(tmp_path, capsys, monkeypatch):
    p = _load(tmp_path, "simulation: {t_end: 0.1, step: 1.0e-3}\npython: [my_blocks.py]\n"
              "blocks:\n  c: {type: constant, value: 1.0}\n  lev: {type: lever}\n"
              "connections: [c.y -> lev.tau]\n", **{"my_blocks.py": BLOCK})
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert main(["validate", p]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "my_blocks.py:14: block type 'lever': output port 'F' has the unit 'N.mmm', which "
        "pint does not know ('N.mmm')",
        "my_blocks.py:15: block type 'lever': parameter 'r' has the unit 'meterz', which "
        "pint does not know ('meterz')"]


@pytest.mark.parametrize("text, line, words", [
    ("blocks:\n  u: {type: step, t0: 0.1\n  lag: {type: gain}\n", 2, "'{...}' not closed"),
    ("blocks:\n  u: {type: step, t0: \"0.1}\n  lag: {type: gain}\n\n", 2,
     "a quoted text not closed"),
    ("blocks:\n  u: {type: step}\nconnections:\n  - u.y -> lag.u\n  x\n", 5,
     "neither 'key: value' nor '- item'"),
    ("blocks:\n  u: {type: step}\n   lag: {type: gain}\n", 3, "indented more or less"),
    ("blocks:\n  u: {type: step, K: [1, 2}\n", 2, "'[...]' not closed"),
])
def test_yaml_errors_name_the_line_of_the_mistake(tmp_path, text, line, words):
    p = _load(tmp_path, text)
    with pytest.raises(DiagramError) as e:
        diagram.load(p)
    assert e.value.line == line and words in str(e.value), str(e.value)


@pytest.mark.parametrize("name", ["case1_muscle", "case1_conventional", "case2_muscle"])
def test_units_of_the_leg_diagrams_are_resolved_per_port(name):
    u = diagram.load(name).units
    assert not [k for k, v in u.items() if "|" in json.dumps(v)]
    wire = name != "case1_conventional"
    m = "m_e4" if wire else "m_st_ank"
    # a motor's x/v take the unit of what drives its ref: a wire length, or a joint angle
    assert (u[f"{m}.x"], u[f"{m}.v"]) == (("m", "m/s") if wire else ("rad", "rad/s"))
    assert u["mx_st.y"] == ("m" if wire else "rad")  # a mux of them: theirs
    assert u["tau_st.y"] == "N m" and u["hip.p"] == "m"  # a sum of torques


def test_a_mux_of_different_units_is_a_list(tmp_path):
    p = _load(tmp_path, "simulation: {t_end: 0.1, step: 1.0e-3}\nblocks:\n"
              "  c: {type: clock}\n  k: {type: constant, value: 1.0}\n"
              "  mx: {type: mux, n: 2}\n  dm: {type: demux, widths: [1, 1]}\n"
              "connections: [c.t -> mx.u1, k.y -> mx.u2, mx.y -> dm.u]\n")
    u = diagram.load(p).units
    assert u["mx.y"] == ["s", ""] and u["dm.y1"] == "s" and "dm.y2" not in u
    from legcosim.runner.loader.portunits import column_unit

    assert column_unit(u, "mx.y[0]") == "s" and column_unit(u, "mx.y[1]") == ""
    assert column_unit({"m.x": "m|rad"}, "m.x") == ""  # an old run.json's alternatives


def test_the_run_takes_6_A_and_q_prints_only_the_folder(tmp_path, capsys):
    p = _load(tmp_path, "include: [legcosim:case1_muscle.yaml]\nparams:\n  motor: {i_max: 6 A}\n")
    out = str(tmp_path / "r")
    capsys.readouterr()
    assert main(["run", p, "--t-end", "0.01", "--engine", "python", "--out", out, "-q"]) == 0
    assert capsys.readouterr().out == out + "\n"
    meta = json.load(open(tmp_path / "r" / "run.json"))
    assert meta["parameters"]["m_e4"]["i_max"] == 6.0
    assert meta["units"]["m_e4.x"] == "m" and not any("|" in json.dumps(v) for v in
                                                      meta["units"].values())


def test_every_installed_blocks_units_are_known_to_pint():
    from legcosim.blocks import registry
    from legcosim.runner.core import units

    assert [e for cls in registry().values() for e in units.declared_errors(cls)] == []
