"""The exported FMUs' parameters are the Python blocks' parameters: same names, defaults,
units, choices (an Enumeration with the choice words as items), booleans (Boolean) and
integers (Integer / Int32), read back from the built FMUs' model descriptions with fmpy.

The FMUs' variable tables are generated from the blocks' ``Param``/``Port`` declarations
(runner/fmu/make/gen.py, fmus/*/fmu.yaml); these tests check the built FMUs against the blocks, that
the generation follows a changed ``Param``, and that every variable has ONE unit that is
dimensionally right (pint). The C models (fmus/*/model.c) are a deliberate second
implementation of the blocks' equations, cross-checked trace for trace in
tests/test_fmu_plants.py.
"""
from __future__ import annotations

import math
from pathlib import Path

import fmpy
import pytest

from legcosim.blocks.base import Param
from legcosim.blocks.leg.motor import DCMotor
from legcosim.blocks.leg.plant import LegPlant
from legcosim.blocks.leg.trajectory import initial_state
from legcosim.runner.fmu.make import build as fmubuild, gen as fmugen

VERSIONS = (2, 3)
MOTORS = ("dc_motor", "dc_motor_wire", "dc_motor_voltage")
FMUS = [(n, DCMotor) for n in MOTORS] + [("leg_plant", LegPlant)]

# Python defaults of None and the FMU start value that stands for them (fmus/*/fmu.yaml)
STANDS_FOR_NONE = {
    ("dc_motor", "Jn"): 0.0, ("dc_motor", "Ktn"): 0.0,          # 0: use J / Kt
    ("leg_plant", "lc1"): -1.0, ("leg_plant", "lc2"): -1.0,     # -1: half the link length
    ("leg_plant", "qd0"): [0.0, 0.0],                           # at rest
    # q0: the Case1 start pose of the stance leg (the FMU's start cannot depend on `leg`)
    ("leg_plant", "q0"): list(initial_state(1, "stance")[0]),
}


# Python-only parameters: gear friction and efficiency (blocks/leg/motor.py, the thesis' future
# work) is modelled in the Python block only; its defaults switch it off, and with them the C
# twin equals the block (tests/test_fmu_plants.py)
PYTHON_ONLY = {("dc_motor", n) for n in ("gear_eff", "tau_c", "b_gear", "omega_c")}
# the choices each motor FMU offers: the unit of `ref` is a position or a voltage
MODES = {"dc_motor": ["position"], "dc_motor_wire": ["position"],
         "dc_motor_voltage": ["voltage"]}
# ... and the starts: the block's `start: motion` (its input v_ref) is Python-only
STARTS = {"dc_motor": ["x0", "reference"], "dc_motor_wire": ["x0", "reference"],
          "dc_motor_voltage": ["x0"]}


def _fmu_parameters(path):
    md = fmpy.read_model_description(path)
    out = {}
    for v in md.modelVariables:
        if v.causality != "parameter":
            continue
        name, _, idx = v.name.partition("[")
        out.setdefault(name, []).append(v)
    return md, out


def _start(v):
    if v.type == "Boolean":
        return v.start in ("true", "1", True)
    if v.type in ("Integer", "Int32", "Enumeration"):
        return int(v.start)
    return float(v.start)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name,cls", FMUS)
def test_fmu_parameters_equal_the_python_params(project_fmus, version, name, cls):
    md, fmu = _fmu_parameters(str(project_fmus[(name, version)]))
    block = cls.type_name
    py = {p.name: p for p in cls.param_specs()
          if p.name != "dt" and (block, p.name) not in PYTHON_ONLY}
    assert set(fmu) == set(py), (set(fmu) ^ set(py))
    units = {u.name: u for u in md.unitDefinitions}
    for pname, p in py.items():
        vs = fmu[pname]
        v = vs[0]
        if p.choices:   # a choice: an Enumeration whose items are words with their codes
            assert v.type == "Enumeration"
            items = {it.name: int(it.value) for it in v.declaredType.items}
            words = MODES[name] if pname == "mode" else \
                STARTS.get(name, list(p.choices)) if pname == "start" else list(p.choices)
            assert items == {w: p.choices.index(w) for w in words}
            start = next(w for w, k in items.items() if k == _start(v))
            assert start == (p.default if p.default in words else words[0])
            continue
        if p.kind == "bool":
            assert v.type == "Boolean" and _start(v) is p.default
            continue
        if p.kind == "int":
            assert v.type in ("Integer", "Int32") and _start(v) == p.default
            continue
        assert v.type in ("Real", "Float64"), pname
        starts = [_start(x) for x in vs]
        default = p.default
        if default is None:
            default = STANDS_FOR_NONE[(block, pname)]
        expect = list(default) if isinstance(default, (list, tuple)) else [default]
        assert starts == [float(x) for x in expect], pname
        # ONE unit: the Param's, or the variant's pick among its alternatives (m|rad)
        alternatives = p.unit.split("|") if p.unit else [""]
        assert all((x.unit or "") in alternatives for x in vs), (pname, v.unit, p.unit)
        if v.unit:  # a real unit definition: SI base-unit exponents
            assert units[v.unit].baseUnit is not None


