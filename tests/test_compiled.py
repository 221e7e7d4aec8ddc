"""The compiled step loop (numba) against the interpreted one: the same kernel functions, so
the traces must be bit-identical; plus what the user sees (own blocks, blocks numba cannot
compile, NaN, state, the per-function cache)."""
from __future__ import annotations

import math
import os
import sys
import textwrap

import numpy as np
import pytest

from legcosim.blocks.generic import (Clock, Constant, DiscreteStateSpace, Gain, Ramp, Sine,
                                     StateSpace, Sum, TransferFunction)
from legcosim.runner.engine import jit
from legcosim.runner.engine.master import System

from ._loops import assert_same_result, pd_loop, run_both

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba is a dependency")

# Table 4.2 motor (theta, omega, i) under a PD on the angle, as in bench/motor_loop.py
J, b, Kt, Ke, L, R = 1.34e-5, 3.5077e-6, 0.0302, 0.0302, 0.08e-3, 0.316
A = [[0.0, 1.0, 0.0], [0.0, -b / J, Kt / J], [0.0, -Ke / L, -R / L]]


def motor_loop(pid=None, sample_time=None):
    return pd_loop(StateSpace(A=A, B=[[0.0], [0.0], [1.0 / L]], C=[[1.0, 0.0, 0.0]]),
                   pid=pid, sample_time=sample_time)


@pytest.mark.parametrize("pid", [
    dict(Kp=10.0, Kd=0.02, Tf=2e-4),
    dict(Kp=10.0, Ki=50.0, Kd=0.02, Tf=2e-4, lower=-5.0, upper=5.0),                   # clamp
    dict(Kp=10.0, Ki=50.0, Kd=0.02, lower=-5.0, upper=5.0, antiwindup="backcalc"),
    dict(Kp=10.0, Ki=50.0, lower=-5.0, upper=5.0, antiwindup="none"),
])
def test_motor_loop_compiled_equals_interpreted_bit_for_bit(pid):
    a, c, sc = run_both(lambda: motor_loop(pid), 0.1)
    assert a.ok and c.info["interpreted"] == {}
    # the loop settles on the reference (a physical check that both paths ran the loop)
    assert abs(c.traces["motor.y"].iloc[-1] - 1.0) < 0.05
    # the PID's integral is the block's state after a compiled run
    if pid.get("Ki"):
        assert sc.blocks["pd"].integral != 0.0


def test_multirate_sources_and_linear_blocks_compiled_equal_interpreted():
    def build():
        s = System(step=1e-3)
        s.add("clk", Clock())
        s.add("sin", Sine(amplitude=2.0, freq=3.0, phase=0.1, offset=0.5))
        s.add("ramp", Ramp(t0=0.2, slope=-1.5, offset=0.3))
        s.add("c", Constant(value=0.25))
        s.add("sum", Sum(signs="+-+-"))
        s.add("g", Gain(K=1.5), sample_time=5e-3)
        s.add("lag", StateSpace(A=[[-3.0]], B=[[3.0]], C=[[1.0]], D=[[0.1]]))
        s.add("osc", DiscreteStateSpace(Ad=[[0.9, 0.1], [-0.1, 0.9]], Bd=[[0.0], [1.0]],
                                        Cd=[[1.0, 0.0]]), sample_time=2e-3)
        s.add("tf", TransferFunction(num=[1.0], den=[1.0, 2.0, 5.0]))
        s.connect("clk.t", "sum.u1")
        s.connect("sin.y", "sum.u2")
        s.connect("ramp.y", "sum.u3")
        s.connect("c.y", "sum.u4")
        s.connect("sum.y", "g.u")
        s.connect("g.y", "lag.u")
        s.connect("lag.y", "osc.u")
        s.connect("osc.y", "tf.u")
        return s
    a, c, _ = run_both(build, 1.0)
    assert a.ok and c.info["interpreted"] == {}
    # the first-order lag y = x + 0.1 u: a finite, non-trivial response
    assert np.ptp(c.traces["tf.y"]) > 0.0


def test_a_non_finite_output_fails_the_compiled_run_like_the_interpreted_one():
    def build():
        s = System(step=1e-3)
        s.add("r", Ramp(t0=0.0, slope=1.0, offset=0.0))
        s.add("big", Gain(K=1e308))
        s.add("over", Gain(K=4.0))
        s.connect("r.y", "big.u")
        s.connect("big.y", "over.u")
        return s
    a, c, _ = run_both(build, 1.0, log=["r.y"])
    # 1e308 * r overflows once 4 r 1e308 > max double, r > 0.449...: at t = 0.45 s
    assert c.status == "failed" and c.failed_block == "over" and c.failed_port == "y"
    assert c.failed_at == pytest.approx(0.45)


