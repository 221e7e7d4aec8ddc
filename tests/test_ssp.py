"""SSP both ways: `legcosim export-ssp` and `legcosim run X.ssp`.

Facts checked: the exported .ssd and .ssv pass the SSP schemas fmpy ships; fmpy's own SSP
master (Jacobi, every connection delayed by one communication step, connectors starting at 0)
reproduces the engine's traces of case1_conventional tick by tick with the exported FMUs'
substeps; at the diagram's own step, on a diagram of C FMUs none of which has direct
feedthrough, it equals the engine (fmpy's row k: the engine's tick k + 1) when it is given
the package's parameter set and every connected output starts at 0, and differs otherwise;
`legcosim run` of the package gives the diagram's traces back; what legcosim cannot
represent is refused in one line.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from legcosim.runner.api import library as api
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.fmu.export.ssp import export_ssp

ROOT = Path(__file__).resolve().parents[1]
C1 = str(ROOT / "diagrams" / "case1_conventional.yaml")
OVER = ["force.F=43", "force.t_on=0.002", "sim.log_step=1.0e-4"]
T_END = 0.005  # 50 ticks: fmpy's master is slow (every connector is one Python FMI call)


@pytest.fixture(scope="module")
def c1(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "c1.ssp"
    info = export_ssp(C1, out, overrides=OVER, t_end=T_END)
    return out, info


def test_ssd_and_ssv_pass_the_ssp_schemas(c1):
    from fmpy.ssp.ssd import read_ssd, read_ssv

    path, info = c1
    ssd = read_ssd(str(path), validate=True)
    names = [e.name for e in ssd.system.elements]
    assert {"ref", "plant_st", "m_st_ank", "alloc_st", "fail"} <= set(names)
    ps = read_ssv(str(path), resource="resources/parameters.ssv", validate=True)
    values = {p.name: p.value for p in ps.parameters}
    assert float(values["force.F"]) == 43.0
    assert int(values["m_st_ank.substeps"]) == info["substeps"] == info["depth"] + 1
    # four motors with equal parameters share one FMU file
    with zipfile.ZipFile(path) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
    assert len(fmus) == info["fmus"] < info["components"]


def _fmpy_name(col: str) -> str:
    m = re.match(r"^(.*)\[(\d+)\]$", col)
    return f"{m.group(1)}[{int(m.group(2)) + 1}]" if m else col


def test_fmpy_simulate_ssp_equals_the_engine(c1):
    from fmpy.ssp.simulation import simulate_ssp

    path, info = c1
    n = info["substeps"]
    res = simulate_ssp(str(path), stop_time=T_END, step_size=info["master_step"])
    _, run = api.run(C1, overrides=OVER, t_end=T_END)
    tr = run.traces
    ticks = len(tr)
    assert ticks == round(T_END / 1e-4) + 1
    rows = np.arange(ticks - 1) * n + (n - 2)  # the last tick has no complete group in fmpy
    compared = 0
    worst = 0.0
    for col in tr.columns:
        if col == "time":
            continue
        name = _fmpy_name(col)
        got = res[name][rows]
        want = tr[col].to_numpy()[: ticks - 1]
        worst = max(worst, float(np.max(np.abs(got - want))))
        compared += 1
    assert compared > 50
    assert worst <= 1e-12, worst
    assert np.ptp(tr["m_st_kne.i"].to_numpy()) > 0.1  # the force step moved the motors


def test_run_ssp_gives_the_diagram_traces_back(c1, tmp_path):
    path, _ = c1
    _, a = api.run(C1, overrides=OVER, t_end=T_END)
    _, b = api.run(str(path), t_end=T_END)
    assert a.status == b.status == "ok"
    assert list(a.traces.columns) == list(b.traces.columns)
    assert np.max(np.abs(a.traces.to_numpy() - b.traces.to_numpy())) <= 1e-12


def test_cli_export_ssp_and_run(tmp_path):
    out = tmp_path / "c1.ssp"
    cli = [sys.executable, "-m", "legcosim.runner.cli"]
    r = subprocess.run(cli + ["export-ssp", C1, "--t-end", "0.002", "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "step_size=" in r.stdout
    r = subprocess.run(cli + ["run", str(out), "--out", str(tmp_path / "run"), "-q"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run" / "traces.parquet").is_file()


def _edited(src: Path, dst: Path, edit) -> Path:
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = edit(data.decode()).encode()
            zo.writestr(item, data)
    return dst


def test_a_step_size_given_only_by_an_osp_annotation_runs_without_step(c1, tmp_path):
    # the Open Simulation Platform's tools write the master step as
    # <osp:FixedStepAlgorithm baseStepSize=.../> in a DefaultExperiment annotation
    path, info = c1
    h = info["master_step"]
    osp = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
           '<osp:Algorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
           f'<osp:FixedStepAlgorithm baseStepSize="{h!r}"/></osp:Algorithm>'
           '</ssc:Annotation></ssd:Annotations>')
    plain = _edited(path, tmp_path / "plain.ssp", lambda s: re.sub(
        r"<ssd:Annotations>.*?</ssd:Annotations>", "", s, flags=re.S))
    tagged = _edited(path, tmp_path / "osp.ssp", lambda s: re.sub(
        r"<ssd:Annotations>.*?</ssd:Annotations>", osp, s, flags=re.S))
    la, a = api.run(str(tagged), t_end=T_END)
    lb, b = api.run(str(plain), t_end=T_END, step=h)
    assert a.status == b.status == "ok" and la.step == lb.step == h
    assert np.array_equal(a.traces.to_numpy(), b.traces.to_numpy())
    assert len(a.traces) == round(T_END / h) + 1


@pytest.mark.parametrize("edit, words", [
    (lambda s: s.replace('endConnector="q_init[1]"/>', 'endConnector="q_init[1]">'
                         '<ssc:LinearTransformation factor="2.0"/></ssd:Connection>', 1),
     "which legcosim cannot represent"),
    (lambda s: re.sub(r"<ssd:Annotations>.*?</ssd:Annotations>", "", s, flags=re.S),
     "run it with --step S"),
    (lambda s: s.replace('<ssd:Component name="ref"', '<ssd:Component name="re f"', 1)
     .replace('startElement="ref"', 'startElement="re f"'), "is not a block name"),
    (lambda s: s.replace("<ssd:Elements>", "<ssd:Elementz>", 1), "not valid SSP 1.0"),
])
def test_unsupported_ssp_is_refused_in_one_line(c1, tmp_path, edit, words):
    bad = _edited(c1[0], tmp_path / "bad.ssp", edit)
    with pytest.raises(DiagramError) as e:
        api.run(str(bad), t_end=0.001)
    msg = str(e.value)
    assert words in msg and "\n" not in msg, msg
    assert msg.startswith(str(bad))


# -- a diagram of FMUs without direct feedthrough, at the diagram's own step ---------------
#
# fmpy's master (fmpy/ssp/simulation.py), per communication step from t_k: every component
# gets its inputs from the connectors, does doStep(t_k, h) and writes its outputs to its
# connectors; only then are the connections applied (end = start), and the row recorded is
# labelled t_k but holds the values after the step (t_k+1). The connectors start at 0.0, not
# at the initial outputs; the SSD's parameter bindings are not applied (only a parameter set
# passed in); only FMI 1.0/2.0 Co-Simulation FMUs run. So when no FMU's outputs depend on its
# inputs, its inputs at t_k are the outputs its drivers had at t_k, as in the engine, and
# fmpy's row k is the engine's tick k + 1 -- provided every connected output starts at 0.

NOFEED_FMUS = ("oscillator", "lag", "motor_elec", "motor_mech")
NOFEED_STEP, NOFEED_T_END = 1e-3, 0.05


@pytest.fixture(scope="module")
def nofeed_fmus(tmp_path_factory) -> dict:
    if shutil.which(os.environ.get("CC", "gcc")) is None:
        pytest.fail("no C compiler to build the test FMUs (set CC or install gcc)")
    from legcosim.runner.fmu.make import build as fmubuild

    out = tmp_path_factory.mktemp("nofeed")
    src = ROOT / "tests" / "fmu_src"
    return {n: str(fmubuild.build_fmu(src / n, out, 2, n)) for n in NOFEED_FMUS}


def _nofeed_diagram(tmp_path, fmus, x0) -> str:
    """An oscillator (x0, v0 = 1 m/s) and a lag in a loop, the lag driving the two halves of
    a DC motor split in two FMUs (tests/fmu_src: C FMUs, outputs of the states only)."""
    p = tmp_path / "nofeed.yaml"
    p.write_text(f"""
