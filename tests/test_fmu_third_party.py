"""The ``fmu`` block with FMUs made by other tools: pythonfmu (FMI 2.0) and pythonfmu3
(FMI 3.0), built here from the slaves in tests/fmu_src/pythonfmu. Each co-simulation FMU is
stepped by the block and by ``fmpy.simulate_fmu`` at the same communication step with the
same inputs and start values, and the outputs are compared (equal to 1e-12); what the block
cannot run (Clock variables, an FMU ``fmpy validate`` rejects) is
refused before the run with one line naming the reason."""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from legcosim.blocks.base import BlockError
from legcosim.runner.cli import commands as cli
from legcosim.runner.fmu import FMUBlock

from . import _fmusteps

SRC = Path(__file__).parent / "fmu_src" / "pythonfmu"
DT = 0.05


def _build(script: Path, out: Path, fmi3: bool) -> str:
    if fmi3:
        from pythonfmu3 import FmuBuilder
    else:
        from pythonfmu import FmuBuilder
    return str(FmuBuilder.build_FMU(script, dest=out))


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    pytest.importorskip("pythonfmu3")
    out = tmp_path_factory.mktemp("third_party")
    built = {"ball2": _build(SRC / "BallPy2.py", out, False),
             "tank3": _build(SRC / "Tank3.py", out, True),
             "me3": _build(SRC / "DahlquistME.py", out, True)}
    # the same ball with outputs of pythonfmu's default initial ("calculated") and no
    # InitialUnknowns: what pythonfmu writes unless told otherwise, and fmpy rejects
    bad = out / "bad"
    bad.mkdir()
    text = (SRC / "BallPy2.py").read_text().replace(", initial=Fmi2Initial.exact", "")
    (bad / "BallPy2.py").write_text(text)
    built["ball2_invalid"] = _build(bad / "BallPy2.py", bad, False)
    return built


