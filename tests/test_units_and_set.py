"""Units through pint, and ``--set`` values read with the diagram files' number rules."""
from __future__ import annotations

import math
import os
import stat

import pytest

from legcosim.runner.loader import diagram
from legcosim.runner.core import units
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError

from ._texts import LAG_MONITOR

LAG = LAG_MONITOR % {"tol": 2.0}


@pytest.mark.parametrize("value, unit, declared, expected", [
    (3, "cm", "m", 0.03),
    (13.4, "g cm^2", "kg m^2", 13.4e-3 * 1e-4),
    (3000, "rpm", "rad/s", 3000 * 2 * math.pi / 60),
    (50, "Hz", "Hz", 50.0),
    (50, "Hz", "1/s", 50.0),
    (10, "deg", "rad", math.pi / 18),
    (0.08, "mH", "H", 8e-5),
    (24, "mN m/A", "N m/A", 0.024),
    (1, "µm", "m", 1e-6),
    (3, "cm", "m|rad", 0.03),
    (3, "deg", "m|rad", math.pi / 60),    # the first alternative of the same dimension
    (1, "kohm", "ohm", 1000.0),
])
def test_conversions(value, unit, declared, expected):
    assert units.convert(value, unit, declared) == pytest.approx(expected, rel=1e-12)


def test_angle_is_a_dimension():
    """An angular frequency is not a frequency: 50 Hz is 50 cycles/s, i.e. 2*pi*50 rad/s, so
    pint's default (radian dimensionless, 50 Hz -> 50 rad/s) would be off by 2*pi; refused."""
    assert units.convert(50, "revolution/s", "rad/s") == pytest.approx(2 * math.pi * 50, rel=1e-12)
    with pytest.raises(ValueError, match=r"Hz is 1 / \[time\]; rad/s is \[angle\] / \[time\]"):
        units.convert(50, "Hz", "rad/s")
    with pytest.raises(ValueError, match=r"\[angle\]"):
        units.convert(2, "N m", "N m/rad")


def test_wrong_dimension_and_unknown_unit():
    with pytest.raises(ValueError, match=r"s is \[time\]; m is \[length\]"):
        units.convert(3, "s", "m")
    with pytest.raises(ValueError, match="unknown unit 'parsec_x'"):
        units.convert(3, "parsec_x", "m")


@pytest.fixture
def muscle():
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.join(here, "diagrams", "case1_muscle.yaml")


def test_set_numbers_and_units_on_the_muscle_leg(muscle):
    ld = diagram.load(muscle, overrides=["muscle.K=1e5", "mus_st.r_j=3 cm", "force.F=6e1"])
    assert ld.params["mref_st"]["K"] == 1e5   # a YAML 1.2 float, not the string '1e5'
    assert ld.params["mus_st"]["r_j"] == pytest.approx(0.03)
    assert ld.params["force"]["F"] == 60.0


def test_unit_errors_name_the_parameter_and_where_the_value_came_from(muscle, tmp_path):
    with pytest.raises(DiagramError) as e:
        diagram.load(muscle, overrides=["mus_st.r_j=3 s"])
    assert str(e.value) == ("--set mus_st.r_j=3 s: block 'mus_st': parameter 'r_j' is in m; "
                            "'3 s' is not (s is [time]; m is [length])")
    # a named param set from the command line is blamed on the --set, not on thesis.yaml
    with pytest.raises(DiagramError, match=r"^--set muscle.K=3 s: params muscle.K: block '\w+' "
                       r"\(muscle_reference\) takes it as 'K' in N/m \(from: muscle\)"):
        diagram.load(muscle, overrides=["muscle.K=3 s"])
    p = tmp_path / "d.yaml"
    p.write_text(LAG.replace("type: step, after: 1.0", "type: step, after: 1.0, t0: 3 kg"))
    with pytest.raises(DiagramError, match=r"d.yaml:3: block 'u': parameter 't0' is in s; "
                                           r"'3 kg' is not \(kg is \[mass\]; s is \[time\]\)"):
        diagram.load(str(p))
    p.write_text(LAG.replace("type: step, after: 1.0", "type: step, after: 1.0, t0: 250 ms"))
    assert diagram.load(str(p)).params["u"]["t0"] == 0.25


def test_cli_usage_version_and_defaults(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: legcosim") and "compare" in err and "validate" in err
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("legcosim ")
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    out = capsys.readouterr().out
    assert "(default: 1e-06)" in out and "(default: 1e-09)" in out


def test_run_without_out_writes_a_new_run_folder_readable_as_usual(tmp_path, monkeypatch,
                                                                    capsys):
    p = tmp_path / "lag.yaml"
    p.write_text(LAG)
    monkeypatch.chdir(tmp_path)
    old = os.umask(0o022)
    try:
        assert main(["run", str(p)]) == 0
        assert main(["run", str(p)]) == 0
    finally:
        os.umask(old)
    out = capsys.readouterr().out.strip().splitlines()
    folders = sorted(os.listdir(tmp_path / "runs"))
    assert len(folders) == 2 and all(f.startswith("lag-") for f in folders)
    assert out[0].endswith(f"-> {os.path.join('runs', folders[0])}")
    mode = stat.S_IMODE(os.stat(tmp_path / "runs" / folders[0] / "run.json").st_mode)
    assert mode == 0o644
