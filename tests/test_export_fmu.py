"""`legcosim export-fmu`: a Python block as an FMI 2.0 co-simulation FMU (pythonfmu).

Facts checked: the FMUs pass fmpy's validation; in fmpy.simulate_fmu the motor FMU gives the
Python block's own discrete trajectory; a diagram whose four DC motors are exported FMUs gives
the traces of the all-Python diagram; two exports of one block type with different parameters
live side by side in one process (pythonfmu shares a class between scripts of one name).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from legcosim.blocks.leg.motor import DCMotor
from legcosim.runner.api import library as api
from legcosim.runner.fmu.export.writer import ExportError, export_fmu

ROOT = Path(__file__).resolve().parents[1]
LEGCOSIM = [sys.executable, "-m", "legcosim.runner.cli"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("exported")
    return {
        "motor": export_fmu("dc_motor", d / "m.fmu"),
        "motor_ref": export_fmu("dc_motor", d / "mref.fmu", {"start": "reference"}),
        "motor_J": export_fmu("dc_motor", d / "mJ.fmu", {"J": 2.5e-5}),
        "alloc": export_fmu("allocation", d / "a.fmu", {"config": "mono_bi"}),
        "alloc_st": export_fmu("allocation", d / "ast.fmu", {"config": "mono_bi",
                                                              "hip_pair": True}),
        "alloc_sw": export_fmu("allocation", d / "asw.fmu", {"config": "mono_bi",
                                                              "leg": "swing"}),
    }


def test_exported_fmus_pass_fmpy_validation(fmus):
    from fmpy.validation import validate_fmu

    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path


def test_cli_export_and_validate(tmp_path):
    out = subprocess.run(LEGCOSIM + ["export-fmu", "dc_motor", "-o", str(tmp_path / "m.fmu")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    val = subprocess.run([sys.executable, "-c", "import sys; from fmpy.cli import main; sys.argv[0] = 'fmpy'; sys.exit(main())", "validate",
                          str(tmp_path / "m.fmu")], capture_output=True, text=True)
    assert val.returncode == 0 and "No problems found" in val.stdout, val.stdout + val.stderr


@pytest.mark.parametrize("args, words", [
    (["dc_motr"], ["unknown block type 'dc_motr'", "did you mean 'dc_motor'"]),
    (["dc_motor", "--set", "Jx=1"], ["no parameter 'Jx'", "did you mean 'J'"]),
    (["dc_motor", "--set", "J=abc"], ["parameter 'J' must be a number"]),
    (["dc_motor", "--set", "J"], ["expected NAME=VALUE"]),
    (["gain", "--set", "K=2", "--width", "v=2"], ["--width v: block type 'gain' has no input 'v'"]),
    (["gain", "--set", "K=2", "--width", "u=0"], ["--width 'u=0'"]),
])
def test_cli_bad_input_is_one_line(tmp_path, args, words):
    out = subprocess.run(LEGCOSIM + ["export-fmu", *args, "-o", str(tmp_path / "x.fmu")],
                         capture_output=True, text=True)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert not (tmp_path / "x.fmu").exists()


def _python_motor(n, ref, load, **values):
    blk = DCMotor("m", dt=1e-4, **values)
    blk.setup()
    rows = []
    for k in range(n + 1):
        t = k * 1e-4
        rows.append(blk.outputs(t, ref, load))
        blk.update(t, ref, load)
    return np.array(rows)


@pytest.mark.parametrize("key, values", [("motor", {}), ("motor_J", {"J": 2.5e-5})])
def test_motor_fmu_in_fmpy_equals_python_block(fmus, key, values):
    import fmpy

    n, ref, load = 200, 0.3, -0.02
    sig = np.array([(0.0, ref, load), (1.0, ref, load)],
                   dtype=[("time", float), ("ref", float), ("load", float)])
    res = fmpy.simulate_fmu(str(fmus[key]), stop_time=n * 1e-4, step_size=1e-4,
                            output_interval=1e-4, input=sig,
                            output=["x", "v", "i", "V", "tau_hat"])
    got = np.column_stack([res[c] for c in ("x", "v", "i", "V", "tau_hat")])
    want = _python_motor(n, ref, load, **values)
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-12
    assert abs(want[-1, 0] - ref) < 0.05 * ref  # the position loop did move to the reference


def _diagram_copy(tmp_path: Path) -> Path:
    d = tmp_path / "diagrams"
    shutil.copytree(ROOT / "diagrams", d, ignore=shutil.ignore_patterns("__pycache__"))
    return d


def _python_equals_exported(d: Path, python: str, exported: str, over, t_end: float):
    """The diagram ``python`` and ``exported`` (the same with exported FMUs) run to ``t_end``:
    both ok, the same columns and rows, traces equal to 1e-12; returns the Python run's."""
    _, py = api.run(str(d / python), overrides=over, t_end=t_end)
    _, fm = api.run(str(d / exported), overrides=over, t_end=t_end)
    assert py.status == fm.status == "ok"
    a, b = py.traces, fm.traces
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    assert np.max(np.abs(a.to_numpy() - b.to_numpy())) <= 1e-12
    return a