def close(a, b) -> bool:
    """Equal to 1e-12 (relative beyond 1): fmpy's communication points are start + k dt,
    the block's t + dt; they differ by rounding."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(a - b) <= 1e-12 * np.maximum(1.0, np.abs(b))))


def step_block(blk, sig, names, n):
    """The block stepped n times with the table's inputs; the rows of outputs (n + 1
    samples, fewer if the FMU asked to stop) and the stop request."""
    return _fmusteps.step_block(
        blk, lambda k: [np.array(sig[nm][k], dtype=float) if np.ndim(sig[nm][k]) else
                        float(sig[nm][k]) for nm in names], n, DT)


def compare(rows, ref, outputs):
    assert len(rows) == len(ref)
    for row, r in zip(rows, ref):
        for i, name in enumerate(outputs):
            assert close(row[i], r[name]), (r["time"], name, row[i], r[name])


def ball_inputs(n):
    k = np.arange(n + 1)
    sig = np.zeros(n + 1, dtype=[("time", float), ("push", float), ("frozen", np.bool_)])
    sig["time"] = k * DT
    sig["push"] = np.where(k > 30, 5.0, 0.0)
    sig["frozen"] = (k >= 50) & (k < 53)
    return sig


def test_pythonfmu_fmi2_ball_equals_fmpy(fmus):
    n = 60
    sig = ball_inputs(n)
    start = {"e": 0.8, "substeps": 7, "label": "x", "h": 1.5}
    ref = fmpy.simulate_fmu(fmus["ball2"], step_size=DT, stop_time=n * DT, output_interval=DT,
                            start_values=start, input=sig)
    blk = FMUBlock("b", dt=DT, path=fmus["ball2"], **start)
    outs = [p.name for p in blk.out_ports]
    assert outs == ["h", "v", "bounces", "contact"]
    assert [p.name for p in blk.in_ports] == ["push", "frozen"]
    rows, stop = step_block(blk, sig, ["push", "frozen"], n)
    assert stop is None
    compare(rows, ref, outs)
    assert rows[0][0] == 1.5                  # the start value of an exact output was set
    assert rows[-1][2] >= 3                   # it bounced (Integer output on the wire)
    assert {r[3] for r in rows} == {0.0, 1.0}  # Boolean output as 0/1
    frozen = [rows[k][0] for k in (51, 52, 53)]
    assert frozen[0] == frozen[1] == frozen[2]  # the Boolean input froze the ball


def test_a_defect_fmpys_simulation_tolerates_is_a_warning_and_strict_refuses_it(fmus):
    # pythonfmu's BallPy2 with calculated outputs but no InitialUnknowns: fmpy validate
    # lists the defect, fmpy.simulate_fmu (validate=True) runs it; so does the block, with
    # one warning line, unless strict
    from legcosim.runner.fmu.errors import FMUWarning
    from legcosim.runner.fmu import description

    with pytest.raises(BlockError) as e:
        FMUBlock("b", dt=DT, path=fmus["ball2_invalid"], strict=True)
    msg = str(e.value)
    assert "\n" not in msg and "is not valid" in msg and "InitialUnknowns" in msg
    n = 40
    sig = ball_inputs(n)
    ref = fmpy.simulate_fmu(fmus["ball2_invalid"], step_size=DT, stop_time=n * DT,
                            output_interval=DT, input=sig)
    description._WARNED.clear()
    with pytest.warns(FMUWarning, match="InitialUnknowns") as w:
        blk = FMUBlock("b", dt=DT, path=fmus["ball2_invalid"])
    assert len(w) == 1 and "\n" not in str(w[0].message)
    rows, _ = step_block(blk, sig, ["push", "frozen"], n)
    compare(rows, ref, ["h", "v", "bounces", "contact"])


def tank_inputs(n):
    k = np.arange(n + 1)
    sig = np.zeros(n + 1, dtype=[("time", float), ("u", float, (3,)), ("offset", np.int64)])
    sig["time"] = k * DT
    sig["u"] = np.stack([0.5 + 0 * k, 1.0 + 0.01 * k, 1.5 - 0.02 * k], 1)
    sig["offset"] = k % 4
    return sig


def test_pythonfmu3_arrays_integers_and_stop_request_equal_fmpy(fmus):
    n = 60
    sig = tank_inputs(n)
    start = {"leak": 0.3, "label": "ab", "limit": 4.0}
    ref = fmpy.simulate_fmu(fmus["tank3"], step_size=DT, stop_time=n * DT, output_interval=DT,
                            start_values=start, input=sig)
    blk = FMUBlock("t", dt=DT, path=fmus["tank3"], **start)
    assert [(p.name, p.width) for p in blk.in_ports] == [("u", 3), ("offset", 1)]
    assert [(p.name, p.width) for p in blk.out_ports] == [("y", 3), ("steps", 1),
                                                          ("stamp", 1), ("full", 1)]
    rows, stop = step_block(blk, sig, ["u", "offset"], n)
    # the FMU asks to stop (terminateSimulation) after the step in which a tank passes the
    # limit; fmpy stops there too: the same samples, the last one kept
    assert stop is not None and "fmi3DoStep returned terminateSimulation = true" in str(stop)
    assert 10 < len(rows) < n + 1
    compare(rows, ref, ["y", "steps", "stamp", "full"])
    assert rows[-1][3] == 1.0 and max(rows[-1][0]) > 4.0 >= max(rows[-2][0])
    assert rows[-1][2] > 2**40  # a UInt64 beyond float32 and int32, exact on the wire


def test_pythonfmu3_stop_request_through_a_diagram(fmus, tmp_path):
    d = tmp_path / "tanks.yaml"
    d.write_text(f"""
simulation: {{t_end: 5.0, step: {DT}}}
blocks:
  u: {{type: constant, value: [0.5, 1.0, 1.5]}}
  shift: {{type: constant, value: 2}}
  tanks: {{type: fmu, path: {fmus['tank3']}, leak: 0.3, limit: 4.0}}
