"""FMU builds (runner.fmu.make.build) and the C glue (fmus/common), exercised through fmpy."""
from __future__ import annotations

import ctypes
import json
import math
import shutil
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from legcosim.runner.fmu.make import build as fmubuild
from legcosim.runner.fmu.make.build import FMUBuildError

from .conftest import FMU_SRC

CASES = [(n, v) for n in ("lag", "oscillator", "lagvec") for v in (2, 3)]


@pytest.mark.parametrize("name,version", CASES)
def test_fmu_is_valid(test_fmus, name, version):
    assert validate_fmu(str(test_fmus[(name, version)])) == []


@pytest.mark.parametrize("name,version", CASES)
def test_archive_layout(test_fmus, name, version):
    path = test_fmus[(name, version)]
    assert path.name == f"{name}_fmi{version}.fmu"
    plat = fmpy.platform if version == 2 else fmpy.platform_tuple
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        md = zf.read("modelDescription.xml").decode()
    assert f"binaries/{plat}/{name}{fmpy.sharedLibraryExtension}" in names
    assert {"sources/model.c", "sources/instance.c", f"sources/fmi{version}Functions.c",
            "sources/config.h", "sources/model.h"} <= names
    assert f'fmiVersion="{version}.0"' in md
    assert set(fmpy.supported_platforms(str(path))) >= {"c-code", fmpy.platform}