OWN = '''
import math

import numpy as np

from legcosim.blocks.base import Block, Param, Port
from legcosim.blocks.kernel import Kernel, KernelBlock, KernelStateBlock


def leak_outputs(p, s, u, y, t):
    """y = x"""
    y[0] = s[0]


def leak_update(p, s, u, t):
    """x' = -a x + u over one step, exactly: x <- e x + (1 - e) u / a with e = exp(-a dt)"""
    s[0] = p[1] * s[0] + (1.0 - p[1]) * u[0] / p[0]


class Leak(KernelStateBlock, Block):
    type_name = "own_leak"
    kind = "stateful"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    params = (Param("a", 2.0),)
    KERNEL = Kernel(leak_outputs, leak_update)

    def pack(self):
        return [self.a, math.exp(-self.a * self.dt)], [0.0]


def opaque_outputs(p, s, u, y, t):
    y[0] = float(str(u[0]))  # a Python object: numba cannot compile this


class Opaque(KernelBlock, Block):
    type_name = "own_opaque"
    in_ports = (Port("u", 1),)
    out_ports = (Port("y", 1),)
    KERNEL = Kernel(opaque_outputs)


def norm_outputs(p, s, u, y, t):
    """y = |A u| for the 2x2 matrix A in p: a temporary array (numba's reference counting)"""
    v = p.reshape(2, 2) @ np.ascontiguousarray(u)
    y[0] = math.sqrt(v[0] * v[0] + v[1] * v[1])


class Norm(KernelBlock, Block):
    type_name = "own_norm"
    in_ports = (Port("u", 2),)
    out_ports = (Port("y", 1),)
    params = (Param("A", [[3.0, 0.0], [0.0, 4.0]], kind="matrix"),)
    KERNEL = Kernel(norm_outputs)

    def pack(self):
        return list(np.asarray(self.A, dtype=float).ravel()), []


class Plain(Block):  # no kernel: Python methods only
    type_name = "own_plain"
    in_ports = (Port("u", 2),)
    out_ports = (Port("y", 2),)

    def outputs(self, t, u):
        return (2.0 * u,)
'''


@pytest.fixture
def own(tmp_path, monkeypatch):
    """A user's block module in a file of its own, with a private kernel cache."""
    monkeypatch.setenv("LEGCOSIM_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "own_blocks_mod.py").write_text(textwrap.dedent(OWN))
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("own_blocks_mod", None)
    import own_blocks_mod
    yield own_blocks_mod
    sys.modules.pop("own_blocks_mod", None)


def test_a_users_block_compiles_once_and_a_new_diagram_of_it_compiles_nothing(own):
    def chain(n):
        s = System(step=1e-3)
        s.add("u", Constant(value=1.0))
        prev = "u.y"
        for i in range(n):
            s.add(f"l{i}", own.Leak(a=1.0 + i))
            s.connect(prev, f"l{i}.u")
            prev = f"l{i}.y"
        return s
    heard = []
    before = dict(jit.stats)
    a, c, _ = run_both(lambda: chain(2), 1.0)
    assert c.info["interpreted"] == {}
    # x(1) of the first leak: (1 - exp(-1)) / 1, exactly the discrete step's value
    assert c.traces["l0.y"].iloc[-1] == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)
    compiled = jit.stats["compiled"] - before["compiled"]
    assert compiled >= 1
    # another structure (five blocks, other wiring): nothing new to compile, no message
    before = dict(jit.stats)
    r = chain(5).run(t_end=0.5, notify=heard.append)
    assert r.info["engine"] == "compiled" and not r.info["compiled_now"] and heard == []
    assert jit.stats["compiled"] == before["compiled"]


def test_blocks_numba_cannot_compile_or_without_kernel_run_in_python_and_are_named(own):
    def build():
        s = System(step=1e-3)
        s.add("v", Constant(value=[1.0, 2.0]))
        s.add("g", own.Plain())
        s.add("c", Constant(value=0.5))
        s.add("o", own.Opaque())
        s.add("l", own.Leak())
        s.connect("v.y", "g.u")
        s.connect("c.y", "o.u")
        s.connect("o.y", "l.u")
        return s
    a, c, _ = run_both(build, 0.05)
    assert set(c.info["interpreted"]) == {"g", "o"}
    assert "no kernel" in c.info["interpreted"]["g"]
    assert "numba cannot compile" in c.info["interpreted"]["o"]
    assert list(c.traces["g.y[1]"].unique()) == [4.0]
    assert list(c.traces["o.y"].unique()) == [0.5]


