"""The exported FMUs' parameters are the Python blocks' parameters: same names, defaults,
units, choices (an Enumeration with the choice words as items), booleans (Boolean) and
integers (Integer / Int32), read back from the built FMUs' model descriptions with fmpy.

The C models (fmus/*/model.c) are a deliberate second implementation of the blocks'
equations, cross-checked trace for trace in tests/test_fmu_plants.py; this test keeps their
interfaces (fmus/*/variables.json) equal to the blocks' ``Param`` declarations.
"""
from __future__ import annotations

import math

import fmpy
import pytest

from legcosim.blocks.leg.motor import DCMotor
from legcosim.blocks.leg.plant import LegPlant
from legcosim.blocks.leg.trajectory import initial_state

VERSIONS = (2, 3)

# Python defaults of None and the FMU start value that stands for them (fmus/README.md)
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
@pytest.mark.parametrize("name,cls", [("dc_motor", DCMotor), ("leg_plant", LegPlant)])
def test_fmu_parameters_equal_the_python_params(project_fmus, version, name, cls):
    md, fmu = _fmu_parameters(str(project_fmus[(name, version)]))
    py = {p.name: p for p in cls.param_specs()
          if p.name != "dt" and (name, p.name) not in PYTHON_ONLY}
    assert set(fmu) == set(py), (set(fmu) ^ set(py))
    units = {u.name: u for u in md.unitDefinitions}
    for pname, p in py.items():
        vs = fmu[pname]
        v = vs[0]
        if p.choices:   # a choice: an Enumeration whose items are the words, in order
            assert v.type == "Enumeration"
            items = [it.name for it in v.declaredType.items]
            assert items == list(p.choices)
            assert items[_start(v)] == p.default
            assert [int(it.value) for it in v.declaredType.items] == list(range(len(items)))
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
            default = STANDS_FOR_NONE[(name, pname)]
        expect = list(default) if isinstance(default, (list, tuple)) else [default]
        assert starts == [float(x) for x in expect], pname
        # the unit: the Param's, or none where the Param allows alternatives (m|rad)
        unit = v.unit or ""
        assert unit == ("" if "|" in p.unit else p.unit), pname
        if unit:  # a real unit definition: SI base-unit exponents
            assert units[unit].baseUnit is not None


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
