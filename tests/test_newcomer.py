"""What a new user met trying legcosim from an empty folder, each now one clear line or the
expected result: times with units, a shipped diagram named by its checkout path, ``--set``
errors that name the ``--set``, ``--set`` of an FMU parameter given in ``parameters:``,
shipped diagrams in a sweep file, an FMU's full description."""
from __future__ import annotations

import os

import numpy as np
import pytest

from legcosim.blocks.base import did_you_mean
from legcosim.runner.loader import diagram
from legcosim.runner.study import sweep
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError

MOTOR = """\
simulation: {t_end: %s, step: %s}
blocks:
  ref:  {type: step, t0: 5 ms, after: 0.2}
  load: {type: constant, value: -1.0}
  m:    {type: dc_motor, ratio: 0.03, sample_time: %s}
connections: [ref.y -> m.ref, load.y -> m.load]
"""


def test_simulation_times_with_units_give_the_same_run_bit_for_bit(tmp_path):
    plain, units = tmp_path / "plain.yaml", tmp_path / "units.yaml"
    plain.write_text(MOTOR % ("0.02", "1.0e-4", "2.0e-4"))
    units.write_text(MOTOR % ("20 ms", "100 us", "0.2 ms"))
    a, b = diagram.load(str(plain)), diagram.load(str(units))
    assert (b.t_end, b.step) == (a.t_end, a.step) == (0.02, 1e-4)
    ta, tb = a.system.run().traces, b.system.run().traces
    assert list(ta.columns) == list(tb.columns) and len(ta) == 201
    assert np.array_equal(ta.to_numpy(), tb.to_numpy())  # bit-identical
    assert ta["m.x"].iloc[-1] != 0.0  # the motor moved (on every other tick: sample_time)


def test_a_shipped_diagram_named_by_its_checkout_path_says_how_to_run_it(tmp_path, capsys,
                                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)  # an empty folder: there is no diagrams/ here
    assert main(["validate", "diagrams/case1_muscle.yaml"]) == 2
    assert capsys.readouterr().err == (
        "diagrams/case1_muscle.yaml: no such file; the shipped diagram 'case1_muscle' is found "
        "by its name alone: `legcosim run case1_muscle`\n")
    assert main(["validate", "case1_muscle"]) == 0


