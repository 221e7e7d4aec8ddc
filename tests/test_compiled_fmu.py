"""``fmu`` blocks in the compiled step loop (runner/fmu/compiled.py, runner/fmu/nbcalls.py,
runner/handover.py) against the interpreted ``fmu`` block: the same FMI calls with the same
arguments, so the traces must be bit-identical; every status the interpreted path handles
(Warning, Discard, Error, Fatal on set / doStep / get, a stop request, a non-finite output)
must give the same result -- status, time, block, message, traces."""
from __future__ import annotations

import ctypes
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from legcosim.blocks.base import Block, Port
from legcosim.blocks.generic import Constant, Ramp
from legcosim.blocks.kernel import Kernel, KernelBlock
from legcosim.runner import compiled, fmubuild
from legcosim.runner.engine import System, WiringError

from ._loops import (LEG_CASES, assert_leg_outcome, assert_same_result, pd_loop, run_both,
                     run_file_both)
from legcosim.runner.fmu import FMUBlock
from legcosim.runner.fmu.calls import NativeCalls

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is a dependency")


@pytest.fixture(scope="module")
def motor_fmus(tmp_path_factory):
    """The voltage-mode FMU of fmus/dc_motor, built with its angle's initial value not
    reading ``ref`` (in a position loop ``ref`` is the controller's voltage, computed from the
    angle: an algebraic loop at t = 0 otherwise; the variant starts at x0 anyway); the model
    code is the shipped one."""
    out = tmp_path_factory.mktemp("motor_fmus")
    src = out / "src" / "dc_motor"
    shutil.copytree(fmubuild.FMUS_DIR / "dc_motor", src)
    spec = yaml.safe_load((src / "fmu.yaml").read_text())
    spec["initialDependencies"]["x"].remove("ref")
    (src / "fmu.yaml").write_text(yaml.safe_dump(spec))
    return {v: str(fmubuild.build_fmu(src, out, v, "dc_motor_voltage")) for v in (2, 3)}


# ---- the dc_motor FMU in a position loop --------------------------------------------------

def motor_loop(path, sample_time=None):
    return pd_loop(FMUBlock(path=path, mode="voltage"), u="ref", y="x", load="load",
                   plant_sample_time=sample_time)


@pytest.mark.parametrize("version,sample_time", [(2, None), (3, 2e-4)])
def test_motor_fmu_loop_compiled_equals_interpreted_bit_for_bit(motor_fmus, version,
                                                               sample_time):
    log = ["motor.x", "motor.v", "motor.i", "sat.y"]
    a, c, _ = run_both(lambda: motor_loop(motor_fmus[version], sample_time), 0.1, log)
    assert c.ok
    tr = c.traces
    # the loop moved the motor to the 1 rad reference (the 24 V limit and the 5 A current
    # limit of the drive slow it down, the PD settles it), and the current stayed limited
    assert abs(tr["motor.x"].iloc[-1] - 1.0) < 0.02 and tr["motor.x"].max() > 0.9
    assert np.abs(tr["motor.i"]).max() <= 5.0 + 1e-9
    assert np.abs(tr["sat.y"]).max() == 24.0


def test_the_fmu_loop_holds_no_address_and_is_reused_from_the_cache(motor_fmus, tmp_path,
                                                                    monkeypatch):
    monkeypatch.setenv("LEGCOSIM_CACHE_DIR", str(tmp_path))
    first = motor_loop(motor_fmus[2]).run(t_end=0.01, engine="compiled")
    s = motor_loop(motor_fmus[2])
    again = s.run(t_end=0.01, engine="compiled")
    assert first.info["compiled_now"] and not again.info["compiled_now"]
    assert len(list((tmp_path / "loops").glob("loop_*.py"))) == 1
    # a new instance (other addresses) in the same cached machine code, the same traces
    assert_same_result(first, again)
    # the addresses are read at run time from Q; the generated code holds no number that
    # could be one
    text = next((tmp_path / "loops").glob("loop_*.py")).read_text()
    assert "fmi2_update(" in text
    for name in s.blocks["motor"].kernel().ints:
        assert re.search(rf"motor__a{name} = Q\[\d+\]", text), name
    assert not re.search(r"\b\d{7,}\b", text)