connections:
  - u.y -> tanks.u
  - shift.y -> tanks.offset
log: [tanks.steps, tanks.full]
""")
    rc = cli.main(["run", str(d), "--out", str(tmp_path / "r"), "--quiet"])
    assert rc == 0
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["status"] == "terminated" and meta["terminated_by"] == "tanks"
    # y_i(t) = (gain u_i / leak)(1 - e^{-leak t}) + e^{-leak t}; the largest (u = 1.5)
    # passes 4.0 at t* = ln((10 - 1) / (10 - 4)) / 0.3, in the step that ends at ceil(t*/DT)
    t_star = np.log((2 * 1.5 / 0.3 - 1.0) / (2 * 1.5 / 0.3 - 4.0)) / 0.3
    assert meta["terminated_at"] == pytest.approx(np.ceil(t_star / DT) * DT)


def test_a_model_exchange_only_fmu_runs_and_clock_fmus_are_refused_in_one_line(fmus,
                                                                                tmp_path):
    # pythonfmu3's model exchange Dahlquist x' = -x, x(0) = 1, integrated by the block
    # (runner/fmu/me.py): x(t) = e^-t at the master's points; RK4's error falls as h^4
    err = {}
    for solver, opts in (("cvode", {"rtol": 1e-10}), ("rk4", {}),
                         ("rk4/4", {"max_step": DT / 4})):
        blk = FMUBlock("m", dt=DT, path=fmus["me3"], solver=solver.split("/")[0], **opts)
        blk.setup()
        x = [blk.outputs(0.0)[0]]
        for k in range(40):
            blk.update(k * DT)
            x.append(blk.outputs((k + 1) * DT)[0])
        blk.close()
        err[solver] = np.max(np.abs(np.array(x) - np.exp(-DT * np.arange(41))))
    assert err["cvode"] <= 1e-8 and err["rk4"] <= 5e-8, err
    assert 200 <= err["rk4"] / err["rk4/4"] <= 300, err  # 4^4 = 256
    clocked = tmp_path / "clocked.fmu"
    with zipfile.ZipFile(clocked, "w") as z:
        z.writestr("modelDescription.xml", CLOCKED)
        z.writestr(f"binaries/{fmpy.platform_tuple}/clocked{fmpy.sharedLibraryExtension}", "")
    assert fmpy.validation.validate_fmu(str(clocked)) == []
    with pytest.raises(BlockError) as e:
        FMUBlock("c", dt=DT, path=str(clocked))
    msg = str(e.value)
    assert "\n" not in msg and "has Clock variables ('tick')" in msg and "Event Mode" in msg
    assert cli.main(["inspect", str(clocked)]) == 1  # inspect shows it, with the refusal


CLOCKED = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="clocked" instantiationToken="{1}">
  <CoSimulation modelIdentifier="clocked" hasEventMode="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Clock name="tick" valueReference="1" causality="input" intervalVariability="triggered"/>
    <Float64 name="y" valueReference="2" causality="output" variability="discrete" clocks="1"
      initial="exact" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
"""