@pytest.mark.parametrize("name", MOTORS)
def test_motor_units_are_one_per_variable_and_dimensionally_right(project_fmus, name):
    # With rad = 1 (SI), the block's relations must hold in the FMU's units: x = ratio*theta,
    # v = x', x0 ~ x, tau_ex = ratio*load is a motor torque like tau_hat, and ref is a
    # position (or the voltage V in mode voltage).
    import pint
    ureg = pint.UnitRegistry()
    md = fmpy.read_model_description(str(project_fmus[(name, 3)]))
    u = {v.name: ureg.Quantity(1.0, ureg.parse_units(v.unit or "dimensionless"))
         for v in md.modelVariables}
    assert all("|" not in (v.unit or "") for v in md.modelVariables)
    rad, s = ureg.Quantity(1.0, "rad"), ureg.Quantity(1.0, "s")
    same = lambda a, b: a.dimensionality == b.dimensionality  # noqa: E731
    assert same(u["x"], u["ratio"] * rad) and same(u["x0"], u["x"])
    assert same(u["v"], u["x"] / s)
    assert same(u["ratio"] * u["load"], u["tau_hat"])
    assert same(u["ref"], u["V"] if name == "dc_motor_voltage" else u["x"])
    # and the wire drive is linear, the joint drives rotary
    assert (u["x"].units == ureg.m) == (name == "dc_motor_wire")


def test_the_table_is_generated_from_the_params(monkeypatch):
    # change the block's Params: the generated FMU table follows (it is not a copy)
    src = fmubuild.FMUS_DIR / "dc_motor"
    params = tuple(Param("J", 2.5e-5, "kg m^2", "rotor inertia", check=p.check)
                   if p.name == "J" else p for p in DCMotor.params)
    monkeypatch.setattr(DCMotor, "params", params)
    table = fmugen.generate_table(src, "dc_motor_wire")
    by = {v["name"]: v for v in table["variables"]}
    assert by["J"]["start"] == 2.5e-5 and by["J"]["description"] == "rotor inertia, > 0"
    assert by["x"]["unit"] == "m" and by["load"]["unit"] == "N"
    assert by["b"]["min"] == 0.0                      # nonnegative -> min 0
    assert fmubuild.check_table(table, src / "fmu.yaml", "dc_motor")["modelName"] == \
        "dc_motor_wire"


def _spec(tmp_path, text):
    d = tmp_path / "m"
    d.mkdir(exist_ok=True)
    (d / "fmu.yaml").write_text(text)
    return d


@pytest.mark.parametrize("text,match", [
    ("block: dc_motr\n", r"unknown block type 'dc_motr'; did you mean 'dc_motor'"),
    ("block: leg_plant\n", r"'q0': the block's default is None"),
    ("block: dc_motor\npython_only: [gear_eff, tau_c, b_gear, omega_c]\n"
     "stand_ins: {Jn: {start: 0.0}, Ktn: {start: 0.0}}\n",
     r"unit 'm/rad\|rad/rad' lists alternatives"),
    ("block: dc_motor\nvariants: {a: {units: {m/rad|rad/rad: km/rad}}}\n"
     "python_only: [gear_eff, tau_c, b_gear, omega_c]\n"
     "stand_ins: {Jn: {start: 0.0}, Ktn: {start: 0.0}}\n", r"'km/rad' is not one of"),
    ("block: dc_motor\npython_only: [nope]\n", r"has no parameter 'nope'"),
    ("block: dc_motor\ncolour: red\n", r"unknown keys \['colour'\]"),
    ("block: dc_motor\nblock: leg_plant\n", r"fmu.yaml:2: duplicate key 'block'"),
])
def test_bad_fmu_yaml_is_one_clear_error(tmp_path, text, match):
    with pytest.raises(fmubuild.FMUBuildError, match=match):
        fmugen.generate_table(_spec(tmp_path, text))


@pytest.mark.parametrize("unit,match", [("m|rad", "one unit per variable"),
                                        ("blorps", "one unit per variable")])
def test_builder_refuses_a_variable_without_one_known_unit(tmp_path, unit, match):
    table = {"variables": [{"name": "y", "causality": "output", "unit": unit}]}
    with pytest.raises(fmubuild.FMUBuildError, match=match):
        fmubuild.check_table(table, Path("variables.json"), "m")


def test_unit_definitions_are_the_si_base_units(project_fmus):
    md = fmpy.read_model_description(str(project_fmus[("dc_motor", 3)]))
    base = {u.name: u.baseUnit for u in md.unitDefinitions}
    nm = base["N m/A"]
    assert (nm.kg, nm.m, nm.s, nm.A) == (1, 2, -2, -1)
    ohm = base["ohm"]
    assert (ohm.kg, ohm.m, ohm.s, ohm.A) == (1, 2, -3, -2)
    b = base["N m s/rad"]
    assert (b.kg, b.m, b.s, b.rad) == (1, 2, -1, -1)
    assert all(math.isclose(u.factor or 1.0, 1.0) for u in base.values())
    md = fmpy.read_model_description(str(project_fmus[("dc_motor_wire", 3)]))
    base = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert (base["m/rad"].m, base["m/rad"].rad) == (1, -1)
    assert (base["N"].kg, base["N"].m, base["N"].s) == (1, 1, -2)