# ---- faults of the test FMUs ---------------------------------------------------------------

def fault_diagram(path, sample_time=None, **params):
    def build():
        s = System(step=1e-3)
        s.add("u", Constant(value=2.0))
        s.add("f", FMUBlock(path=str(path), **params), sample_time=sample_time)
        s.connect("u.y", "f.u")
        return s
    return build


@pytest.mark.parametrize("version", (2, 3))
def test_an_error_status_of_do_step_fails_the_compiled_run_as_the_interpreted_one(
        faulty_fmus, version):
    a, c, _ = run_both(fault_diagram(faulty_fmus[("faulty_step", version)], t_fail=0.05), 0.1)
    assert c.status == "failed" and c.failed_block == "f" and c.failed_at == 0.05
    assert f"fmi{version}DoStep returned Error at t=0.05" in c.reason
    assert "simulated fault" in c.reason  # the FMU's log message, from the compiled loop
    # the traces up to the failure: y' = 2 from 0
    assert len(c.traces) == 51
    np.testing.assert_allclose(c.traces["f.y"], 2.0 * c.traces["time"], rtol=0, atol=1e-12)


def test_a_sample_period_of_the_fmu_is_kept_up_to_the_fault(faulty_fmus):
    a, c, _ = run_both(fault_diagram(faulty_fmus[("faulty_step", 2)], sample_time=2e-3,
                              t_fail=0.05), 0.1)
    assert c.failed_at == 0.05 and "fmi2DoStep returned Error" in c.reason


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("kind,text", [(0, "z=nan"), (2, "z=-inf")])
def test_a_nonfinite_output_fails_the_compiled_run_as_the_interpreted_one(
        faulty_fmus, version, kind, text):
    a, c, _ = run_both(fault_diagram(faulty_fmus[("faulty_nan", version)], t_bad=0.03, kind=kind),
                0.1)
    assert c.status == "failed" and c.failed_block == "f"
    assert c.failed_at == pytest.approx(0.03, abs=1e-12)
    assert f"non-finite output {text} at t=0.03" in c.reason
    assert len(c.traces) == 30 and np.isfinite(c.traces.to_numpy()).all()


# ---- statuses injected into the calls ------------------------------------------------------

_PROTO = {  # the C prototypes of the three calls (status: int)
    "fmi2SetReal": (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p),
    "fmi2GetReal": (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p),
    "fmi2DoStep": (ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int),
    "fmi3SetFloat64": (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
                       ctypes.c_size_t),
    "fmi3GetFloat64": (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
                       ctypes.c_size_t),
    "fmi3DoStep": (ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
                   ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p),
}


def inject(monkeypatch, function, status, from_call):
    """Route the FMI function ``function`` of every FMU block through a C thunk that calls
    the real one and, from its ``from_call``-th call on, returns ``status`` instead: the
    interpreted path (``NativeCalls.raw``) and the compiled one (``NativeCalls.address``)
    call the same thunk, in the same order."""
    keep = []
    real_raw, real_address = NativeCalls.raw, NativeCalls.address

    def thunk_address(self, name):
        addr = real_address(self, name)
        if name != function:
            return addr
        for owner, th in keep:  # one thunk (one count) per instance
            if owner is self:
                return ctypes.cast(th, ctypes.c_void_p).value
        proto = ctypes.CFUNCTYPE(ctypes.c_int, *_PROTO[name])
        real = proto(addr)
        calls = [0]

        def fake(*args):
            calls[0] += 1
            st = real(*args)
            return status if calls[0] >= from_call else st

        th = proto(fake)
        keep.append((self, th))
        return ctypes.cast(th, ctypes.c_void_p).value

    def raw(self, name):
        f = self._funcptr(thunk_address(self, name))
        f.restype = ctypes.c_int
        f.argtypes = None
        return f

    monkeypatch.setattr(NativeCalls, "address", thunk_address)
    monkeypatch.setattr(NativeCalls, "raw", raw)
    return keep