simulation: {{t_end: {NOFEED_T_END}, step: {NOFEED_STEP}}}
blocks:
  osc: {{type: fmu, path: {fmus['oscillator']}, x0: {x0}, v0: 1.0}}
  lag: {{type: fmu, path: {fmus['lag']}}}
  e: {{type: fmu, path: {fmus['motor_elec']}}}
  m: {{type: fmu, path: {fmus['motor_mech']}}}
connections:
  - lag.y -> osc.a
  - osc.x -> lag.u
  - lag.y -> e.v
  - m.omega -> e.w
  - e.tau -> m.tau
""")
    return str(p)


def _fmpy_vs_engine(path, tmp_path, with_parameters=True) -> tuple[float, object]:
    """The largest difference between fmpy's SSP master at the diagram's step and the
    engine (fmpy's row k against the engine's tick k + 1), and the engine's traces."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    ssp = tmp_path / "d.ssp"
    info = export_ssp(path, ssp)
    assert info["depth"] == 1 and info["step"] == NOFEED_STEP  # no feedthrough anywhere
    ps = read_ssv(str(ssp), resource="resources/parameters.ssv") if with_parameters else None
    res = simulate_ssp(str(ssp), stop_time=info["t_end"], step_size=info["step"],
                       parameter_set=ps)
    _, run = api.run(path)
    tr = run.traces
    n = min(len(res), len(tr) - 1)  # (fmpy's t += h may make one step more or less)
    assert n >= round(NOFEED_T_END / NOFEED_STEP) - 1
    assert np.allclose(res["time"][:n], tr["time"].to_numpy()[:n], rtol=0, atol=1e-12)
    worst = max(float(np.max(np.abs(res[c][:n] - tr[c].to_numpy()[1:n + 1])))
                for c in tr.columns if c != "time")
    return worst, tr


def test_fmpy_simulate_ssp_at_the_diagrams_step_equals_the_engine_without_feedthrough(
        nofeed_fmus, tmp_path):
    path = _nofeed_diagram(tmp_path, nofeed_fmus, x0=0.0)
    worst, tr = _fmpy_vs_engine(path, tmp_path)
    assert worst <= 1e-9, worst  # (0.0 here: the same FMU calls with the same values)
    assert np.ptp(tr["m.omega"].to_numpy()) > 1e-3 and np.ptp(tr["lag.y"].to_numpy()) > 1e-3
    # what it takes: fmpy applies no parameter binding of the package by itself ...
    assert _fmpy_vs_engine(path, tmp_path, with_parameters=False)[0] > 1e-3


def test_fmpy_simulate_ssp_differs_when_a_connected_output_does_not_start_at_0(
        nofeed_fmus, tmp_path):
    # ... and its connectors start at 0: the lag's first step sees u = 0, not x0 = 1
    worst, _ = _fmpy_vs_engine(_nofeed_diagram(tmp_path, nofeed_fmus, x0=1.0), tmp_path)
    assert worst > 1e-4