def test_inspect_third_party_fmus(fmus, capsys):
    assert cli.main(["inspect", fmus["tank3"]]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "Tank3 (FMI 3.0)"  # no description: no dangling colon
    lines = {ln.split()[0]: ln for ln in out.split("  becomes\n", 1)[1].splitlines()}
    assert "Float64[3]" in lines["u"] and "input port 'u' (width 3)" in lines["u"]
    assert "exact on the wire up to 2^53" in lines["stamp"]
    assert "parameter" in lines["label"]
    assert cli.main(["inspect", fmus["me3"]]) == 0  # a Model Exchange FMU runs
    out = capsys.readouterr().out
    assert "REFUSED" not in out
    lines = {ln.split()[0]: ln for ln in out.split("  becomes\n", 1)[1].splitlines()}
    assert 'not settable: it has initial="calculated"' in lines["derx"]
    assert cli.main(["inspect", fmus["ball2_invalid"]]) == 0
    out = capsys.readouterr().out
    assert "runs it with a warning" in out and "InitialUnknowns" in out


def _container(lag: Path, out: Path) -> str:
    """An FMI 3.0 container FMU made by fmpy (its own prebuilt binary) holding two of our
    FMI 3.0 lag FMUs in series: u -> first -> second."""
    import uuid

    from fmpy import read_model_description
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import CoSimulation, ModelDescription, ModelVariable, Unknown

    inner = read_model_description(str(lag))
    v = {x.name: x for x in inner.modelVariables}
    first = Component(name="first", filename=Path(lag), modelDescription=inner)
    second = Component(name="second", filename=Path(lag), modelDescription=inner)
    md = ModelDescription()
    md.fmiVersion, md.modelName = "3.0", "twolags"
    md.description = "two first-order lags in series (fmpy container FMU)"
    md.instantiationToken = str(uuid.uuid4())
    md.coSimulation = CoSimulation(modelIdentifier="container_fmu")
    md.coSimulation.fixedInternalStepSize = 0.01  # the container steps its FMUs with it

    def var(name, vr, causality, start=None, variability="continuous"):
        x = ModelVariable(name=name, valueReference=vr, type="Float64", causality=causality,
                          variability=variability)
        x.start = start
        return x
    u, y1, y2 = var("u", 1, "input", "1"), var("y1", 2, "output"), var("y2", 3, "output")
    tau1 = var("tau1", 4, "parameter", "0.1", "fixed")
    tau2 = var("tau2", 5, "parameter", "0.3", "fixed")
    md.modelVariables += [var("time", 0, "independent"), u, y1, y2, tau1, tau2]
    md.outputs += [Unknown(variable=y1), Unknown(variable=y2)]
    md.initialUnknowns += [Unknown(variable=y1), Unknown(variable=y2)]
    cfg = Configuration(
        parallelDoStep=False, modelDescription=md, components=[first, second],
        connections=[Connection(startElement=first, startConnectors=[v["y"]],
                                endElement=second, endConnectors=[v["u"]])],
        variableMappings={u: [(first, v["u"])], y1: [(first, v["y"])],
                          y2: [(second, v["y"])], tau1: [(first, v["tau"])],
                          tau2: [(second, v["tau"])]})
    work = out / "container_work"
    work.mkdir()
    path = (out / "twolags.fmu").resolve()
    create_container_fmu(cfg, work, path)
    return str(path)


def test_fmpy_container_fmu_equals_fmpy_and_the_exact_lag(test_fmus, tmp_path):
    fmu = _container(test_fmus[("lag", 3)], tmp_path)
    assert fmpy.validation.validate_fmu(fmu) == []
    n, dt = 100, 0.01
    k = np.arange(n + 1)
    sig = np.zeros(n + 1, dtype=[("time", float), ("u", float)])
    sig["time"], sig["u"] = k * dt, np.where(k < 50, 1.0, -0.5)
    start = {"tau1": 0.05, "tau2": 0.2}
    ref = fmpy.simulate_fmu(fmu, step_size=dt, stop_time=n * dt, output_interval=dt,
                            start_values=start, input=sig)
    blk = FMUBlock("c", dt=dt, path=fmu, **start)
    blk.setup()
    rows = []
    try:
        for i in range(n + 1):
            rows.append(blk.outputs(i * dt, float(sig["u"][i])))
            if i < n:
                blk.update(i * dt, float(sig["u"][i]))
    finally:
        blk.close()
    assert len(rows) == len(ref)
    for row, r in zip(rows, ref):
        assert close(row[0], r["y1"]) and close(row[1], r["y2"]), (r["time"], row)
    # and y1 is the exact zero-order-hold lag of u (independent of fmpy)
    a, y = np.exp(-dt / 0.05), 0.0
    for i in range(n):
        y = a * y + (1.0 - a) * sig["u"][i]
        assert abs(rows[i + 1][0] - y) <= 1e-12
