"""``fmu`` blocks in the compiled engine (runner/fmu/compiled.py, runner/fmu/nbcalls.py)
against the interpreted ``fmu`` block: the kernel ``Kernel(fmu_outputs, fmu_update,
native=True)`` makes the same FMI calls with the same arguments, so the traces must be
bit-identical; every status the interpreted path handles (Warning, Discard, Error, Fatal on
set / doStep / get, a stop request, a non-finite output) goes back to the block's Python side
through ``Escape`` and gives the same result -- status, time, block, message, traces. The
diagrams here use small kernel blocks of their own (a constant, a ramp, a PD), so that they
test the FMU block and nothing else."""
from __future__ import annotations

import ctypes
import json
import math
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from legcosim.blocks.base import Block, Param, Port
from legcosim.blocks.kernel import Kernel, KernelBlock
from legcosim.runner.fmu.make import build as fmubuild
from legcosim.runner.engine import jit
from legcosim.runner.engine.master import System
from legcosim.runner.fmu import FMUBlock, FMUError
from legcosim.runner.fmu import compiled as cf, layout as lay
from legcosim.runner.fmu.calls import NativeCalls

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba is a dependency")
ROOT = Path(__file__).resolve().parents[1]


# ---- kernel blocks of these tests ----------------------------------------------------------

def const_outputs(p, s, u, y, t):
    """y = value (every element)."""
    for i in range(len(y)):
        y[i] = p[i]


class Const(KernelBlock, Block):
    """A constant (scalar or vector ``value``)."""

    type_name = "const_test"
    kind = "source"
    out_ports = (Port("y", "value"),)
    params = (Param("value", None, kind="vector"),)
    KERNEL = Kernel(outputs=const_outputs)

    def __init__(self, value, **kw):
        super().__init__(value=np.atleast_1d(np.asarray(value, dtype=float)), **kw)

    def pack(self):
        return [float(x) for x in self.value], []


def ramp_outputs(p, s, u, y, t):
    """y = offset + slope (t - t0) after t0, offset before."""
    d = t - p[0]
    y[0] = p[1] + p[2] * d if d > 0.0 else p[1]


class Ramp(KernelBlock, Block):
    type_name = "ramp_test"
    kind = "source"
    out_ports = (Port("y", 1),)
    params = (Param("t0", 0.0), Param("offset", 0.0), Param("slope", 1.0))
    KERNEL = Kernel(outputs=ramp_outputs)

    def pack(self):
        return [float(self.t0), float(self.offset), float(self.slope)], []


def pd_outputs(p, s, u, y, t):
    """V = clamp(Kp (r - x) - Kd v, +-V_max), r = 1 from t0 on (a position step)."""
    r = 1.0 if t >= p[0] else 0.0
    v = p[1] * (r - u[0]) - p[2] * u[1]
    y[0] = p[3] if v > p[3] else -p[3] if v < -p[3] else v


class PD(KernelBlock, Block):
    type_name = "pd_test"
    kind = "function"
    in_ports = (Port("x", 1), Port("v", 1))
    out_ports = (Port("V", 1),)
    params = (Param("t0", 0.01), Param("Kp", 30.0), Param("Kd", 0.02), Param("V_max", 24.0))
    KERNEL = Kernel(outputs=pd_outputs)

    def pack(self):
        return [float(self.t0), float(self.Kp), float(self.Kd), float(self.V_max)], []


def root_outputs(p, s, u, y, t):
    """y = sqrt(u), raising below 0 (an exception inside the compiled loop)."""
    if u[0] < 0.0:
        raise ValueError("root of a negative number")
    y[0] = math.sqrt(u[0])


class Root(KernelBlock, Block):
    type_name = "root_test"
    kind = "function"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    KERNEL = Kernel(outputs=root_outputs)


# ---- running a diagram with both engines ---------------------------------------------------

def assert_same_result(a, c):
    """The run ``c`` reproduces the run ``a``: status, failure, traces bit for bit (a twin of
    tests/_loops.py's: this module is also imported by its own subprocesses, outside the
    tests package, where a relative import fails)."""
    assert (c.status, c.failed_at, c.failed_block, c.failed_port, c.reason) == \
        (a.status, a.failed_at, a.failed_block, a.failed_port, a.reason)
    assert type(c.exception) is type(a.exception)
    assert list(a.traces.columns) == list(c.traces.columns)
    x, y = a.traces.to_numpy(), c.traces.to_numpy()
    assert x.shape == y.shape
    assert np.array_equal(x.view(np.int64), y.view(np.int64))