CASES = [  # (function, status, call from which it is returned, run status, in the message)
    ("DoStep", 1, 5, "ok", None),                    # Warning: accepted, the run goes on
    ("DoStep", 2, 5, "failed", "returned Discard at t=0.004"),  # no stop asked: a failure
    ("DoStep", 3, 20, "failed", "returned Error at t=0.019"),
    ("DoStep", 4, 20, "failed", "returned Fatal at t=0.019"),
    ("Set", 3, 10, "failed", "returned Error for inputs u=2.0 at t="),
    ("Set", 1, 10, "ok", None),
    ("Get", 3, 12, "failed", "returned Error after the step from t="),
    ("Get", 4, 12, "failed", "returned Fatal after the step from t="),
]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("function,status,from_call,run_status,text", CASES)
def test_every_status_of_every_call_is_handled_as_on_the_interpreted_path(
        faulty_fmus, monkeypatch, version, function, status, from_call, run_status, text):
    name = {"DoStep": f"fmi{version}DoStep",
            "Set": "fmi2SetReal" if version == 2 else "fmi3SetFloat64",
            "Get": "fmi2GetReal" if version == 2 else "fmi3GetFloat64"}[function]
    if version == 3 and function == "DoStep" and status == 2:
        text = "returned Discard at t=0.004"
    keep = inject(monkeypatch, name, status, from_call)
    a, c, _ = run_both(fault_diagram(faulty_fmus[("faulty_step", version)], t_fail=1.0), 0.05)
    assert keep  # the thunk was used
    assert c.status == run_status, c.reason
    if text is not None:
        assert f"{name} {text}" in c.reason and c.failed_block == "f"
    else:
        np.testing.assert_allclose(c.traces["f.y"], 2.0 * c.traces["time"], rtol=0,
                                   atol=1e-12)


# ---- the FMU's own request to stop ---------------------------------------------------------

@pytest.mark.parametrize("version", (2, 3))
def test_a_stop_request_ends_the_compiled_run_as_the_interpreted_one(types_fmus, version):
    # the Float64 ports only (the others keep their start values): the compiled path
    if version == 2:
        kw = dict(inputs=["x"], outputs=["acc", "h"])
    else:
        kw = dict(n=1, inputs=["u"], outputs=["y", "h"])

    def build():
        s = System(step=0.1)
        s.add("x", Constant(value=1.0))
        s.add("ball", FMUBlock(path=types_fmus[f"types{version}"], h=0.55, **kw))
        s.connect("x.y", f"ball.{kw['inputs'][0]}")
        return s

    assert build().blocks["ball"].kernel() is not None
    a, c, _ = run_both(build, 2.0)
    assert c.status == "terminated"
    assert "asked to stop the simulation at t=0.55" in c.reason or \
        "asked to stop the simulation at t=0.6" in c.reason
    assert c.traces["time"].iloc[-1] == pytest.approx(0.6)  # the last sample is kept
    assert c.traces["ball.h"].iloc[-1] == 0.0


# ---- what stays on the interpreted path ----------------------------------------------------

def test_typed_isolated_and_vector_fmus_stay_interpreted(types_fmus, test_fmus, faulty_fmus):
    typed = FMUBlock("t", dt=0.1, path=types_fmus["types2"])
    assert typed.kernel() is None and "other types than Float64" in typed.why_not_compiled()
    vec = FMUBlock("v", dt=0.1, path=str(test_fmus[("lagvec", 3)]))
    # vector ports compile (element locals); the loop with them is case1_muscle_fmu's
    assert any(p.width > 1 for p in vec.in_ports + vec.out_ports)
    assert vec.kernel() is not None and "y0_1 = fmu_peek" in vec.kernel().outputs

    def build():
        s = System(step=1e-3)
        s.add("u", Constant(value=2.0))
        s.add("f", FMUBlock(path=str(faulty_fmus[("faulty_step", 2)]), isolate=True))
        s.connect("u.y", "f.u")
        return s
    s = build()
    assert s.blocks["f"].kernel() is None
    r = s.run(t_end=0.01)
    assert r.ok and r.info["engine"] == "python"
    with pytest.raises(WiringError, match=r"block 'f' \(fmu\) has no kernel: it runs "
                                          "isolated"):
        build().run(t_end=0.01, engine="compiled")



