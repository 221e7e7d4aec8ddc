"""An FMU exported by ``legcosim export-fmu`` runs outside Python (runner/fmu/export/binary.py), and
``--fmi 3`` exports through pythonfmu3 (runner/fmu/export/slave3.py):
a C master (tests/fmu_src/host/fmihost.c, compiled here against fmpy's FMI headers) that
dlopen()s the FMU's binary as fmusim does, in a process with an empty environment, steps the
dc_motor FMU and gives the Python block's own trajectory (1e-9); fmpy runs the same export
(tests/test_export_fmu.py).

pythonfmu 0.7's binary has a use-after-free at process exit (its library destructor
``finalizePythonInterpreter`` reads the interpreter state a C++ static destructor has freed
just before; valgrind shows it): a host process may abort with a glibc heap message *after*
its last FMI call (``freeInstance`` returned, every row printed). The test accepts that abort
only there.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from legcosim.blocks.leg.motor import DCMotor
from legcosim.runner.fmu.export.binary import libpython
from legcosim.runner.fmu.export.writer import export_fmu

HOST = Path(__file__).parent / "fmu_src" / "host" / "fmihost.c"


def python_motor(n, h, ref, load):
    blk = DCMotor("m", dt=h)
    blk.setup()
    rows = []
    for k in range(n + 1):
        rows.append(blk.outputs(k * h, ref, load))
        blk.update(k * h, ref, load)
    return np.array(rows, dtype=float)


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    import fmpy

    if shutil.which(os.environ.get("CC", "gcc")) is None:
        pytest.fail("no C compiler for the C master")
    out = tmp_path_factory.mktemp("host") / "fmihost"
    inc = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([os.environ.get("CC", "gcc"), "-std=c99", "-D_DEFAULT_SOURCE", "-O2",
                    "-I", str(inc), "-o", str(out), str(HOST), "-ldl"], check=True)
    return out


@pytest.mark.parametrize("fmi", (2, 3))
def test_an_exported_motor_runs_in_a_c_master_without_python(host, tmp_path, fmi):
    if libpython() is None:
        pytest.fail("this Python has no shared libpython: the export cannot link it")
    fmu = export_fmu("dc_motor", tmp_path / "m.fmu", fmi=fmi)
    d = tmp_path / "m"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ident = md.coSimulation.modelIdentifier
    plat = "linux64" if fmi == 2 else "x86_64-linux"
    binary = d / "binaries" / plat / f"{ident}.so"
    assert (binary.parent / f"libpythonfmu{fmi}-lcs.so").is_file()
    # FMI 2.0 passes the resources as a URI, FMI 3.0 as a path (ending in a separator)
    where = (d / "resources").as_uri() if fmi == 2 else str(d / "resources") + os.sep
    token = md.guid if fmi == 2 else md.instantiationToken
    n, h, ref, load = 300, 1e-4, 0.3, -0.02
    outs = ["x", "v", "i", "V", "tau_hat"]
    cmd = [str(host)] + (["-3"] if fmi == 3 else []) + [
        str(binary), token, where, repr(h), str(n), f"{vr['ref']}={ref!r}",
        f"{vr['load']}={load!r}", "--"] + [str(vr[o]) for o in outs]
    res = subprocess.run(cmd, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"},
                         timeout=300)
    assert "freed" in res.stderr.splitlines(), res.stderr[-2000:]
    if res.returncode != 0:  # pythonfmu's exit-time fault (see the module docstring)
        tail = res.stderr.split("freed\n", 1)[1]
        assert res.returncode == -6 and "corrupted" in tail, res.stderr[-2000:]
    got = np.array([[float(x) for x in line.split(",")] for line in res.stdout.splitlines()])
    want = python_motor(n, h, ref, load)
    assert got.shape == (n + 1, 1 + len(outs))
    assert np.array_equal(got[:, 0], np.arange(n + 1) * h)
    assert np.max(np.abs(got[:, 1:] - want)) <= 1e-9
    assert abs(want[-1, 0] - ref) < 0.05 * ref  # the motor did move to the reference


def test_an_fmi3_pythonfmu3_binary_loaded_first_does_not_stand_in_for_the_export(tmp_path):
    # pythonfmu3's binary has pythonfmu's soname; the export's binary depends on pythonfmu's
    # under a soname of its own, so a process that loaded pythonfmu3's first (an FMI 3.0
    # pythonfmu3 FMU) still runs the FMI 2.0 export: fmpy's result is the Python block's
    import sys

    import pythonfmu3

    lib3 = next((Path(pythonfmu3.__file__).parent / "resources" / "binaries").rglob("*.so"))
    fmu = export_fmu("dc_motor", tmp_path / "m.fmu")
    n, h, ref, load = 100, 1e-4, 0.3, -0.02
    code = (
        "import ctypes, sys, numpy as np, fmpy\n"
        f"ctypes.CDLL({str(lib3)!r})\n"
        "sig = np.array([(0.0, %r, %r), (1.0, %r, %r)], dtype=[('time', float), ('ref', float),"
        " ('load', float)])\n" % (ref, load, ref, load) +
        f"r = fmpy.simulate_fmu({str(fmu)!r}, stop_time={n * h!r}, step_size={h!r}, "
        f"output_interval={h!r}, input=sig, output=['x', 'v', 'i', 'V', 'tau_hat'])\n"
        "np.save(sys.argv[1], np.column_stack([r[c] for c in r.dtype.names[1:]]))\n")
    out = tmp_path / "r.npy"
    res = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True,
                         text=True, timeout=300)
    assert out.is_file(), res.stderr[-2000:]
    got = np.load(out)
    assert np.max(np.abs(got - python_motor(n, h, ref, load))) <= 1e-9


def test_an_fmi3_export_equals_the_python_block_in_fmpy_and_in_a_diagram(tmp_path):
    import fmpy
    from fmpy.validation import validate_fmu

    from legcosim.runner.api import python as pyapi

    fmu = export_fmu("dc_motor", tmp_path / "m3.fmu", fmi=3)
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    assert md.fmiVersion == "3.0" and md.modelName == "dc_motor"  # readable, not the hash
    assert md.coSimulation.modelIdentifier.endswith("_fmi3")
    n, h, ref, load = 200, 1e-4, 0.3, -0.02
    sig = np.array([(0.0, ref, load), (1.0, ref, load)],
                   dtype=[("time", float), ("ref", float), ("load", float)])
    outs = ["x", "v", "i", "V", "tau_hat"]
    res = fmpy.simulate_fmu(str(fmu), stop_time=n * h, step_size=h, output_interval=h,
                            input=sig, output=outs)
    want = python_motor(n, h, ref, load)
    assert np.max(np.abs(np.column_stack([res[c] for c in outs]) - want)) <= 1e-9
    d = tmp_path / "d.yaml"
    d.write_text(f"""