@pytest.fixture
def escapes(monkeypatch):
    """The calls the FMU kernels handed back to Python: ``[(block, phase, t, code)]``."""
    heard = []
    real = FMUBlock.escaped

    def escaped(self, phase, t, *u):
        heard.append((self.name, phase, t, int(self.state[lay.CODE])))
        return real(self, phase, t, *u)

    monkeypatch.setattr(FMUBlock, "escaped", escaped)
    return heard


def run_both(build, t_end, log=None):
    """Run ``build()`` interpreted and compiled (every block compiled); the same result."""
    a = build().run(t_end=t_end, engine="python", log=log)
    c = build().run(t_end=t_end, engine="compiled", log=log)
    assert a.info["engine"] == "python" and c.info["engine"] == "compiled"
    assert c.info["interpreted"] == {}
    assert_same_result(a, c)
    return a, c


def one_fmu(path, src, port="u", step=1e-3, sample_time=None, **params):
    def build():
        s = System(step=step)
        s.add("u", src())
        s.add("f", FMUBlock(path=str(path), **params), sample_time=sample_time)
        s.connect("u.y", f"f.{port}")
        return s
    return build


# ---- plain steps: scalar and vector ports, a sample period, initialization ----------------

@pytest.mark.parametrize("version", (2, 3))
def test_the_plain_step_is_compiled_and_bit_identical(test_fmus, escapes, version):
    a, c = run_both(one_fmu(test_fmus[("lag", version)], lambda: Ramp(offset=1.0, slope=-3.0),
                            tau=0.01), 0.5)
    assert c.ok and len(c.traces) == 501
    assert escapes == []  # every call of the FMU ran compiled
    # y' = (u - y)/tau follows the ramp: y -> u - tau u' = u + 0.03 after a few tau (and
    # the held input lags half a step behind the ramp: dt |u'| / 2 = 1.5e-3)
    tr = c.traces
    assert abs(tr["f.y"].iloc[-1] - (tr["u.y"].iloc[-1] + 0.03)) < 2e-3


@pytest.mark.parametrize("version", (2, 3))
def test_vector_ports_and_a_sample_period(test_fmus, escapes, version):
    a, c = run_both(one_fmu(test_fmus[("lagvec", version)], lambda: Const([1.0, -2.0]),
                            sample_time=2e-3, tau=[0.01, 0.02]), 0.3)
    assert c.ok and escapes == []
    y = c.traces[["f.y[0]", "f.y[1]"]].to_numpy()
    assert np.all(np.abs(y[-1] - [1.0, -2.0]) < 1e-3) and y[0].tolist() == [0.0, 0.0]
    # the sample period: the outputs are held over two ticks
    assert np.all(y[:-1:2] == y[1::2]) and np.all(y[1:-1:2] != y[2::2])


def motor_fmu_ref(project_fmus, version):
    """The dc_motor FMU started on its reference (its initial outputs read ``ref``: the
    initialization ends at the first outputs, in Python)."""
    def build():
        s = System(step=1e-4)
        s.add("r", Ramp(offset=0.1, slope=2.0))
        s.add("l", Const(0.3))
        s.add("m", FMUBlock(path=str(project_fmus[("dc_motor", version)]), start="reference"))
        s.connect("r.y", "m.ref")
        s.connect("l.y", "m.load")
        return s
    return build


@pytest.mark.parametrize("version", (2, 3))
def test_initialization_finished_in_python_then_compiled(project_fmus, escapes, version):
    blk = motor_fmu_ref(project_fmus, version)().blocks["m"]
    blk.setup()
    try:
        assert blk.state[lay.NEEDS_PY] == 1.0  # in initialization mode until the first outputs
    finally:
        blk.close()
    a, c = run_both(motor_fmu_ref(project_fmus, version), 0.05)
    assert c.ok and c.traces["m.x"].iloc[0] == 0.1  # x(0) = ref(0)
    assert escapes == [("m", 0, 0.0, 0)]  # the first outputs only; every step compiled