# ---- case1_muscle_fmu: 15 wire motors and 2 leg plants as FMUs -----------------------------

ROOT = Path(__file__).resolve().parents[1]
MUSCLE_MOTORS = ["m_e4", "m_f4", "m_e2", "m_f2", "m_e5", "m_st_e1", "m_st_f1", "m_st_e3",
                 "m_st_f3", "m_e1", "m_f1", "m_sw_e2", "m_sw_f2", "m_e3", "m_f3"]


@pytest.mark.parametrize("case", LEG_CASES)
def test_case1_muscle_fmu_compiled_equals_interpreted_bit_for_bit(project_fmus, case):
    over, t_end = LEG_CASES[case]
    over = over + [f"{m}.path={project_fmus[('dc_motor_wire', 3)]}" for m in MUSCLE_MOTORS]
    over += [f"{p}.path={project_fmus[('leg_plant', 3)]}" for p in ("plant_st", "plant_sw")]
    loaded, _, c = run_file_both(str(ROOT / "diagrams" / "case1_muscle_fmu.yaml"), over, t_end)
    fmus = [n for n, b in loaded.system.blocks.items() if isinstance(b, FMUBlock)]
    assert len(fmus) == 17
    assert_leg_outcome(c, case, t_end)


# ---- an exception in a kernel of a diagram with FMUs ----------------------------------------

def _root(x):
    if x < 0.0:
        raise ValueError("root of a negative number")
    return math.sqrt(x)


class Root(KernelBlock, Block):
    """y = sqrt(u), raising below 0: a kernel function that raises inside the compiled loop."""

    type_name = "root_test"
    kind = "function"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    _KERNEL = Kernel(outputs="y0 = _root(u0)", functions=(_root,))


def root_diagram(path):
    def build():  # u = 1 - 80 t crosses 0 at t = 12.5 ms: the root raises at 13 ms
        s = System(step=1e-3)
        s.add("u", Ramp(offset=1.0, slope=-80.0))
        s.add("f", FMUBlock(path=str(path), tau=0.01))
        s.add("root", Root())
        s.connect("u.y", "f.u")
        s.connect("f.y", "root.u")
        return s
    return build


@pytest.mark.parametrize("version", (2, 3))
def test_a_kernel_exception_with_fmus_is_replayed_from_the_saved_fmu_states(test_fmus, version):
    # the chunk (2000 ticks) starts at t = 0: the FMU's state is set back there and the
    # interpreted loop replays it, so the failure is the interpreted loop's, at its tick
    a, c, _ = run_both(root_diagram(test_fmus[("lag", version)]), 0.05)
    assert c.status == "failed" and c.failed_block == "root"
    assert c.reason == "ValueError: root of a negative number"
    # the lag y' = (u - y)/tau follows the ramp down; it first goes negative at this sample
    y = a.traces["f.y"].to_numpy()
    assert y[-1] >= 0.0 and c.failed_at == pytest.approx(len(y) * 1e-3, abs=1e-12)
    assert "_root" in c.traceback and "ValueError" in c.traceback


@pytest.mark.parametrize("version", (2, 3))
def test_without_fmu_states_a_kernel_exception_is_reported_at_its_tick(test_fmus, version,
                                                                        monkeypatch):
    # an FMU that cannot set its state back (canGetAndSetFMUstate false): no replay; the
    # compiled loop itself says where it was (tick, block, trace row) when numba raised
    a = root_diagram(test_fmus[("lag", version)])().run(t_end=0.05, engine="python")
    monkeypatch.setattr(FMUBlock, "can_rewind", lambda self: False)
    heard = []
    monkeypatch.setattr(FMUBlock, "save_state", lambda self: heard.append(self.name))
    c = root_diagram(test_fmus[("lag", version)])().run(t_end=0.05, engine="compiled")
    assert c.info["engine"] == "compiled" and heard == []  # no state saved, no replay
    assert_same_result(a, c)  # status, time, block, reason, exception type, traces
    assert c.failed_at > 0.01 and c.failed_block == "root"
