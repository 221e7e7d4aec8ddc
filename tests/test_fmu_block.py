"""The ``fmu`` block (runner/fmu/) driving the test FMUs of tests/fmu_src."""
from __future__ import annotations

import math
import os
import shutil
import textwrap
import zipfile

import numpy as np
import pytest
from scipy.linalg import expm

from legcosim.blocks.base import BlockError
from legcosim.runner.fmu import FMUBlock, FMUError

VERSIONS = (2, 3)


def make(test_fmus, name, version, dt=1e-3, **kw):
    return FMUBlock(name, dt=dt, path=str(test_fmus[(name, version)]), **kw)


@pytest.mark.parametrize("version", VERSIONS)
def test_ports_come_from_the_model_description(test_fmus, version):
    b = make(test_fmus, "oscillator", version)
    assert [(p.name, p.width, p.unit) for p in b.in_ports] == [("a", 1, "m/s^2")]
    assert [(p.name, p.width, p.unit) for p in b.out_ports] == [("x", 1, "m"), ("v", 1, "m/s")]
    assert b.kind == "stateful" and b.type_name == "fmu"
    only_v = make(test_fmus, "oscillator", version, outputs=["v"])
    assert [p.name for p in only_v.out_ports] == ["v"]
    vec = make(test_fmus, "lagvec", version)
    assert [(p.name, p.width) for p in vec.in_ports] == [("u", 2)]
    assert [(p.name, p.width) for p in vec.out_ports] == [("y", 2)]


@pytest.mark.parametrize("version", VERSIONS)
def test_lag_step_response_equals_the_exponential_at_the_samples(test_fmus, version):
    tau, y0, u, dt = 0.05, 0.3, 2.0, 1e-3
    b = make(test_fmus, "lag", version, dt=dt, parameters={"tau": tau, "y0": y0})
    b.setup()
    ys = [b.outputs(0.0)[0]]
    for k in range(400):
        b.update(k * dt, u)
        ys.append(b.outputs((k + 1) * dt)[0])
    b.close()
    t = dt * np.arange(401)
    np.testing.assert_allclose(ys, u + (y0 - u) * np.exp(-t / tau), rtol=0, atol=1e-13)


@pytest.mark.parametrize("version", VERSIONS)
def test_lag_with_piecewise_constant_input_matches_matrix_exponential(test_fmus, version):
    # independent reference: the augmented system d/dt [y, u] = [[-1/tau, 1/tau], [0, 0]] [y, u]
    tau, dt = 0.02, 4e-3
    rng = np.random.default_rng(1)
    us = rng.uniform(-3, 3, size=200)
    Phi = expm(np.array([[-1 / tau, 1 / tau], [0.0, 0.0]]) * dt)
    b = make(test_fmus, "lag", version, dt=dt, tau=tau)
    b.setup()
    y = 0.0
    for k, u in enumerate(us):
        assert b.outputs(k * dt)[0] == pytest.approx(y, abs=1e-12)
        b.update(k * dt, float(u))
        y = (Phi @ np.array([y, u]))[0]
    assert b.outputs(len(us) * dt)[0] == pytest.approx(y, abs=1e-12)
    b.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_oscillator_conserves_energy_and_follows_the_cosine(test_fmus, version):
    w, x0, dt = 5.0, 0.7, 1e-3
    b = make(test_fmus, "oscillator", version, dt=dt, omega=w, x0=x0)
    b.setup()
    for k in range(2000):
        b.update(k * dt, 0.0)
        if k % 97 == 0:
            x, v = b.outputs(0.0)
            assert x * x + (v / w) ** 2 == pytest.approx(x0 * x0, rel=1e-12)
    x, v = b.outputs(0.0)
    t = 2000 * dt
    assert x == pytest.approx(x0 * math.cos(w * t), abs=1e-11)
    assert v == pytest.approx(-x0 * w * math.sin(w * t), abs=1e-10)
    b.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_vector_ports_and_vector_parameters(test_fmus, version):
    dt = 1e-2
    b = make(test_fmus, "lagvec", version, dt=dt, tau=[0.1, 0.4])
    b.setup()
    (y,) = b.outputs(0.0)
    assert isinstance(y, np.ndarray) and y.shape == (2,)
    for k in range(30):
        b.update(k * dt, np.array([1.0, -2.0]))
    (y,) = b.outputs(0.0)
    t = 30 * dt
    np.testing.assert_allclose(y, [1 - math.exp(-t / 0.1), -2 + 2 * math.exp(-t / 0.4)],
                               rtol=0, atol=1e-13)
    b.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_two_instances_are_independent(test_fmus, version):
    dt = 1e-3
    a = make(test_fmus, "lag", version, dt=dt, tau=0.01)
    c = make(test_fmus, "lag", version, dt=dt, tau=0.1, y0=1.0)
    a.setup()
    c.setup()
    for k in range(100):
        a.update(k * dt, 1.0)
        c.update(k * dt, 0.0)
    t = 100 * dt
    assert a.outputs(t)[0] == pytest.approx(1 - math.exp(-t / 0.01), abs=1e-13)
    assert c.outputs(t)[0] == pytest.approx(math.exp(-t / 0.1), abs=1e-13)
    a.close()
    c.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_bad_parameter_value_raises_with_the_fmu_message(test_fmus, version):
    good = make(test_fmus, "lag", version)  # another live instance must not get the message
    good.setup()
    b = make(test_fmus, "lag", version, tau=-0.5)
    with pytest.raises(FMUError) as ei:
        b.setup()
    e = ei.value
    assert e.status == 3 and e.function == f"fmi{version}ExitInitializationMode"
    assert "lag: parameter 'tau' = -0.5 must be > 0" in str(e)
    assert any(s == 3 and "tau" in m for s, m in [(s, m) for s, _c, m in e.messages])
    assert list(good.log) == []
    assert b._slave is None and b._unzipdir is None  # freed and cleaned up on failure
    good.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_out_of_range_parameter_is_attributed_to_it(test_fmus, version):
    b = make(test_fmus, "oscillator", version, parameters={"omega": -2.0})
    with pytest.raises(FMUError) as ei:
        b.setup()
    assert ei.value.param == "parameters" and "outside" in str(ei.value)
    direct = make(test_fmus, "oscillator", version, omega=-2.0)
    with pytest.raises(FMUError) as ei:
        direct.setup()
    assert ei.value.param == "omega" and "outside" in str(ei.value)