@pytest.mark.parametrize("version", (2, 3))
def test_vector_ports_read_at_initialization(project_fmus, escapes, version):
    def build():  # the leg plant started on q_init, qd_init (feedthrough at t = 0)
        s = System(step=1e-3)
        for n, v in (("tau", [0.5, -0.2]), ("F", [0.0, -10.0]), ("q0", [0.3, -0.6]),
                     ("qd0", [0.0, 0.0])):
            s.add(n, Const(v))
        s.add("p", FMUBlock(path=str(project_fmus[("leg_plant", version)]),
                            start="reference"))
        for a, b in (("tau", "tau"), ("F", "F"), ("q0", "q_init"), ("qd0", "qd_init")):
            s.connect(f"{a}.y", f"p.{b}")
        return s
    a, c = run_both(build, 0.2)
    assert c.ok and c.traces[["p.q[0]", "p.q[1]"]].iloc[0].tolist() == [0.3, -0.6]
    assert np.ptp(c.traces["p.q[0]"]) > 0.0 and escapes == [("p", 0, 0.0, 0)]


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


def motor_loop(path, sample_time=None):
    def build():  # a PD (with the 24 V limit) closing the loop around the FMU
        s = System(step=1e-4)
        s.add("pd", PD())
        s.add("load", Const(0.0))
        s.add("motor", FMUBlock(path=path, mode="voltage"), sample_time=sample_time)
        s.connect("motor.x", "pd.x")
        s.connect("motor.v", "pd.v")
        s.connect("pd.V", "motor.ref")
        s.connect("load.y", "motor.load")
        return s
    return build


@pytest.mark.parametrize("version,sample_time", [(2, None), (3, 2e-4)])
def test_motor_fmu_loop_compiled_equals_interpreted_bit_for_bit(motor_fmus, version,
                                                               sample_time):
    a, c = run_both(motor_loop(motor_fmus[version], sample_time), 0.1)
    tr = c.traces
    assert c.ok
    # the loop moved the motor to the 1 rad reference (the 24 V limit and the 5 A current
    # limit of the drive slow it down, the PD settles it), and the current stayed limited
    assert abs(tr["motor.x"].iloc[-1] - 1.0) < 0.02 and tr["motor.x"].max() > 0.9
    assert np.abs(tr["motor.i"]).max() <= 5.0 + 1e-9
    assert np.abs(tr["pd.V"]).max() == 24.0


# ---- the kernel: one compile for every FMU, cached on disk, numba only when compiling -------

_CACHE_RUN = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, {tests!r})
    from legcosim.runner.engine import jit
    from legcosim.runner.engine.master import System
    from legcosim.runner.fmu import FMUBlock
    from test_compiled_fmu import Const
    out = []
    for path in sys.argv[1:]:
        s = System(step=1e-3)
        s.add("u", Const(2.0))
        s.add("f", FMUBlock(path=path))
        s.connect("u.y", "f.u")
        r = s.run(t_end=0.01, engine="compiled")
        out.append((r.status, r.info["interpreted"], r.traces["f.y"].tolist(), dict(jit.stats)))
    print(json.dumps(out))
""")


def test_the_kernel_is_compiled_once_and_loaded_from_the_cache(test_fmus, faulty_fmus,
                                                              tmp_path):
    """Two processes with the same cache folder: the first compiles the three kernel
    functions (the FMU's two, the constant's) once for two FMUs of both versions, the second
    loads them; the FMUs' addresses are in p, so the cached code serves every instance."""
    script = _CACHE_RUN.format(tests=str(ROOT / "tests"))
    paths = [str(test_fmus[("lag", 2)]), str(faulty_fmus[("faulty_step", 3)]),
             str(test_fmus[("lag", 3)])]
    env = {**__import__("os").environ, "LEGCOSIM_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        p = subprocess.run([sys.executable, "-c", script, *paths], capture_output=True,
                           text=True, env=env, cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.strip().splitlines()[-1])

    first, second = run(), run()
    for runs in (first, second):
        assert [(st, interp) for st, interp, _y, _s in runs] == [("ok", {})] * 3
    assert first[-1][3]["compiled"] == 3 and first[-1][3]["loaded"] == 0
    assert first[0][3]["compiled"] == 3  # all three with the first FMU; none new after it
    assert second[-1][3]["compiled"] == 0 and second[-1][3]["loaded"] == 3
    assert [y for *_a, y, _s in first] == [y for *_a, y, _s in second]