def test_a_kernel_that_makes_arrays_compiles_with_reference_counting(own):
    """Kernels are compiled without numba's reference counting when they can be (the arrays
    they get are never theirs to count); one that makes a temporary array needs it, and gets
    it: it compiles and computes what Python does."""
    def build():
        s = System(step=1e-3)
        s.add("v", Constant(value=[1.0, -2.0]))
        s.add("n", own.Norm())
        s.connect("v.y", "n.u")
        return s
    a, c, _ = run_both(build, 0.2)
    assert c.info["interpreted"] == {}
    assert list(c.traces["n.y"].unique()) == [math.sqrt(3.0 ** 2 + 8.0 ** 2)]


def test_the_kernel_cache_is_keyed_by_source_and_survives_the_process(own, tmp_path):
    import subprocess

    script = textwrap.dedent(f'''
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from legcosim.runner.engine import jit
        import own_blocks_mod as m
        jit.address(m.leak_outputs, "outputs"); jit.address(m.leak_update, "update")
        print(jit.stats["compiled"], jit.stats["loaded"])
    ''')
    env = {**__import__("os").environ}
    run = lambda: subprocess.run([sys.executable, "-c", script], env=env, check=True,  # noqa: E731
                                 capture_output=True, text=True).stdout.split()
    assert run() == ["2", "0"]       # a cold cache: both compiled
    assert run() == ["0", "2"]       # a new process: both loaded
    d1 = jit.digest(own.leak_update)
    src = (tmp_path / "own_blocks_mod.py").read_text()
    (tmp_path / "own_blocks_mod.py").write_text(src.replace("(1.0 - p[1]) * u[0]",
                                                            "(1.0 - p[1]) * (u[0] + 0.0)"))
    assert run() == ["1", "1"]       # the edited function alone compiles again
    sys.modules.pop("own_blocks_mod", None)
    import own_blocks_mod
    assert jit.digest(own_blocks_mod.leak_update) != d1


def test_a_corrupt_cache_entry_is_rebuilt_and_a_shared_cache_folder_refused(own, tmp_path,
                                                                            monkeypatch):
    """A truncated cache file is deleted and compiled again, with one line; a cache folder
    that others may write to is not used (a planted entry would run as this user's code)."""
    import subprocess

    script = textwrap.dedent(f'''
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from legcosim.runner.engine import jit
        import own_blocks_mod as m
        jit.address(m.leak_update, "update")
        print(jit.stats["compiled"], jit.stats["loaded"], "|".join(jit.notes))
    ''')
    run = lambda: subprocess.run([sys.executable, "-c", script], check=True,  # noqa: E731
                                 capture_output=True, text=True).stdout.strip()
    assert run().startswith("1 0")
    cache = tmp_path / "cache"
    files = sorted((cache / "kernels").rglob("*.nb*"))
    assert files
    for f in files:
        f.write_bytes(f.read_bytes()[:7])  # truncated (a full disk, a kill while writing)
    out = run()  # the seal (the files' SHA-256) no longer matches: never handed to numba
    assert out.startswith("1 0") and "did not match" in out and "compiled it again" in out
    assert run().startswith("0 1")  # rebuilt: loaded again
    cache.chmod(0o777)
    try:
        out = run()
        assert out.startswith("1 0") and "writable by other users" in out
    finally:
        cache.chmod(0o700)
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # (only root can give a folder away)
        os.chown(cache, 65534, -1)
        try:
            out = run()
            assert out.startswith("1 0") and "belongs to another user" in out
        finally:
            os.chown(cache, 0, -1)


def test_the_step_loops_cache_entry_is_sealed_and_a_bad_one_rebuilt(tmp_path):
    """The generic loop's own cache entry is sealed as the kernels' are: a truncated or
    planted file is deleted and the loop compiled again (one line), never loaded; the run
    is the same."""
    import subprocess

    env = dict(os.environ, LEGCOSIM_CACHE_DIR=str(tmp_path / "cache"))
    script = textwrap.dedent('''
        from legcosim.blocks.generic import Constant, Gain
        from legcosim.runner.engine import jit
        from legcosim.runner.engine.master import System
        s = System(step=1e-3)
        s.add("c", Constant(value=1.5))
        s.add("g", Gain(K=2.0))
        s.connect("c.y", "g.u")
        r = s.run(t_end=0.01, notify=print)
        print(r.info["engine"], r.traces["g.y"].iloc[-1], "|".join(jit.notes))
    ''')
    run = lambda: subprocess.run([sys.executable, "-c", script], check=True, env=env,  # noqa: E731
                                 capture_output=True, text=True).stdout.strip()
    first = run()
    assert first.endswith("compiled 3.0")
    loop = tmp_path / "cache" / "loop"
    files = sorted(p for p in loop.rglob("*.nb*"))
    assert files and len(list(loop.rglob("legcosim.sha256"))) == 1
    for f in files:
        f.write_bytes(f.read_bytes()[:7])  # truncated (a full disk, a kill while writing)
    out = run()
    assert "the cached step loop did not match" in out and out.endswith("compiled 3.0")
    assert run().endswith("compiled 3.0") and "cached step loop" not in run()