simulation: {{t_end: {n * h!r}, step: {h!r}}}
blocks:
  ref: {{type: constant, value: {ref!r}}}
  load: {{type: constant, value: {load!r}}}
  m: {{type: fmu, path: {fmu}}}
connections: [ref.y -> m.ref, load.y -> m.load]
log: [m.x, m.v, m.i, m.V, m.tau_hat]
""")
    tr = pyapi.run(str(d), engine="python").traces
    assert np.max(np.abs(tr[[f"m.{c}" for c in outs]].to_numpy() - want)) <= 1e-9
    assert abs(want[-1, 0] - ref) < 0.05 * ref


LEVER = '''from legcosim.blocks import Block, Kernel, KernelBlock, Param, Port


def lever_outputs(p, s, u, y, t):
    y[0] = u[0] / p[0]


class Lever(KernelBlock, Block):
    """A massless lever, F = tau / r."""

    type_name = "lever"
    kind = "function"
    in_ports = (Port("tau", 1, "N m", "torque at the pivot"),)
    out_ports = (Port("F", 1, "N", "force at the tip"),)
    params = (Param("r", 0.1, "m", "lever length"),)
    KERNEL = Kernel(outputs=lever_outputs)

    def pack(self):
        return [self.r], []
'''


@pytest.mark.parametrize("fmi", (2, 3))
def test_a_users_own_block_exports_from_its_file(tmp_path, fmi):
    # `legcosim export-fmu my_blocks.py:lever`: the file travels in the FMU's resources; the
    # FMU in a diagram gives the traces of the block itself (run from the user's file)
    from legcosim.runner.cli import commands as cli
    from legcosim.runner.api import python as pyapi

    src = tmp_path / "src"
    src.mkdir()
    (src / "my_blocks.py").write_text(LEVER)
    fmu = tmp_path / "lever.fmu"
    assert cli.main(["export-fmu", f"{src / 'my_blocks.py'}:lever", "--set", "r=0.05",
                     "--fmi", str(fmi), "-o", str(fmu)]) == 0
    with zipfile.ZipFile(fmu) as z:
        assert "resources/legcosim_blocks/my_blocks.py" in z.namelist()
    (src / "my_blocks.py").unlink()  # the FMU needs no copy of it outside
    (tmp_path / "my_blocks.py").write_text(LEVER)
    common = "simulation: {t_end: 0.5, step: 0.01}\nblocks:\n  r: {type: ramp, slope: 2.0}\n"
    (tmp_path / "py.yaml").write_text("python: [my_blocks.py]\n" + common +
                                      "  b: {type: lever, r: 0.05}\n"
                                      "connections: [r.y -> b.tau]\nlog: [b.F]\n")
    (tmp_path / "fmu.yaml").write_text(common + f"  b: {{type: fmu, path: {fmu}}}\n"
                                       "connections: [r.y -> b.tau]\nlog: [b.F]\n")
    a = pyapi.run(str(tmp_path / "py.yaml"), engine="python").traces["b.F"].to_numpy()
    b = pyapi.run(str(tmp_path / "fmu.yaml"), engine="python").traces["b.F"].to_numpy()
    assert np.max(np.abs(a - b)) <= 1e-12 and a[-1] == pytest.approx(2.0 * 0.5 / 0.05)