def test_numba_is_imported_only_when_compiling(test_fmus, tmp_path):
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT / "tests")!r})
        from legcosim.runner.engine.master import System
        from legcosim.runner.fmu import FMUBlock
        from test_compiled_fmu import Const
        s = System(step=1e-3)
        s.add("u", Const(2.0))
        s.add("f", FMUBlock(path={str(test_fmus[("lag", 2)])!r}))
        s.connect("u.y", "f.u")
        k = s.blocks["f"].kernel()
        assert k is not None and k.native, k
        assert s.run(t_end=0.01, engine="python").ok
        print("numba" in sys.modules, "legcosim.runner.fmu.nbcalls" in sys.modules)
        k.outputs  # the compiled engine reads the functions: now nbcalls (and numba)
        print("numba" in sys.modules, "legcosim.runner.fmu.nbcalls" in sys.modules)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", "False", "True", "True"]


def test_the_layouts_of_p_and_s(test_fmus):
    from legcosim.runner.fmu import nbcalls  # (its import checks its layouts against fmu/layout.py)

    assert blk_kernel_is(nbcalls)
    for v in (2, 3):
        blk = FMUBlock("f", dt=1e-3, path=str(test_fmus[("lagvec", v)]))
        blk.setup()
        try:
            p, s = blk.arrays()
            c = blk.native()
            assert p.size == len(lay.P_NAMES) and s.tolist() == [0.0, 0.0, 0.0]
            assert (p[lay.VERSION], p[lay.DT], p[lay.NOSET]) == (v, 1e-3, 1.0)
            assert (p[lay.NVR_IN], p[lay.N_IN], p[lay.NVR_OUT], p[lay.N_OUT]) == (2, 2, 2, 2)
            assert p[lay.INST] == c.comp and p[lay.F_STEP] == c.address(c.names[1])
            assert p[lay.OUT_BUF] == ctypes.addressof(c.out_buf)
            flags = [p[i] for i in (lay.EV, lay.TERM, lay.EARLY, lay.LAST)]
            assert (all(f == 0.0 for f in flags) if v == 2 else all(f > 0.0 for f in flags))
        finally:
            blk.close()
        assert blk.state[lay.NEEDS_PY] == 1.0  # no instance: every call goes to Python


def blk_kernel_is(nbcalls) -> bool:
    k = cf.KERNEL
    return (k.outputs, k.update, k.native) == (nbcalls.fmu_outputs, nbcalls.fmu_update, True)


def test_an_address_not_exact_as_a_double_is_refused(test_fmus, monkeypatch):
    blk = FMUBlock("f", dt=1e-3, path=str(test_fmus[("lag", 2)]))
    blk.setup()
    try:
        assert blk.kernel() is not None
        monkeypatch.setattr(NativeCalls, "address", lambda self, name: 2 ** 53 + 1)
        assert "not exact as a double" in blk.why_not_compiled() and blk.kernel() is None
        with pytest.raises(FMUError, match="address of its set .* not exact as a double"):
            blk.pack()
    finally:
        blk.close()


# ---- faults of the test FMUs ---------------------------------------------------------------

