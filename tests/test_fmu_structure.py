"""FMUs as other tools ship them (issue 23): the ``fmu`` block reads ModelStructure as FMI
says, tolerates what fmpy's simulation tolerates, runs inputs no wire drives at their start
values, takes Modelica unit strings and typed inputs in direct feedthrough -- each checked
against fmpy (``simulate_fmu``, or a plain master loop over fmpy's FMU classes) or an
analytic fact. The test FMUs are built from tests/fmu_src (conftest ``test_fmus``):
``motor_elec`` / ``motor_mech`` (a DC motor split as a Modelica tool exports it), ``gain_nodeps``
(an output without ``dependencies``), ``ball`` / ``ball_noinit`` (the second without
InitialUnknowns), ``typed_ft`` (Int32 / Boolean feedthrough) and ``lag``."""
from __future__ import annotations

import warnings

import fmpy
import numpy as np
import pytest

from legcosim.runner.cli import commands as cli
from legcosim.runner.api import python as pyapi
from legcosim.runner.core import units
from legcosim.runner.core.errors import DiagramError
from legcosim.runner.fmu import FMUBlock, description
from legcosim.runner.fmu.errors import FMUNote, FMUWarning

V = (2, 3)


def write(tmp_path, text: str, name: str = "d.yaml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def run(path, engine="python", **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = pyapi.run(path, engine=engine, **kw)
    return r.traces, [x for x in w if issubclass(x.category, FMUWarning)]


class Slave:
    """One FMU driven by hand through fmpy's FMU2Slave / FMU3Slave: the plain master."""

    def __init__(self, path, name, start=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        md = read_model_description(path)
        self.v2 = md.fmiVersion.startswith("2.")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.dir = extract(path)
        if self.v2:
            self.s = FMU2Slave(guid=md.guid, unzipDirectory=self.dir, instanceName=name,
                               modelIdentifier=md.coSimulation.modelIdentifier)
        else:
            self.s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=self.dir,
                               instanceName=name,
                               modelIdentifier=md.coSimulation.modelIdentifier)
        self.s.instantiate()
        if self.v2:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        else:
            self.s.enterInitializationMode(startTime=0.0)
        for k, x in (start or {}).items():
            self.set(k, x)
        self.s.exitInitializationMode()

    def get(self, *names):
        vrs = [self.vr[n] for n in names]
        return self.s.getReal(vrs) if self.v2 else self.s.getFloat64(vrs)

    def set(self, name, x):
        (self.s.setReal if self.v2 else self.s.setFloat64)([self.vr[name]], [x])

    def step(self, t, h):
        self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self):
        import shutil

        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


# ---- dependencies: only outputs' dependencies on inputs make feedthrough ------------------

@pytest.mark.parametrize("v", V)
def test_a_dc_motor_split_in_two_fmus_back_to_back_equals_a_plain_fmpy_master(
        test_fmus, tmp_path, v):
    elec, mech = str(test_fmus[("motor_elec", v)]), str(test_fmus[("motor_mech", v)])
    md = fmpy.read_model_description(elec)
    # the export's shape: the derivative's InitialUnknown reads both inputs, the outputs
    # only the state -- so the inputs are no feedthrough
    der = [u for u in md.initialUnknowns if u.variable.name == "der_i"][0]
    assert {d.name for d in der.dependencies} >= {"v", "w"}
    assert all({d.name for d in u.dependencies} == {"i"} for u in md.outputs)
    e = FMUBlock("e", dt=1e-3, path=elec)
    assert e.kind == "stateful" and not any(p.feedthrough for p in e.in_ports)
    h, n = 1e-3, 400
    d = write(tmp_path, f"""
simulation: {{t_end: {n * h}, step: {h}}}
blocks:
  src: {{type: constant, value: 12.0}}
  e: {{type: fmu, path: {elec}}}
  m: {{type: fmu, path: {mech}}}
connections:
  - src.y -> e.v
  - m.omega -> e.w
  - e.tau -> m.tau
log: [e.I, e.tau, m.omega, m.angle]
""")
    py, _ = run(d, "python")
    comp, _ = run(d, "compiled")
    assert np.array_equal(py.to_numpy(), comp.to_numpy())  # the engines agree bit for bit
    # the plain master: outputs at t_k, inputs set from them, doStep to t_k+1
    a, b = Slave(elec, "e"), Slave(mech, "m")
    rows = []
    try:
        for k in range(n + 1):
            cur, tau = a.get("I", "tau")
            omega, angle = b.get("omega", "angle")
            rows.append((cur, tau, omega, angle))
            if k == n:
                break
            a.set("v", 12.0)
            a.set("w", omega)
            b.set("tau", tau)
            a.step(k * h, h)
            b.step(k * h, h)
    finally:
        a.close()
        b.close()
    ref = np.array(rows)
    got = py[["e.I", "e.tau", "m.omega", "m.angle"]].to_numpy()
    assert got.shape == ref.shape
    assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))
    assert ref[-1, 2] > 40.0  # the motor did spin up (12 V, k = 0.05: w -> ~48 rad/s)