@pytest.mark.parametrize("version", VERSIONS)
def test_unknown_or_misplaced_parameter_names(test_fmus, version):
    with pytest.raises(BlockError, match="did you mean 'tau'") as ei:
        make(test_fmus, "lag", version, parameters={"tua": 1.0})
    assert ei.value.param == "parameters"
    with pytest.raises(BlockError, match="did you mean 'tau'") as ei:
        make(test_fmus, "lag", version, taux=1.0)
    assert ei.value.param == "taux"
    # a calculated output cannot be given a start value; the rule is quoted
    with pytest.raises(BlockError, match=r"'y' cannot be set: it has initial=\"calculated\".*"
                       r"only for variables with variability != \"constant\" and initial = "
                       r"\"exact\" or \"approx\""):
        make(test_fmus, "lag", version, y=1.0)
    with pytest.raises(BlockError, match="did you mean 'x'"):
        make(test_fmus, "oscillator", version, outputs=["xx"])
    with pytest.raises(BlockError, match="takes 2 values"):
        make(test_fmus, "lagvec", version, tau=[1.0, 2.0, 3.0])
    with pytest.raises(BlockError, match="given twice"):
        make(test_fmus, "lag", version, tau=1.0, parameters={"tau": 2.0})


def _spied_lag(test_fmus, version):
    """A set-up ``lag`` block whose fmiTerminate/fmiFreeInstance calls are recorded in
    ``calls``; returns ``(block, calls, its unzip folder)``."""
    b = make(test_fmus, "lag", version)
    b.setup()
    calls = []
    slave = b._slave
    free, term = slave.freeInstance, slave.terminate
    slave.freeInstance = lambda: (calls.append("free"), free())
    slave.terminate = lambda: (calls.append("terminate"), term())
    return b, calls, b._unzipdir


@pytest.mark.parametrize("version", VERSIONS)
def test_nan_input_raises_and_close_frees_once_without_terminate(test_fmus, version):
    b, calls, unzipdir = _spied_lag(test_fmus, version)
    b.update(0.0, 1.0)
    with pytest.raises(FMUError) as ei:
        b.update(b.dt, float("nan"))
    assert ei.value.function == f"fmi{version}{'SetReal' if version == 2 else 'SetFloat64'}"
    assert "must be finite" in str(ei.value)
    with pytest.raises(FMUError):  # a failed FMU is not stepped again
        b.update(2 * b.dt, 1.0)
    b.close()
    b.close()
    assert calls == ["free"]  # no fmiTerminate in the error state, one free
    assert not os.path.exists(unzipdir)


@pytest.mark.parametrize("version", VERSIONS)
def test_close_terminates_and_frees_exactly_once(test_fmus, version):
    b, calls, unzipdir = _spied_lag(test_fmus, version)
    b.update(0.0, 1.0)
    b.close()
    b.close()
    assert calls == ["terminate", "free"]
    assert not os.path.exists(unzipdir)


@pytest.mark.parametrize("version", VERSIONS)
def test_reset_restarts_from_the_initial_state(test_fmus, version):
    dt = 1e-3
    b = make(test_fmus, "oscillator", version, dt=dt, omega=4.0)
    b.setup()

    def run():
        out = [b.outputs(0.0)]
        for k in range(50):
            b.update(k * dt, math.sin(0.3 * k))
            out.append(b.outputs(0.0))
        return out

    first = run()
    b.reset()
    assert run() == first
    b.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_invalid_fmu_is_rejected_with_the_problems(test_fmus, tmp_path, version):
    src = test_fmus[("lag", version)]
    bad = tmp_path / src.name
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'causality="input"', b'causality="inpt"')
            zout.writestr(item, data)
    with pytest.raises(BlockError, match="not valid") as ei:
        FMUBlock("bad", path=str(bad))
    assert ei.value.param == "path" and "inpt" in str(ei.value)
    with pytest.raises(BlockError, match="not found"):
        FMUBlock("missing", path=str(tmp_path / "nope.fmu"))


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_block_in_a_diagram(test_fmus, tmp_path, version):
    # the loader resolves the relative path against the diagram's folder
    from legcosim.runner.loader import diagram
    shutil.copy(test_fmus[("lag", version)], tmp_path / "lag.fmu")
    tau = 0.05
    (tmp_path / "d.yaml").write_text(textwrap.dedent(f"""
        simulation: {{t_end: 0.5, step: 1.0e-3}}
        blocks:
          u: {{type: step, t0: 0.0, after: 2.0}}
          lag: {{type: fmu, path: lag.fmu, tau: {tau}}}
        connections: [u.y -> lag.u]
    """))
    res = diagram.load(str(tmp_path / "d.yaml")).system.run()
    assert res.ok, res.reason
    t = res.traces["time"].to_numpy()
    y = res.traces["lag.y"].to_numpy()
    np.testing.assert_allclose(y, 2.0 * (1.0 - np.exp(-t / tau)), rtol=0, atol=1e-12)
