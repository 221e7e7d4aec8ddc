"""Helpers of the engine-level tests: the first-order lag y' = 5 (1 - y), y(0) = 0 (tests/test_caps.py,
tests/test_stream.py), and for the compiled-loop tests (tests/test_compiled.py,
tests/test_compiled_fmu.py, tests/test_compiled_diagrams.py) the PD position loop of
bench/motor_loop.py around a motor plant, one diagram run by the interpreted and by the
compiled loop side by side (a built System or a diagram file), the hip-force cases of the leg
diagrams and the physical outcome of a leg diagram run."""
from __future__ import annotations

import numpy as np

from legcosim.blocks.generic import PID, Constant, Saturation, StateSpace, Step, Sum
from legcosim.runner.api import library as api
from legcosim.runner.engine.master import System

# A force on the hip from t = 0.02 s. Every leg holds 30 N within the shipped 1 cm tolerance
# over 0.12 s; with 100 N and 1 mm every leg fails within 0.05 s (the monitor stops the run:
# a StopSimulation its kernel raises, in either loop). Case name ->
# (overrides, t_end), the case names those of ``assert_leg_outcome``.
LEG_CASES = {"holds": (["force.F=30", "force.t_on=0.02"], 0.12),
             "fails": (["force.F=100", "force.t_on=0.02", "failure.tol=0.001"], 0.12)}


def lag_system() -> System:
    """A unit step into the lag y' = -5 y + 5 u (y = 1 - exp(-5 t)), 1 ms steps."""
    s = System(step=1e-3)
    s.add("u", Constant(value=1.0))
    s.add("lag", StateSpace(A=[[-5.0]], B=[[5.0]], C=[[1.0]]))
    s.connect("u.y", "lag.u")
    return s


def pd_loop(plant, u="u", y="y", pid=None, sample_time=None, plant_sample_time=None,
            load=None):
    """A 0 -> 1 reference step at 10 ms, a sum, a PD (``pid``, default Kp = 10 V/rad,
    Kd = 0.02 V s/rad, Tf = 0.2 ms) and a 24 V saturation driving the block ``plant``
    (``motor``: input port ``u``, angle output ``y``; ``load``: an input port held at 0)."""
    s = System(step=1e-4)
    s.add("ref", Step(t0=0.01, before=0.0, after=1.0))
    s.add("err", Sum(signs="+-"))
    s.add("pd", PID(**(pid or dict(Kp=10.0, Kd=0.02, Tf=2e-4))), sample_time=sample_time)
    s.add("sat", Saturation(lower=-24.0, upper=24.0))
    s.add("motor", plant, sample_time=plant_sample_time)
    if load is not None:
        s.add("noload", Constant(value=0.0))
        s.connect("noload.y", f"motor.{load}")
    s.connect("sat.y", f"motor.{u}")
    s.connect("ref.y", "err.u1")
    s.connect(f"motor.{y}", "err.u2")
    s.connect("err.y", "pd.e")
    s.connect("pd.u", "sat.u")
    return s


def assert_same_result(a, c):
    """The run ``c`` reproduces the run ``a``: status, failure, traces bit for bit (the same
    IEEE operations in the same order)."""
    assert (c.status, c.failed_at, c.failed_block, c.failed_port, c.reason) == \
        (a.status, a.failed_at, a.failed_block, a.failed_port, a.reason)
    assert type(c.exception) is type(a.exception)
    assert list(a.traces.columns) == list(c.traces.columns)
    x, y = a.traces.to_numpy(), c.traces.to_numpy()
    assert x.shape == y.shape
    assert np.array_equal(x.view(np.int64), y.view(np.int64))


def run_both(build, t_end, log=None):
    """Run ``build()`` with the interpreted and with the compiled loop; check that they give
    the same result; return (interpreted result, compiled result, the compiled System)."""
    a = build().run(t_end=t_end, engine="python", log=log)
    sc = build()
    c = sc.run(t_end=t_end, engine="compiled", log=log)
    assert a.info["engine"] == "python" and c.info["engine"] == "compiled"
    assert_same_result(a, c)
    return a, c, sc


def run_file_both(path, overrides=(), t_end=None):
    """Run the diagram file ``path`` with ``overrides`` by the interpreted and by the compiled
    loop; check that the compiled loop takes every block of it and gives the same result;
    return (the interpreted run's loaded diagram, interpreted result, compiled result)."""
    loaded, a = api.run(path, overrides=overrides, t_end=t_end, engine="python")
    _, c = api.run(path, overrides=overrides, t_end=t_end, engine="compiled")
    assert a.info["engine"] == "python" and c.info["engine"] == "compiled"
    assert c.info["interpreted"] == {}  # every block compiled
    assert_same_result(a, c)
    return loaded, a, c


def assert_leg_outcome(c, case, t_end):
    """The leg run ``c`` (logging ``hip.p`` and ``ref.p``) ``"holds"``: it ends ok with every
    sample and a Euclidean hip error below 1 cm; or it ``"fails"``: the ``fail`` monitor
    (tolerance 1 mm) stopped it after the force onset at 0.02 s, at the first sample beyond
    1 mm, so the logged error before it stays within 1 mm. Returns the hip error."""
    hip_err = np.hypot(c.traces["hip.p[0]"] - c.traces["ref.p[0]"],
                       c.traces["hip.p[1]"] - c.traces["ref.p[1]"])
    if case == "holds":
        assert c.ok, c.reason
        assert hip_err.max() < 0.01 and len(c.traces) == round(t_end / 1e-3) + 1
    else:
        assert c.status == "failed" and c.failed_block == "fail"
        assert "hip position error" in c.reason and 0.02 < c.failed_at < t_end
        assert hip_err.max() <= 0.001
    return hip_err