@pytest.mark.parametrize("v", V)
def test_an_output_without_dependencies_follows_its_input_at_the_same_instant(
        test_fmus, tmp_path, v):
    # FMI 2.0 / 3.0: no dependencies attribute = it depends on every input: ordered after
    # the input's driver, read at the same communication point (no one-step lag)
    g = str(test_fmus[("gain_nodeps", v)])
    assert FMUBlock("g", dt=0.01, path=g).kind == "function"
    d = write(tmp_path, f"""
simulation: {{t_end: 0.2, step: 0.01}}
blocks:
  r: {{type: ramp, slope: 1.0, t0: 0.0}}
  g: {{type: fmu, path: {g}}}
connections: [r.y -> g.u]
log: [r.y, g.y]
""")
    for engine in ("python", "compiled"):
        tr, _ = run(d, engine)
        assert np.array_equal(tr["g.y"].to_numpy(), 2.0 * tr["r.y"].to_numpy())  # k = 2
    assert tr["r.y"].iloc[-1] > 0.19
    # a loop closed through it: broken at its output with a one-step delay, in one
    # warning line; y_k = 2 (0.25 y_{k-1}) = y_{k-1} / 2 from y_0 = 2 u_start = 1
    loop = f"""
simulation: {{{{t_end: 0.1, step: 0.01}}}}
blocks:
  k: {{{{type: gain, K: 0.25}}}}
  g: {{{{type: fmu, path: {g}{{strict}}}}}}
connections: [g.y -> k.u, k.y -> g.u]
log: [g.y]
"""
    for engine in ("python", "compiled"):
        tr, w = run(write(tmp_path, loop.format(strict=""), "loop.yaml"), engine)
        assert len(w) == 1 and "\n" not in str(w[0].message)
        msg = str(w[0].message)
        assert msg.startswith("algebraic loop ") and "block 'g'" in msg
        assert np.array_equal(tr["g.y"].to_numpy(), 0.5 ** np.arange(11))
    with pytest.raises(DiagramError, match=r"algebraic loop: (k -> g -> k|g -> k -> g)"):
        pyapi.run(write(tmp_path, loop.format(strict=", strict: true"), "strict.yaml"),
                  engine="python")


@pytest.mark.parametrize("v", V)
def test_a_loop_through_declared_dependencies_stays_an_error(test_fmus, tmp_path, v):
    f = str(test_fmus[("typed_ft", v)])
    d = write(tmp_path, f"""
simulation: {{t_end: 0.1, step: 0.1}}
blocks:
  n: {{type: constant, value: 2}}
  b: {{type: constant, value: 0}}
  f: {{type: fmu, path: {f}}}
connections: [f.y -> f.x, n.y -> f.n, b.y -> f.b]
""")
    with pytest.raises(DiagramError, match=r"algebraic loop: f -> f"):
        pyapi.run(d, engine="python")


# ---- a defect fmpy's simulation tolerates -------------------------------------------------