def test_a_wrong_set_names_the_set(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text(MOTOR % ("0.02", "1.0e-4", "2.0e-4"))
    for item, msg in [("mm.dob=false", "--set mm.dob=false: no block or parameter group 'mm'; "
                                       "did you mean 'm'?"),
                      ("m.dob", "--set m.dob: expected BLOCK.PARAM=VALUE (or GROUP.KEY=VALUE)"),
                      ("m.dob=[", "--set m.dob=[: cannot parse the value")]:
        with pytest.raises(DiagramError) as e:
            diagram.load(str(p), overrides=[item])
        assert str(e.value) == msg


def _lag_diagram(tmp_path, fmu, settings):
    """A constant 1 into the first-order lag FMU, the FMU's block written with ``settings``."""
    p = tmp_path / "lag.yaml"
    p.write_text(f"simulation: {{t_end: 0.2, step: 1.0e-3}}\nblocks:\n"
                 f"  u: {{type: constant, value: 1.0}}\n"
                 f"  f: {{type: fmu, path: {fmu}, {settings}}}\n"
                 f"connections: [u.y -> f.u]\n")
    return p


def test_did_you_mean_names_each_candidate_once():
    assert did_you_mean("ee", ["g", "e", "e", "substeps"], n=3) == "; did you mean 'e'?"


@pytest.mark.parametrize("version", (2, 3))
def test_set_changes_an_fmu_parameter_given_in_parameters(tmp_path, test_fmus, version):
    p = _lag_diagram(tmp_path, test_fmus[("lag", version)], "parameters: {tau: 0.05}")
    for tau, over in [(0.05, []), (0.02, ["f.tau=0.02"])]:
        ld = diagram.load(str(p), overrides=over)
        assert ld.params["f"]["parameters"] == {"tau": tau}
        df = ld.system.run().traces
        t = df["time"].to_numpy()
        # tau y' = u - y from y = 0, exact under the zero-order hold: y = 1 - exp(-t / tau)
        np.testing.assert_allclose(df["f.y"], 1 - np.exp(-t / tau), rtol=0, atol=1e-12)


def test_a_sweep_file_names_shipped_diagrams(tmp_path):
    s = tmp_path / "sweep.yaml"
    s.write_text("diagrams: [case1_conventional, 'legcosim:case1_muscle.yaml']\n"
                 "grid: {force.F: [40, 60]}\n")
    jobs, paths = sweep.load_sweep(str(s))
    assert [os.path.basename(p) for p in paths] == ["case1_conventional.yaml",
                                                     "case1_muscle.yaml"]
    assert all(os.path.isfile(p) for p in paths)
    assert [(j[2]["diagram"], j[2]["force.F"]) for j in jobs] == [
        ("case1_conventional", 40), ("case1_conventional", 60),
        ("legcosim:case1_muscle.yaml", 40), ("legcosim:case1_muscle.yaml", 60)]
    s.write_text("diagrams: [case1_conventionl]\n")
    with pytest.raises(DiagramError) as e:
        sweep.load_sweep(str(s))
    assert str(e.value).startswith(f"{s}:1: diagram 'case1_conventionl': no such file, nor a "
                                   "shipped diagram; did you mean 'case1_conventional'?")


def test_an_exported_fmu_carries_the_blocks_whole_first_sentence(tmp_path):
    from fmpy import read_model_description

    from legcosim.runner.fmu.export.writer import export_fmu

    out = export_fmu("dc_motor", str(tmp_path / "m.fmu"), {}, {})
    assert read_model_description(str(out)).description == (
        "DC motor with transmission, position PD + disturbance observer, current loop and "
        "voltage/current limits.")


def test_a_missing_fmu_of_ones_own_is_just_not_found(tmp_path):
    from legcosim.runner.fmu.make.build import FMUS_DIR

    p = tmp_path / "f.yaml"
    for path, hint in [(tmp_path / "Ball.fmu", False),
                       (FMUS_DIR / "build" / "no_such_fmi2.fmu", True)]:
        p.write_text(f"simulation: {{t_end: 1.0, step: 0.1}}\nblocks:\n"
                     f"  f: {{type: fmu, path: {path}}}\n")
        with pytest.raises(DiagramError) as e:
            diagram.load(str(p))
        msg = f"{p}:3: block 'f' (fmu): FMU file '{path}' not found"
        assert str(e.value).startswith(msg) and ("legcosim build-fmus" in str(e.value)) == hint
        assert hint or str(e.value) == msg


def test_an_expression_that_fails_on_a_set_value_names_the_set(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("params:\n  gear: {N: 34.2}\nsimulation: {t_end: 0.01, step: 1.0e-3}\n"
                 "blocks:\n  k: {type: constant, value: '= 1 / gear.N'}\n")
    assert diagram.load(str(p), overrides=["gear.N=50"]).params["k"]["value"] == 1 / 50
    hint = (" (a unit in params is converted where a block takes its group with from:; "
            "elsewhere write a plain number)")
    for value, why, more in [("3kg", "arithmetic on a non-number ('3kg')", hint),
                             ("0", "division by zero", "")]:
        with pytest.raises(DiagramError) as e:
            diagram.load(str(p), overrides=[f"gear.N={value}"])
        assert str(e.value) == (f"{p}:5: block 'k': parameter 'value': {why} "
                                f"(it reads --set gear.N={value}){more}")
    p.write_text(p.read_text().replace("gear.N'", "gear.M'"))
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p))
    assert str(e.value).endswith("unknown parameter 'gear.M'; did you mean 'gear.N'?")


def test_the_diagram_list_says_what_each_is_in_one_line():
    from legcosim.runner.loader import includes

    desc = {n: d for n, _, d in includes.shipped()}
    # a first sentence past 160 characters ends at its first colon outside parentheses
    assert desc["case1_muscle_cocontraction"] == (
        "Case1, muscle actuation, with co-contraction of the stance leg's antagonistic wires "
        "(the thesis' future work, stiffness control)")
    assert desc["case1_mono_only"].endswith("e5 in the stance leg (Sec. 4.3.2)")
    assert "build them with `legcosim build-fmus`" in desc["case1_muscle_fmu"]  # kept: in ()
    assert desc["case1_muscle"].endswith("each wire wound by its own DC motor")  # short: whole