def test_a_planted_or_altered_cache_entry_is_never_loaded(own, tmp_path):
    """Each kernel's cache folder carries the SHA-256 of its files, written when numba wrote
    them and checked before numba reads (unpickles) anything: an index replaced by a pickle
    that runs code, an entry altered to compute something else or a file added beside it is
    deleted and compiled again, with one line; the result is the kernel's own."""
    import pickle
    import subprocess

    script = textwrap.dedent(f'''
        import sys
        import numpy as np
        sys.path.insert(0, {str(tmp_path)!r})
        from legcosim.runner.engine import jit
        import own_blocks_mod as m
        jit.address(m.leak_update, "update")
        s = np.array([1.0]); p = np.array([2.0, 0.25]); u = np.array([3.0])
        jit._DONE[(id(m.leak_update), "update")][1](p, s, u, 0.0)  # the compiled kernel
        assert s[0] == 0.25 * 1.0 + 0.75 * 3.0 / 2.0, s  # e x + (1 - e) u / a
        print(jit.stats["compiled"], jit.stats["loaded"], "|".join(jit.notes))
    ''')
    run = lambda: subprocess.run([sys.executable, "-c", script], check=True,  # noqa: E731
                                 capture_output=True, text=True, cwd=tmp_path).stdout.strip()
    assert run().startswith("1 0")
    folder = next((tmp_path / "cache" / "kernels").iterdir())
    assert (folder / jit.SEAL).exists()
    assert run().startswith("0 1")  # sealed: loaded

    class Plant:
        def __reduce__(self):
            return (__import__("os").mkdir, (str(tmp_path / "PWNED"),))

    index = next(folder.glob("*.nbi"))
    index.write_bytes(pickle.dumps(Plant()))  # under the name numba would load
    out = run()
    assert out.startswith("1 0") and "did not match the hashes" in out, out
    assert not (tmp_path / "PWNED").exists()
    assert run().startswith("0 1")  # the rebuilt entry is sealed again

    data = next(folder.glob("*.nbc"))
    b = bytearray(data.read_bytes())
    b[len(b) // 2] ^= 0xFF  # something else than what was compiled
    data.write_bytes(bytes(b))
    out = run()
    assert out.startswith("1 0") and "compiled it again" in out, out

    (folder / "extra.py").write_text("raise SystemExit('planted')\n")  # a file added
    out = run()
    assert out.startswith("1 0") and "did not match" in out, out
    assert not (folder / "extra.py").exists()

    (folder / jit.SEAL).unlink()  # an entry without its record (a kill before the seal)
    out = run()
    assert out.startswith("1 0") and "had no record" in out, out


def test_concurrent_runs_filling_one_cache_entry_are_safe(own, tmp_path):
    """Two processes compile the same kernel into a cold cache at once; both get the
    kernel's own result, and a third finds one whole entry (loads it, or, if the two wrote
    different bytes, rebuilds it with one line): never a hang, an error or a wrong value."""
    import subprocess

    script = textwrap.dedent(f'''
        import sys
        import numpy as np
        sys.path.insert(0, {str(tmp_path)!r})
        from legcosim.runner.engine import jit
        import own_blocks_mod as m
        jit.address(m.leak_update, "update")
        s = np.array([1.0]); p = np.array([2.0, 0.25]); u = np.array([3.0])
        jit._DONE[(id(m.leak_update), "update")][1](p, s, u, 0.0)
        assert s[0] == 1.375, s
        print(jit.stats["compiled"], jit.stats["loaded"], "|".join(jit.notes))
    ''')
    start = lambda: subprocess.Popen([sys.executable, "-c", script],  # noqa: E731
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    a, b = start(), start()
    for p in (a, b):
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        assert out.split()[:2] in (["1", "0"], ["0", "1"]), out
    c = start()
    out, err = c.communicate(timeout=300)
    assert c.returncode == 0, err
    assert out.startswith("0 1") or (out.startswith("1 0") and "compiled it again" in out), out