def test_case1_conventional_with_exported_motor_fmus_equals_python(fmus, tmp_path):
    d = _diagram_copy(tmp_path)
    shutil.copy(fmus["motor_ref"], d / "mref.fmu")
    lines = ["include: [case1_conventional.yaml]", "blocks:"]
    for m in ("m_st_ank", "m_st_kne", "m_sw_hip", "m_sw_kne"):
        lines.append(f"  {m}: {{type: fmu, path: mref.fmu, from: motor, ratio: $ratio.conv}}")
    (d / "c1_exported.yaml").write_text("\n".join(lines) + "\n")
    a = _python_equals_exported(d, "case1_conventional.yaml", "c1_exported.yaml",
                                ["force.F=43", "force.t_on=0.02"], 0.08)
    assert len(a) == 81
    # the motors did work against the force step (the comparison is not of constants)
    assert np.ptp(a["m_st_kne.i"].to_numpy()) > 0.1


def test_case1_muscle_with_exported_allocation_fmus_equals_python(fmus, tmp_path):
    """Allocation is a function block: its FMU declares direct feedthrough and the `fmu`
    block reads its outputs at the same instant as its inputs."""
    d = _diagram_copy(tmp_path)
    shutil.copy(fmus["alloc_st"], d / "ast.fmu")
    shutil.copy(fmus["alloc_sw"], d / "asw.fmu")
    T = "$limits.T_muscle"
    (d / "c1m_exported.yaml").write_text(
        "include: [case1_muscle.yaml]\nblocks:\n"
        f"  alloc_st: {{type: fmu, path: ast.fmu, T_max: [{T}, {T}, {T}, {T}, {T}]}}\n"
        f"  alloc_sw: {{type: fmu, path: asw.fmu, T_max: [{T}, {T}, {T}]}}\n")
    from legcosim.runner.loader import diagram

    loaded = diagram.load(str(d / "c1m_exported.yaml"))
    assert loaded.system.blocks["alloc_st"].kind == "function"
    a = _python_equals_exported(d, "case1_muscle.yaml", "c1m_exported.yaml",
                                ["force.F=40", "force.t_on=0.02"], 0.06)
    assert np.ptp(a["alloc_st.T[1]"].to_numpy()) > 0.0  # the allocation's output moved


def test_required_parameter_not_set_fails_with_its_name(fmus):
    from legcosim.blocks.base import BlockError
    from legcosim.runner.fmu import FMUBlock

    # pythonfmu passes an FMU's messages (even errors) only with logging on
    blk = FMUBlock("alloc", dt=1e-4, path=str(fmus["alloc"]), logging=True)
    blk.in_widths, blk.out_widths = [2], [3]
    with pytest.raises(BlockError) as e:
        blk.setup()
        blk.outputs(0.0, np.zeros(2))
    blk.close()
    assert "T_max" in str(e.value)


def test_required_vector_parameter_length_from_the_config(tmp_path):
    from fmpy import read_model_description

    p = export_fmu("allocation", tmp_path / "c.fmu", {"config": "conventional"})
    names = [v.name for v in read_model_description(str(p)).modelVariables]
    assert "T_max[2]" in names and "T_max[3]" not in names and "T[2]" in names


def test_inherited_width_from_the_command_line(tmp_path):
    from fmpy import read_model_description

    p = export_fmu("gain", tmp_path / "g.fmu", {"K": 2.0}, {"u": 3})
    names = [v.name for v in read_model_description(str(p)).modelVariables]
    assert [n for n in names if n.startswith(("u", "y"))] == \
        ["u[1]", "u[2]", "u[3]", "y[1]", "y[2]", "y[3]"]


def test_exporting_an_fmu_block_is_refused(tmp_path):
    with pytest.raises(ExportError, match="FMU already"):
        export_fmu("fmu", tmp_path / "x.fmu")


def test_reading_outputs_leaves_the_exported_block_as_it_was(fmus):
    """A getter computes the outputs from the block's state and gives back what they change:
    the motor that starts on its reference shows x = ref(0) for each reference set before the
    first doStep (a read latches none), and reading every output twice a step leaves the
    trajectory of the Python block started on the last one."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(fmus["motor_ref"])
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr[n] for n in ("x", "v", "i", "V", "tau_hat")]
    folder = extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="m")
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for ref in (0.3, 0.5):
            fmu.setReal([vr["ref"], vr["load"]], [ref, -0.02])
            x0 = _python_motor(0, ref, -0.02, start="reference")[0, 0]
            assert fmu.getReal([vr["x"]]) == [x0] and abs(x0 - ref) < 1e-15
        rows = []
        for k in range(40):
            rows.append(fmu.getReal(outs))
            assert fmu.getReal(outs) == rows[-1]
            fmu.doStep(currentCommunicationPoint=k * 1e-4, communicationStepSize=1e-4)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)
    want = _python_motor(39, 0.5, -0.02, start="reference")
    np.testing.assert_array_equal(np.array(rows), want)
    assert np.ptp(want[:, 2]) > 0.0  # the current moved: a trajectory, not a constant
