"""The shipped diagrams: they validate, they track, they fail by the criterion, they repeat."""
from __future__ import annotations

import glob
import math
import os

import numpy as np
import pytest

from legcosim.runner.loader import diagram

ROOT = os.path.join(os.path.dirname(__file__), "..")
DIAGRAMS = sorted(glob.glob(os.path.join(ROOT, "diagrams", "*.yaml")))
PY_DIAGRAMS = [d for d in DIAGRAMS if not d.endswith("_fmu.yaml")]


def path(name):
    return os.path.join(ROOT, "diagrams", name)


@pytest.fixture(scope="module")
def zero_force_runs():
    out = {}
    for name in ("case1_conventional", "case1_muscle", "case2_conventional", "case2_muscle"):
        out[name] = diagram.load(path(name + ".yaml")).system.run()
    return out


def hip_error_mm(res):
    df = res.traces
    return 1e3 * float(np.max(np.hypot(df["hip.x"] - df["ref.x"], df["hip.z"] - df["ref.z"])))


def test_every_diagram_validates():
    assert len(PY_DIAGRAMS) >= 5 and len(DIAGRAMS) > len(PY_DIAGRAMS)
    for d in DIAGRAMS:
        ld = diagram.load(d)
        assert ld.t_end > 0 and ld.step > 0


@pytest.mark.parametrize("name,limit_mm", [("case1_conventional", 0.5), ("case2_conventional", 0.5),
                                           ("case1_muscle", 2.0), ("case2_muscle", 2.0)])
def test_zero_force_tracking(zero_force_runs, name, limit_mm):
    """The thesis' tracking claims: conventional nearly exact, muscle within 2 mm."""
    res = zero_force_runs[name]
    assert res.ok, res.reason
    assert res.traces["time"].iloc[-1] == pytest.approx(1.0)
    assert hip_error_mm(res) < limit_mm


def test_motor_limits_hold_in_every_run(zero_force_runs):
    for res in zero_force_runs.values():
        df = res.traces
        for c in df.columns:
            if c.startswith("m_") and c.endswith(".i"):
                assert df[c].abs().max() <= 5.0 + 1e-9, c
            if c.startswith("m_") and c.endswith(".V"):
                assert df[c].abs().max() <= 24.0 + 1e-9, c


def test_the_plant_is_real_hip_sags_under_a_large_force():
    """With F = 200 N (Appendix C) the actuators saturate and the plant's hip leaves its
    reference: the run fails by the documented criterion, at a time after the force starts."""
    for name in ("case1_conventional", "case1_muscle"):
        res = diagram.load(path(name + ".yaml"), overrides=["force.F=200"]).system.run()
        assert res.status == "failed" and res.failed_block == "fail"
        assert 0.3 < res.failed_at < 0.6
        df = res.traces
        err = math.hypot(df["hip.x"].iloc[-1] - df["ref.x"].iloc[-1],
                         df["hip.z"].iloc[-1] - df["ref.z"].iloc[-1])
        assert err == pytest.approx(0.01, abs=2e-3)     # |hip.p - ref.p| at its 1 cm bound


def test_reference_starts_on_the_plant_and_force_switches_at_0_3(zero_force_runs):
    res = diagram.load(path("case1_conventional.yaml"), overrides=["force.F=40"]).system.run()
    df = res.traces
    on = df[df["time"] >= 0.3 - 1e-12]["force.F[1]"]
    off = df[df["time"] < 0.3 - 1e-12]["force.F[1]"]
    assert (off == 0).all() and (on == -40.0).all()
    assert df["hip.z"].iloc[0] == pytest.approx(df["ref.z"].iloc[0], abs=1e-12)


@pytest.mark.parametrize("d", DIAGRAMS, ids=os.path.basename)
def test_repeated_runs_are_bit_identical(d):
    """Every shipped diagram, Python and FMU (the FMUs are built by `make fmus`)."""
    a = diagram.load(d, t_end=0.2).system.run().traces.to_numpy()
    b = diagram.load(d, t_end=0.2).system.run().traces.to_numpy()
    assert a.shape == b.shape and np.array_equal(a, b)