@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("sample_time", (None, 2e-3))
def test_an_error_status_of_do_step_fails_the_compiled_run_as_the_interpreted_one(
        faulty_fmus, escapes, version, sample_time):
    a, c = run_both(one_fmu(faulty_fmus[("faulty_step", version)], lambda: Const(2.0),
                            sample_time=sample_time, t_fail=0.05), 0.1)
    assert c.status == "failed" and c.failed_block == "f" and c.failed_at == 0.05
    assert f"fmi{version}DoStep returned Error at t=0.05" in c.reason
    assert "simulated fault" in c.reason  # the FMU's log message, from the compiled loop
    assert escapes == [("f", 1, 0.05, 16 * lay.STEP + 3)]  # the failing doStep only
    assert len(c.traces) == 51  # the traces up to the failure: y' = 2 from 0, held
    k = 1 if sample_time is None else 2  # over the FMU's sample period
    y, t = c.traces["f.y"].to_numpy(), c.traces["time"].to_numpy()
    np.testing.assert_allclose(y, 2.0 * t[::k].repeat(k)[:len(t)], rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("kind,text", [(0, "z=nan"), (1, "z=inf"), (2, "z=-inf")])
def test_a_nonfinite_output_fails_the_compiled_run_as_the_interpreted_one(
        faulty_fmus, escapes, version, kind, text):
    a, c = run_both(one_fmu(faulty_fmus[("faulty_nan", version)], lambda: Const(2.0),
                            t_bad=0.03, kind=kind), 0.1)
    assert c.status == "failed" and c.failed_block == "f"
    assert c.failed_at == pytest.approx(0.03, abs=1e-12)
    assert f"non-finite output {text} at t=0.03" in c.reason
    assert len(c.traces) == 30 and np.isfinite(c.traces.to_numpy()).all()
    # read after the step to 0.03; raised by the next outputs, in Python
    assert [(ph, code) for _n, ph, _t, code in escapes] == [(1, 16 * lay.NONFINITE), (0, 0)]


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
    interpreted path (``NativeCalls.raw``) and the compiled one (``NativeCalls.address``, in
    p) call the same thunk, in the same order."""
    keep = []
    real_address = NativeCalls.address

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
    ("Set", 2, 7, "failed", "returned Discard for inputs u=2.0 at t="),
    ("Set", 1, 10, "ok", None),
    ("Get", 3, 12, "failed", "returned Error after the step from t="),
    ("Get", 4, 12, "failed", "returned Fatal after the step from t="),
    ("Get", 2, 12, "failed", "returned Discard after the step from t="),
]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("function,status,from_call,run_status,text", CASES)
def test_every_status_of_every_call_is_handled_as_on_the_interpreted_path(
        faulty_fmus, monkeypatch, version, function, status, from_call, run_status, text):
    name = {"DoStep": f"fmi{version}DoStep",
            "Set": "fmi2SetReal" if version == 2 else "fmi3SetFloat64",
            "Get": "fmi2GetReal" if version == 2 else "fmi3GetFloat64"}[function]
    keep = inject(monkeypatch, name, status, from_call)
    a, c = run_both(one_fmu(faulty_fmus[("faulty_step", version)], lambda: Const(2.0),
                            t_fail=1.0), 0.05)
    assert keep  # the thunk was used
    assert c.status == run_status, c.reason
    if text is not None:
        assert f"{name} {text}" in c.reason and c.failed_block == "f"
    else:
        np.testing.assert_allclose(c.traces["f.y"], 2.0 * c.traces["time"], rtol=0,
                                   atol=1e-12)


# ---- the FMU's own request to stop, and other doStep outcomes of the types FMUs ------------

def ball(types_fmus, version, **params):
    # the Float64 ports only (the others keep their start values): the compiled path
    if version == 2:
        kw = dict(inputs=["x"], outputs=["acc", "h"])
    else:
        kw = dict(n=1, inputs=["u"], outputs=["y", "h"])

    def build():
        s = System(step=0.1)
        s.add("x", Const(1.0))
        s.add("ball", FMUBlock(path=types_fmus[f"types{version}"], **kw, **params))
        s.connect("x.y", f"ball.{kw['inputs'][0]}")
        return s
    return build


@pytest.mark.parametrize("version", (2, 3))
def test_a_stop_request_ends_the_compiled_run_as_the_interpreted_one(types_fmus, escapes,
                                                                     version):
    assert ball(types_fmus, version, h=0.55)().blocks["ball"].kernel() is not None
    a, c = run_both(ball(types_fmus, version, h=0.55), 2.0)
    assert c.status == "terminated" and c.failed_block == "ball"
    assert f"asked to stop the simulation at t={'0.55' if version == 2 else '0.6'}" in c.reason
    assert c.traces["time"].iloc[-1] == pytest.approx(0.6)  # the last sample is kept
    assert c.traces["ball.h"].iloc[-1] == 0.0
    # the step that asked; then the last sample's outputs and the update that ends the run
    assert [(ph, code) for _n, ph, _t, code in escapes] == [
        (1, 16 * lay.STEP + (2 if version == 2 else 0)), (0, 0), (1, 0)]


@pytest.mark.parametrize("version", (2, 3))
def test_a_stop_request_in_the_last_step(types_fmus, version):
    a, c = run_both(ball(types_fmus, version, h=1.95), 2.0)
    assert c.status == "terminated" and c.failed_at == pytest.approx(2.0)
    assert len(c.traces) == 21 and c.traces["ball.h"].iloc[-1] == 0.0


@pytest.mark.parametrize("version,status", [(2, 2), (2, 3), (3, 2), (3, 3)])
def test_a_stop_request_whose_outputs_cannot_be_read_keeps_the_last_ones(
        types_fmus, monkeypatch, version, status):
    """The get after a stop request (the 7th) fails: the outputs of the step before stay
    the last sample -- those of the last compiled step, which the Python side takes up when
    the kernel escapes."""
    inject(monkeypatch, "fmi2GetReal" if version == 2 else "fmi3GetFloat64", status, 7)
    a, c = run_both(ball(types_fmus, version, h=0.55), 2.0)
    assert c.status == "terminated" and len(c.traces) == 7
    h = c.traces["ball.h"].to_numpy()
    assert h[-1] == h[-2] > 0.0


def test_a_discard_without_a_stop_request_fails_at_that_step(types_fmus):
    a, c = run_both(ball(types_fmus, 2, h=0.55, ask_stop=False), 2.0)
    assert c.status == "failed" and c.failed_at == pytest.approx(0.5)
    assert "fmi2DoStep returned Discard at t=0.5, dt=0.1 without asking to stop" in c.reason


@pytest.mark.parametrize("on_zero,text", [
    (1, "fmi3DoStep returned Discard at t=0.5, dt=0.1 without asking to stop"),
    (2, "fmi3DoStep returned OK with earlyReturn = true at t=0.5")])
def test_fmi3_discard_and_an_early_return_that_was_not_allowed(types_fmus, on_zero, text):
    a, c = run_both(ball(types_fmus, 3, h=0.55, on_zero=on_zero), 2.0)
    assert c.status == "failed" and c.failed_at == pytest.approx(0.5) and text in c.reason


# ---- an exception in a kernel of a diagram with FMUs ----------------------------------------

@pytest.mark.parametrize("version", (2, 3))
def test_a_kernel_exception_with_fmus_is_reported_at_its_tick(test_fmus, version):
    def build():  # u = 1 - 80 t crosses 0 at t = 12.5 ms; the lag follows it down
        s = System(step=1e-3)
        s.add("u", Ramp(offset=1.0, slope=-80.0))
        s.add("f", FMUBlock(path=str(test_fmus[("lag", version)]), tau=0.01))
        s.add("root", Root())
        s.connect("u.y", "f.u")
        s.connect("f.y", "root.u")
        return s

    # no replay: the compiled loop knows the tick and the block, as the interpreted one
    a, c = run_both(build, 0.05)
    assert c.status == "failed" and c.failed_block == "root"
    assert c.reason == "ValueError: root of a negative number"
    y = a.traces["f.y"].to_numpy()
    assert y[-1] >= 0.0 and c.failed_at == pytest.approx(len(y) * 1e-3, abs=1e-12)


# ---- what stays on the interpreted path ----------------------------------------------------

def test_typed_and_isolated_fmus_are_called_in_python(types_fmus, faulty_fmus):
    typed = FMUBlock("t", dt=0.1, path=types_fmus["types2"])
    assert typed.kernel() is None and "other types than Float64" in typed.why_not_compiled()
    build = one_fmu(faulty_fmus[("faulty_step", 2)], lambda: Const(2.0), isolate=True)
    assert build().blocks["f"].kernel() is None
    a = build().run(t_end=0.01, engine="python")
    c = build().run(t_end=0.01, engine="compiled")
    assert c.ok and c.info["engine"] == "compiled"
    assert c.info["interpreted"] == {"f": "it runs isolated in a worker process"}
    assert_same_result(a, c)


# ---- case1_muscle_fmu: 15 wire motors and 2 leg plants as FMUs -----------------------------

MUSCLE_MOTORS = ["m_e4", "m_f4", "m_e2", "m_f2", "m_e5", "m_st_e1", "m_st_f1", "m_st_e3",
                 "m_st_f3", "m_e1", "m_f1", "m_sw_e2", "m_sw_f2", "m_e3", "m_f3"]


@pytest.mark.parametrize("case", ["holds", "fails"])
def test_case1_muscle_fmu_compiled_equals_interpreted_bit_for_bit(project_fmus, case):
    from legcosim.runner.api import library as api

    from ._loops import LEG_CASES, assert_leg_outcome

    over, t_end = LEG_CASES[case]
    over = over + [f"{m}.path={project_fmus[('dc_motor_wire', 3)]}" for m in MUSCLE_MOTORS]
    over += [f"{p}.path={project_fmus[('leg_plant', 3)]}" for p in ("plant_st", "plant_sw")]
    path = str(ROOT / "diagrams" / "case1_muscle_fmu.yaml")
    loaded, a = api.run(path, overrides=over, t_end=t_end, engine="python")
    _, c = api.run(path, overrides=over, t_end=t_end, engine="compiled")
    assert c.info["engine"] == "compiled" and c.info["interpreted"] == {}
    assert_same_result(a, c)
    fmus = [n for n, b in loaded.system.blocks.items() if isinstance(b, FMUBlock)]
    assert len(fmus) == 17
    assert_leg_outcome(c, case, t_end)