def test_command_line_slips_name_the_option(tmp_path, capsys):
    p = tmp_path / "m.yaml"
    p.write_text(MOTOR % ("0.02", "1.0e-4", "2.0e-4"))
    for argv, line in [
            (["run", str(p), "--t-end", "0.02005", "-q"], "--t-end 0.02005: simulation.t_end "
             "0.02005 s is not an integer multiple of the step 0.0001 s"),
            (["run", str(p), "--step", "0", "-q"],
             "--step 0.0: simulation.step must be a positive number, got 0.0"),
            (["threshold", str(p), "--param", "load.valu", "--lo", "0", "--hi", "1"],
             "--param load.valu: block 'load' (constant): unknown parameter 'valu'; did you "
             "mean 'value'? (known: value)")]:
        assert main(argv) == 2
        assert capsys.readouterr().err == line + "\n"


def test_plotting_a_folder_of_runs_names_one_of_them(tmp_path, capsys):
    p = tmp_path / "m.yaml"
    p.write_text(MOTOR % ("0.02", "1.0e-4", "2.0e-4"))
    runs = tmp_path / "runs"
    for name in ("a", "b"):
        assert main(["run", str(p), "--out", str(runs / name), "-q"]) == 0
    assert main(["plot", str(runs), "--signals", "m.x", "-o", str(tmp_path / "x.png")]) == 2
    assert capsys.readouterr().err == (f"{runs}: no traces.csv or traces.parquet in this "
                                       f"folder; it holds runs: name one, {runs / 'a'} "
                                       "(or 1 more)\n")


def test_compare_prints_each_signals_unit(tmp_path, capsys):
    p = tmp_path / "m.yaml"
    p.write_text(MOTOR % ("0.02", "1.0e-4", "2.0e-4"))
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    assert main(["run", str(p), "--out", a, "-q"]) == 0
    assert main(["run", str(p), "--out", b, "-q", "--set", "m.wp=100"]) == 0
    assert main(["compare", a, b, "--all"]) == 1
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()}
    assert rows["signal"][:4] == ["signal", "passed", "max_abs", "unit"]
    assert rows["m.i"][3] == "A" and rows["m.V"][3] == "V" and rows["ref.y"][3] == "-"


@pytest.mark.parametrize("version", (2, 3))
def test_an_fmu_parameter_takes_a_unit_the_fmu_declares(tmp_path, test_fmus, version):
    p = _lag_diagram(tmp_path, test_fmus[("lag", version)], "tau: 50 ms")
    df = diagram.load(str(p)).system.run().traces
    t = df["time"].to_numpy()
    np.testing.assert_allclose(df["f.y"], 1 - np.exp(-t / 0.05), rtol=0, atol=1e-12)
    with pytest.raises(DiagramError) as e:
        diagram.load(str(p), overrides=["f.tau=50 kg"])
    vtype = "Float64" if version == 3 else "Real"
    assert str(e.value) == (f"--set f.tau=50 kg: block 'f' (fmu): parameter 'tau' ({vtype}) "
                            "cannot be set to '50 kg': the FMU's unit is s (kg is [mass]; s is "
                            "[time])")
    with pytest.raises(DiagramError, match=r"parameter 'y0' \(\w+\) cannot be set to '1 m': "
                                           "the FMU declares no unit for it"):
        diagram.load(str(p), overrides=["f.y0=1 m"])


def test_blocks_type_prints_the_whole_first_paragraph(capsys):
    # the header line is the summary; a first paragraph cut short there is printed whole
    # below the tables (product's equation lives in it)
    assert main(["blocks", "product"]) == 0
    out = capsys.readouterr().out
    assert "u_1^{e_1} * u_2^{e_2}" in out and out.startswith("product (function): ")


def test_kernel_blocks_called_directly_compute():
    # outside a diagram a kernel block runs on its declared widths: the bound monitor
    # records a deviation, a motor started at its reference gives its outputs from the state
    from legcosim.blocks.leg.motor import DCMotor
    from legcosim.blocks.monitor import BoundMonitor

    m = BoundMonitor("m", tol=0.1, stop=False)
    m.setup()
    m.outputs(1.0, 5.0, 0.0)
    assert m.worst == 5.0
    d = DCMotor("d", start="reference")
    d.setup()
    assert d.outputs(0.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