@pytest.mark.parametrize("v", V)
def test_an_fmu_without_initial_unknowns_runs_with_one_warning_and_equals_fmpy(
        test_fmus, tmp_path, v, capsys, monkeypatch):
    ball = str(test_fmus[("ball_noinit", v)])
    problems = description.validation(test_fmus[("ball_noinit", v)])
    assert len(problems) == 1 and "InitialUnknowns" in problems[0]  # what fmpy validate says
    d = write(tmp_path, f"""
simulation: {{t_end: 2.0, step: 0.01}}
blocks:
  b: {{type: fmu, path: {ball}}}
log: [b.h, b.v]
""")
    description._WARNED.clear()
    tr, w = run(d)
    assert len(w) == 1 and "InitialUnknowns" in str(w[0].message)
    assert "\n" not in str(w[0].message)
    ref = fmpy.simulate_fmu(ball, step_size=0.01, stop_time=2.0, output_interval=0.01)
    assert len(ref) == len(tr)
    for col, name in (("b.h", "h"), ("b.v", "v")):
        assert np.max(np.abs(tr[col].to_numpy() - ref[name])) <= 1e-12
    assert tr["b.v"].max() > 2.0  # it bounced
    # the CLI: one warning line; strict: refused in one line, exit 2
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)
    description._WARNED.clear()
    assert cli.main(["run", d, "--out", str(tmp_path / "r"), "-q"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: FMU ") and "strict" in err[0]
    s = write(tmp_path, f"""
simulation: {{t_end: 2.0, step: 0.01}}
blocks:
  b: {{type: fmu, path: {ball}, strict: true}}
log: [b.h]
""", "strict.yaml")
    assert cli.main(["run", s, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "strict.yaml:4: block 'b' (fmu)" in err[0] and \
        "is not valid" in err[0] and "InitialUnknowns" in err[0]
    # --strict: every fmu block strict, in run and validate
    for cmd in (["run", d, "--strict", "--out", str(tmp_path / "t")], ["validate", d,
                                                                       "--strict"]):
        assert cli.main(cmd) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "d.yaml:4: block 'b' (fmu)" in err[0] and \
            "is not valid" in err[0], err


# ---- inputs no wire drives -----------------------------------------------------------------

@pytest.mark.parametrize("v", V)
def test_an_unconnected_input_runs_at_its_start_value_or_one_from_yaml(test_fmus, tmp_path, v):
    lag, g = str(test_fmus[("lag", v)]), str(test_fmus[("gain_nodeps", v)])
    d = write(tmp_path, f"""
simulation: {{t_end: 0.5, step: 0.01}}
blocks:
  a: {{type: fmu, path: {lag}}}
  b: {{type: fmu, path: {lag}, u: -0.3, tau: 0.05}}
  g: {{type: fmu, path: {g}}}
  h: {{type: fmu, path: {g}, u: 0.25, k: 3}}
  c: {{type: fmu, path: {lag}, isolate: true}}
log: [a.y, b.y, g.y, h.y, c.y]
""")
    tr, w = run(d)
    notes = [str(x.message) for x in w if issubclass(x.category, FMUNote)]
    assert np.array_equal(tr["c.y"].to_numpy(), tr["a.y"].to_numpy())  # in its worker too
    assert len(notes) == 5 and "block 'b': input not connected, at the start value: " \
        "u = -0.3" in notes
    # fmpy runs the lag with the input at its start value (1.0), or the one given
    ref = fmpy.simulate_fmu(lag, step_size=0.01, stop_time=0.5, output_interval=0.01)
    assert np.max(np.abs(tr["a.y"].to_numpy() - ref["y"])) <= 1e-12
    ref = fmpy.simulate_fmu(lag, step_size=0.01, stop_time=0.5, output_interval=0.01,
                            start_values={"u": -0.3, "tau": 0.05})
    assert np.max(np.abs(tr["b.y"].to_numpy() - ref["y"])) <= 1e-12
    t = tr.index.to_numpy()
    assert np.max(np.abs(tr["b.y"].to_numpy() + 0.3 * (1 - np.exp(-t / 0.05)))) < 1e-12
    assert (tr["g.y"] == 1.0).all() and (tr["h.y"] == 0.75).all()  # 2 x 0.5, 3 x 0.25


# ---- Modelica unit strings -----------------------------------------------------------------

def test_modelica_unit_strings_convert_with_pint():
    assert units.convert(-981.0, "cm/s2", "m/s2") == pytest.approx(-9.81, rel=1e-15)
    assert units.convert(1.0, "m.s-1", "km/h") == pytest.approx(3.6, rel=1e-15)
    assert units.convert(2.0, "N.m", "N*mm") == pytest.approx(2000.0, rel=1e-15)
    assert units.convert(5.0, "1/s", "Hz") == 5.0
    assert units.convert(20.0, "degC", "K") == pytest.approx(293.15, rel=1e-15)
    assert units.convert(1.0, "kg.m2", "g cm^2") == pytest.approx(1e7, rel=1e-15)
    assert units.convert(3.0, "kOhm", "Ohm") == pytest.approx(3000.0, rel=1e-15)
    with pytest.raises(ValueError, match=r"cm is \[length\]; m/s2 is \[length\] / \[time\]"):
        units.convert(1.0, "cm", "m/s2")


@pytest.mark.parametrize("v", V)
def test_g_in_cm_per_s2_sets_a_parameter_declared_m_per_s2(test_fmus, tmp_path, v):
    ball = str(test_fmus[("ball", v)])
    blk = FMUBlock("b", dt=0.01, path=ball, g="-981 cm/s2")
    (value,) = [vals[0] for _ph, _t, _vr, vals, key in blk._param_plan if key == "g"]
    assert value == pytest.approx(-9.81, rel=1e-15)
    d = write(tmp_path, f"""
simulation: {{t_end: 1.0, step: 0.01}}
blocks:
  b: {{type: fmu, path: {ball}, g: -981 cm/s2, v0: 360 cm/s}}
log: [b.h, b.v]
""")
    tr, _ = run(d)
    ref = fmpy.simulate_fmu(ball, step_size=0.01, stop_time=1.0, output_interval=0.01,
                            start_values={"g": value, "v0": 3.6})
    assert np.max(np.abs(tr["b.h"].to_numpy() - ref["h"])) <= 1e-12
    bad = write(tmp_path, f"""
simulation: {{t_end: 1.0, step: 0.01}}
blocks:
  b: {{type: fmu, path: {ball}, g: -981 cm}}
log: [b.h]
""", "bad.yaml")
    with pytest.raises(DiagramError) as e:
        pyapi.run(bad, engine="python")
    msg = str(e.value)
    assert "\n" not in msg and "bad.yaml:4" in msg and "'g'" in msg and "m/s2" in msg \
        and "cm is [length]" in msg


# ---- typed direct feedthrough --------------------------------------------------------------

@pytest.mark.parametrize("v", V)
def test_typed_feedthrough_with_every_input_wired_runs_from_t0(test_fmus, tmp_path, v):
    f = str(test_fmus[("typed_ft", v)])
    blk = FMUBlock("f", dt=0.1, path=f)
    assert blk.kind == "function" and [p.name for p in blk.in_ports] == ["x", "n", "b"]
    d = write(tmp_path, f"""
simulation: {{t_end: 1.0, step: 0.1}}
blocks:
  x: {{type: ramp, slope: 2.0}}
  n: {{type: step, t0: 0.2, before: 3, after: -4}}
  b: {{type: step, t0: 0.3, before: 0, after: 1}}
  f: {{type: fmu, path: {f}}}
connections: [x.y -> f.x, n.y -> f.n, b.y -> f.b]
log: [x.y, n.y, b.y, f.y, f.m, f.nb]
""")
    for engine in ("python", "compiled"):
        tr, _ = run(d, engine)
        x, n, b = (tr[c].to_numpy() for c in ("x.y", "n.y", "b.y"))
        assert np.array_equal(tr["f.y"].to_numpy(), x * n)  # at the same instant, from t = 0
        assert np.array_equal(tr["f.m"].to_numpy(), n + 1)
        assert np.array_equal(tr["f.nb"].to_numpy(), 1.0 - b)
        assert tr["f.m"].iloc[0] == 4.0 and tr["f.m"].iloc[-1] == -3.0


@pytest.mark.parametrize("v", V)
def test_a_unit_pint_does_not_know_converts_through_the_fmus_unit_definitions(
        test_fmus, tmp_path, v):
    # the same ball with g declared in "gee", which only its UnitDefinitions define
    # (BaseUnit m=1 s=-2 factor=9.80665): -981 cm/s2 is -9.81 / 9.80665 gee
    import zipfile

    src, dst = test_fmus[("ball", v)], tmp_path / f"ball_gee_{v}.fmu"
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode().replace('<Unit name="m/s2"><BaseUnit m="1" s="-2"/>',
                                             '<Unit name="gee"><BaseUnit m="1" s="-2" '
                                             'factor="9.80665"/>')
                assert 'unit="m/s2"' in text
                data = text.replace('unit="m/s2"', 'unit="gee"').encode()
            zo.writestr(item, data)
    with pytest.raises(ValueError, match="unknown unit 'gee'"):
        units.convert(1.0, "cm/s2", "gee")
    blk = FMUBlock("b", dt=0.01, path=str(dst), g="-981 cm/s2")
    (value,) = [vals[0] for _ph, _t, _vr, vals, key in blk._param_plan if key == "g"]
    assert value == pytest.approx(-9.81 / 9.80665, rel=1e-15)
    from legcosim.blocks.base import BlockError

    with pytest.raises(BlockError) as e:
        FMUBlock("b", dt=0.01, path=str(dst), g="-981 cm")
    msg = str(e.value)
    assert "\n" not in msg and "the FMU's unit is gee" in msg and "m^1 s^-2" in msg