@pytest.mark.parametrize("version", (2, 3))
def test_simulate_lag_default_experiment(test_fmus, version):
    # default experiment: tau = 0.1, y0 = 0, u = 1 (start values), t in [0, 1]
    res = fmpy.simulate_fmu(str(test_fmus[("lag", version)]))
    t, y = res["time"], res["y"]
    assert t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(y, 1.0 - np.exp(-t / 0.1), rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", (2, 3))
def test_simulate_oscillator_default_experiment(test_fmus, version):
    res = fmpy.simulate_fmu(str(test_fmus[("oscillator", version)]))
    t, x, v = res["time"], res["x"], res["v"]
    w = 2 * math.pi
    assert t[-1] == pytest.approx(10.0)
    np.testing.assert_allclose(x, np.cos(w * t), rtol=0, atol=1e-11)
    np.testing.assert_allclose(v, -w * np.sin(w * t), rtol=0, atol=1e-10)


# ---- direct FMI calls -------------------------------------------------------------------

# fmpy's FMI 2.0 logger proxy keeps ONE process-wide pointer to the last Python logger
# registered with addLoggerProxy; a logger freed later would leave it dangling. Keep them.
_KEEP_ALIVE: list = []


class Slave:
    """A thin helper around fmpy's FMU2Slave/FMU3Slave collecting log messages."""

    def __init__(self, path, version, unzipdir=None, name="inst"):
        self.md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzipdir = unzipdir or fmpy.extract(str(path))
        self.version = version
        self.messages = []
        kw = dict(guid=self.md.guid, unzipDirectory=self.unzipdir,
                  modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if version == 2:
            from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                                   fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
            from fmpy.logging import addLoggerProxy
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(
                lambda env, inst, status, cat, msg: self.messages.append((status, msg.decode())))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
            addLoggerProxy(ctypes.byref(cb))
            _KEEP_ALIVE.append(cb)
            self.fmu = FMU2Slave(**kw)
            self.fmu.instantiate(callbacks=cb)
        else:
            self.fmu = FMU3Slave(**kw)
            self.fmu.instantiate(logMessage=lambda env, status, cat, msg:
                                 self.messages.append((status, msg.decode())))

    def set(self, **values):
        vrs = [self.vr[k] for k in values]
        if self.version == 2:
            self.fmu.setReal(vrs, list(values.values()))
        else:
            self.fmu.setFloat64(vrs, list(values.values()))

    def get(self, *names):
        vrs = [self.vr[k] for k in names]
        return self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs)

    def init(self, **params):
        self.set(**params)
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def free(self):
        self.fmu.freeInstance()

    def refused(self, call, *words) -> FMICallException:
        """Run ``call()``: it must fail with an FMI error status, and the FMU's last log
        message must name each of ``words``; return the exception."""
        with pytest.raises(FMICallException) as ei:
            call()
        last = self.messages[-1][1]
        assert all(w in last for w in words), last
        return ei.value


@pytest.mark.parametrize("version", (2, 3))
def test_two_instances_of_one_library_are_independent(test_fmus, version):
    # same extracted folder -> the same loaded shared library; state must be per instance
    a = Slave(test_fmus[("lag", version)], version, name="a")
    b = Slave(test_fmus[("lag", version)], version, unzipdir=a.unzipdir, name="b")
    a.init(tau=0.05, y0=0.0)
    b.init(tau=0.4, y0=2.0)
    h = 0.01
    for k in range(50):
        a.set(u=1.0)
        b.set(u=-1.0)
        a.fmu.doStep(k * h, h)
        b.fmu.doStep(k * h, h)
    t = 50 * h
    assert a.get("y")[0] == pytest.approx(1.0 - math.exp(-t / 0.05), abs=1e-13)
    assert b.get("y")[0] == pytest.approx(-1.0 + 3.0 * math.exp(-t / 0.4), abs=1e-13)
    a.free()
    b.free()
    shutil.rmtree(a.unzipdir)


@pytest.mark.parametrize("version", (2, 3))
def test_negative_time_constant_is_an_error_with_message(test_fmus, version):
    s = Slave(test_fmus[("lag", version)], version)
    s.set(tau=-0.1)
    with pytest.raises(FMICallException) as ei:
        if version == 2:
            s.fmu.setupExperiment(startTime=0.0)
            s.fmu.enterInitializationMode()
        else:
            s.fmu.enterInitializationMode(startTime=0.0)
        s.fmu.exitInitializationMode()
    assert ei.value.status == 3  # fmi2Error / fmi3Error
    assert ei.value.function.endswith("ExitInitializationMode")
    assert any(st == 3 and "tau" in m and "-0.1" in m for st, m in s.messages)
    s.free()


@pytest.mark.parametrize("version", (2, 3))
def test_nan_and_out_of_range_values_are_errors(test_fmus, version):
    s = Slave(test_fmus[("oscillator", version)], version)
    assert s.refused(lambda: s.set(omega=-1.0), "outside", "omega").status == 3  # min="0"
    s.fmu.reset()  # the instance is usable again after reset
    s.init()
    assert s.refused(lambda: s.set(a=float("nan")), "finite").status == 3
    # after an error only reset/free are accepted
    s.refused(lambda: s.fmu.doStep(0.0, 0.01), "error state")
    s.free()


@pytest.mark.parametrize("version", (2, 3))
def test_setting_outputs_or_parameters_after_init_is_refused(test_fmus, version):
    s = Slave(test_fmus[("lag", version)], version)
    s.init()
    s.refused(lambda: s.set(tau=1.0), "fixed")  # a fixed parameter
    s.fmu.reset()
    s.refused(lambda: s.set(y=1.0), "cannot be set")  # an output
    s.free()


@pytest.mark.parametrize("version", (2, 3))
def test_communication_point_must_match_fmu_time(test_fmus, version):
    s = Slave(test_fmus[("lag", version)], version)
    s.init()
    s.fmu.doStep(0.0, 0.1)
    s.refused(lambda: s.fmu.doStep(0.3, 0.1), "does not match")  # skips [0.1, 0.3)
    s.free()


@pytest.mark.parametrize("version", (2, 3))
def test_fmu_state_roundtrip_reproduces_the_continuation(test_fmus, version):
    s = Slave(test_fmus[("oscillator", version)], version)
    s.init(omega=3.0, x0=0.2, v0=-1.0)
    h = 0.013
    for k in range(20):
        s.set(a=math.sin(k))
        s.fmu.doStep(k * h, h)
    state = s.fmu.getFMUstate() if version == 2 else s.fmu.getFMUState()
    blob = s.fmu.serializeFMUstate(state) if version == 2 else s.fmu.serializeFMUState(state)

    def run():
        out = []
        for k in range(20, 40):
            s.set(a=math.cos(k))
            s.fmu.doStep(k * h, h)
            out.append(tuple(s.get("x", "v")))
        return out

    first = run()
    (s.fmu.setFMUstate if version == 2 else s.fmu.setFMUState)(state)
    assert run() == first
    restored = (s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState)(blob)
    (s.fmu.setFMUstate if version == 2 else s.fmu.setFMUState)(restored)
    assert run() == first
    for st in (state, restored):
        (s.fmu.freeFMUstate if version == 2 else s.fmu.freeFMUState)(st)
    s.free()


@pytest.mark.parametrize("version", (2, 3))
def test_wrong_instantiation_token_is_refused(test_fmus, version):
    path = test_fmus[("lag", version)]
    md = fmpy.read_model_description(str(path))
    unzipdir = fmpy.extract(str(path))
    cls = FMU2Slave if version == 2 else FMU3Slave
    fmu = cls(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipdir,
              modelIdentifier=md.coSimulation.modelIdentifier)
    messages = []
    with pytest.raises(Exception, match="instantiate"):
        if version == 2:
            fmu.instantiate()
        else:
            fmu.instantiate(logMessage=lambda e, s, c, m: messages.append(m.decode()))
    if version == 3:
        assert "does not match" in messages[0]
    fmu.freeLibrary()
    shutil.rmtree(unzipdir)


# ---- the builder ------------------------------------------------------------------------

def _copy_src(tmp_path, name="lag"):
    dst = tmp_path / name
    shutil.copytree(FMU_SRC / name, dst)
    return dst


def test_compiler_error_raises_with_stderr(tmp_path):
    src = _copy_src(tmp_path)
    (src / "model.c").write_text((src / "model.c").read_text()
                                 + "\nint broken(void) { return undeclared_thing; }\n")
    with pytest.raises(FMUBuildError) as ei:
        fmubuild.build_fmu(src, tmp_path / "out", 2)
    assert "undeclared_thing" in str(ei.value) and "undeclared_thing" in ei.value.stderr
    assert not (tmp_path / "out" / "lag_fmi2.fmu").exists()


@pytest.mark.parametrize("change,match", [
    (lambda t: t["variables"][0].pop("start"), "needs a start value"),
    (lambda t: t["variables"][0].update(causality="bogus"), "causality"),
    (lambda t: t["variables"].append(dict(t["variables"][0])), "duplicate"),
    (lambda t: t["variables"][3].update(causality="local"), "no outputs"),
])
def test_bad_variable_table_is_rejected(tmp_path, change, match):
    src = _copy_src(tmp_path)
    table = json.loads((src / "variables.json").read_text())
    change(table)
    (src / "variables.json").write_text(json.dumps(table))
    with pytest.raises(FMUBuildError, match=match):
        fmubuild.build_fmu(src, tmp_path / "out", 3)


def test_build_is_reproducible_and_token_tracks_the_source(tmp_path):
    src = _copy_src(tmp_path)
    p1 = fmubuild.build_fmu(src, tmp_path / "a", 2).read_bytes()
    p2 = fmubuild.build_fmu(src, tmp_path / "b", 2).read_bytes()
    assert p1 == p2
    guid1 = fmpy.read_model_description(str(tmp_path / "a" / "lag_fmi2.fmu")).guid
    (src / "model.c").write_text((src / "model.c").read_text() + "\n/* changed */\n")
    fmubuild.build_fmu(src, tmp_path / "c", 2)
    guid2 = fmpy.read_model_description(str(tmp_path / "c" / "lag_fmi2.fmu")).guid
    assert guid1 != guid2


def test_build_all_builds_every_source_folder_for_both_versions(tmp_path):
    root = tmp_path / "src"
    root.mkdir()
    _copy_src(root, "lag")
    (root / "common").mkdir()  # the glue folder is not an FMU
    paths = fmubuild.build_all(tmp_path / "out", src_root=root)
    assert sorted(p.name for p in paths) == ["lag_fmi2.fmu", "lag_fmi3.fmu"]
    assert all(validate_fmu(str(p)) == [] for p in paths)
