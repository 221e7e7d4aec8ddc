"""Run time of the FMUs that ``legcosim export-fmu`` writes (FMI 2.0 co-simulation, pythonfmu).

An exported FMU holds no model code of its own: its ``resources/`` folder has one small script
that names the block class, the parameter values and the variable table (``SPEC``), and its
binary is pythonfmu's generic one, which runs that script in the Python interpreter of the
process that loads the FMU. The script imports this module, so at run time the FMU needs:

* the exporting Python: in a Python process (fmpy, legcosim) the same Python version, in any
  other host (fmusim, a C master) its shared libpython, which the FMU's binary links and
  starts (runner/fmu/export/binary.py; without a C compiler or a shared libpython at export, the
  binary is pythonfmu's alone and needs a Python process), and
* ``legcosim`` (this package, with numpy and scipy) and ``pythonfmu`` importable: the FMU
  runs the block's code from the installed legcosim, not a copy; a process that cannot import
  them gets the exporting environment's site folders added to ``sys.path``. ``SPEC`` records the legcosim
  version that exported it; a different version at run time is logged as a warning.

Protocol (the engine's, see ``runner/engine/master.py``): at tick k the block's outputs are
``outputs(t_k, u_k)``, then ``update(t_k, u_k)`` advances it to t_{k+1}.

* Getting an output computes ``outputs(t_k, u)`` from the inputs set so far and leaves the
  block as it was (a getter never changes the block: blocks may change state in ``outputs``,
  e.g. a motor that starts on its reference): a block whose outputs are its kernel's gets its
  state array back (a kernel block's whole state, ``blk.state``), any other block is called on
  a copy. A function block's outputs therefore follow its inputs at the same communication
  point (direct feedthrough, declared in ModelStructure), a stateful block's do not.
* ``doStep(t_k, h)`` calls the block's own ``outputs(t_k, u)`` and ``update(t_k, u)`` and moves
  to tick k+1. Time is kept as an integer tick: t_k = t_start + k*dt, whatever the master's
  floating-point sum of step sizes.

``substeps`` (parameter, default 1) lets a Jacobi master that delays every connection by one
communication step (``fmpy.ssp.simulate_ssp`` does) reproduce the engine: with the master's
step dt/substeps, the block recomputes its outputs from the latest inputs on every
communication step and runs ``outputs``/``update`` only on the last one of each tick. A chain of
n direct-feedthrough blocks settles after n communication steps, so ``substeps`` one more than
the longest such chain gives the engine's values exactly (see ``runner.fmu.export.ssp``).

``dt`` (parameter): the block's sample period. 0 (default) takes it from the first doStep
(step size x substeps); the initial outputs before that step are computed with the
DefaultExperiment step size, and the block is set up again with the real period (its state
is still the initial one) before its first update.
"""
from __future__ import annotations

import copy
import importlib
import math

import numpy as np
from pythonfmu import Fmi2Slave as _PyFmi2Slave
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

from legcosim.blocks.kernel import KernelBlock

__all__ = ["BlockCore", "BlockSlave"]

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class BlockCore:
    """What a legcosim block behind an FMI co-simulation interface does, whatever the FMI
    version: :class:`BlockSlave` (FMI 2.0, pythonfmu) and
    :class:`legcosim.runner.fmu.export.slave3.BlockSlave3` (FMI 3.0, pythonfmu3) add the
    version's variable classes (:meth:`_variable`) and status codes (``_STATUS``)."""

    SPEC: dict = {}
    _STATUS = Fmi2Status

    def _variable(self, vtype: str, name: str, causality: str, getter, setter) -> None:
        from pythonfmu.enums import Fmi2Causality
        self.register_variable(_TYPES[vtype](name, causality=Fmi2Causality[causality],
                                             getter=getter, setter=setter), nested=False)

    def _before_variables(self) -> None:
        """Variables registered before the block's (FMI 3.0: the independent time)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        spec = self.SPEC
        self.modelName = spec["model_identifier"]
        self.description = spec.get("description")
        self._params = dict(spec["fixed"])           # block parameters not exposed
        self._exposed: dict = {}                     # name -> value (vectors as lists)
        self._in_w = [w for _n, w in spec["inputs"]]
        self._u = [0.0 if w == 1 else np.zeros(w) for w in self._in_w]
        self._dt_param = 0.0
        self._substeps = 1
        self._t0 = 0.0
        self._blk = None
        self._y = None          # cached outputs for the current inputs and tick
        self._k = 0             # tick
        self._j = 0             # communication step within the tick
        self._stepped = False
        self._broken: str | None = None
        self._given: set = set()  # required parameters set since instantiation
        self._before_variables()
        for var in spec["variables"]:
            self._register(var)

    # -- variables --------------------------------------------------------------------------
    def _register(self, var: dict) -> None:
        what = var["target"]
        kind = what[0]
        conv = _CONVERT[var["type"]]
        getter = setter = None
        if kind == "param":
            name, idx = what[1], what[2]
            if idx is None:
                self._exposed[name] = conv(var["start"])

                def getter(n=name):
                    return self._exposed[n]

                def setter(v, n=name, c=conv):
                    self._exposed[n] = c(v)
                    self._given.add(n)
            else:
                self._exposed.setdefault(name, [0.0] * what[3])[idx] = float(var["start"])

                def getter(n=name, i=idx):
                    return self._exposed[n][i]

                def setter(v, n=name, i=idx):
                    self._exposed[n][i] = float(v)
                    self._given.add(n)
        elif kind in ("dt", "substeps"):  # the slave's own parameters
            attr, conv = ("_dt_param", float) if kind == "dt" else ("_substeps", int)
            setattr(self, attr, conv(var["start"]))

            def getter(a=attr):
                return getattr(self, a)

            def setter(v, a=attr, c=conv):
                setattr(self, a, c(v))
        elif kind == "in":
            port, idx = what[1], what[2]
            if self._in_w[port] == 1:
                def getter(p=port):
                    return self._u[p]

                def setter(v, p=port):
                    self._u[p] = float(v)
                    self._y = None
            else:
                def getter(p=port, i=idx):
                    return float(self._u[p][i])

                def setter(v, p=port, i=idx):
                    self._u[p][i] = v
                    self._y = None
        elif kind == "out":
            port, idx = what[1], what[2]
            scalar = spec_width(self.SPEC, port) == 1

            def getter(p=port, i=idx, s=scalar):
                y = self._outputs()[p]
                return float(y) if s else float(y[i])
        else:  # pragma: no cover - written by export_fmu
            raise ValueError(f"unknown variable target {what!r}")
        causality = {"param": "parameter", "dt": "parameter", "substeps": "parameter",
                     "in": "input", "out": "output"}[kind]
        self._variable(var["type"], var["name"], causality, getter, setter)

    # -- the block --------------------------------------------------------------------------
    def _build(self, dt: float) -> None:
        spec = self.SPEC
        if spec.get("source"):  # the user's own block type, from its file in resources/
            import os

            from legcosim.runner.loader.includes import load_python
            path = os.path.join(str(self.resources), "legcosim_blocks", spec["source"])
            cls = next(c for c in load_python(path, path, None)
                       if c.type_name == spec["type"])
        else:
            cls = getattr(importlib.import_module(spec["module"]), spec["class"])
        values = dict(self._params)
        values.update(self._exposed)
        blk = cls(name=self.instance_name or spec["type"], dt=dt, **values)
        ins, outs = blk.widths(list(self._in_w))
        want_out = [w for _n, w in spec["outputs"]]
        if [int(w) for w in ins] != self._in_w or [int(w) for w in outs] != want_out:
            raise ValueError(f"the parameter values give port widths {list(ins)} -> "
                             f"{list(outs)}, but the FMU was exported with {self._in_w} -> "
                             f"{want_out}; export it again with these values (--set)")
        blk.in_widths = [int(w) for w in ins]
        blk.out_widths = [int(w) for w in outs]
        blk.setup()
        self._blk = blk
        self._y = None

    def _time(self) -> float:
        return self._t0 + self._k * self._blk.dt

    def _outputs(self):
        if self._y is None:
            if self._blk is None:  # before or after a failed initialization: no values
                nan = math.nan if self._broken else 0.0
                return [nan if w == 1 else np.full(w, nan) for _n, w in self.SPEC["outputs"]]
            try:
                y = self._peek(self._time())
            except Exception as e:  # noqa: BLE001 - reported through the log, outputs NaN
                self._error(f"outputs at t = {self._time()!r}", e)
                return [math.nan if w == 1 else np.full(w, math.nan)
                        for _n, w in self.SPEC["outputs"]]
            self._y = list(y)
        return self._y

    def _peek(self, t):
        """The block's outputs at ``t`` for the inputs set so far, the block left as it was: a
        block whose outputs are its kernel's gets its state array back (all that a kernel's
        ``outputs(p, s, u, y, t)`` can change), any other block is called on a copy."""
        blk = self._blk
        if not _kernel_outputs(blk):
            return copy.deepcopy(blk).outputs(t, *self._u)
        s = blk.state  # (the live array: made again at each setup)
        saved = s.copy()
        try:
            return blk.outputs(t, *self._u)
        finally:
            s[:] = saved

    # -- FMI --------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time or 0.0)

    # pythonfmu turns an exception raised here into fmi2Fatal (after which fmpy may crash when
    # it frees the instance): failures are logged with status Error instead, the getters then
    # give NaN and doStep returns Error, with the message in the FMU's log. (pythonfmu's
    # binary passes messages, errors included, only when the FMU was instantiated with
    # loggingOn: the `fmu` block's `logging: true`.)
    def _error(self, what: str, e: BaseException) -> None:
        self._broken = f"{what}: {type(e).__name__}: {e}"
        self.log(self._broken, self._STATUS.error)

    def exit_initialization_mode(self):
        self._broken = None
        try:
            self._exit_initialization()
        except Exception as e:  # noqa: BLE001 - reported through the FMU log
            self._blk = None
            self._error("initialization failed", e)

    def _exit_initialization(self):
        spec = self.SPEC
        try:
            from importlib.metadata import version
            have = version("legcosim")
        except Exception:  # noqa: BLE001 - an uninstalled checkout
            have = "unknown"
        if have != spec.get("legcosim_version"):
            self.log(f"exported with legcosim {spec.get('legcosim_version')}, running with "
                     f"{have}", self._STATUS.warning)
        missing = [n for n in spec.get("required", ()) if n not in self._given]
        if missing:
            raise ValueError(f"required parameter(s) {', '.join(missing)} not set")
        if self._substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {self._substeps}")
        dt = self._dt_param if self._dt_param > 0 else float(spec["default_step"]) * \
            self._substeps
        self._build(dt)
        self._k = self._j = 0
        self._stepped = False

    def do_step(self, current_time, step_size):
        if self._broken is not None or self._blk is None:
            self.log(self._broken or "doStep before initialization", self._STATUS.error)
            return False
        try:
            return self._do_step(current_time, step_size)
        except Exception as e:  # noqa: BLE001 - a block error or a StopSimulation
            self._error(f"doStep at t = {current_time!r}", e)
            return False

    def _do_step(self, current_time, step_size):
        blk = self._blk
        n = self._substeps
        if not self._stepped:
            self._stepped = True
            dt = self._dt_param if self._dt_param > 0 else step_size * n
            if dt != blk.dt:  # the real sample period: set up again (still the initial state)
                blk.dt = dt
                blk.setup()
                self._y = None
        dt = blk.dt
        if not math.isclose(step_size * n, dt, rel_tol=1e-9):
            self.log(f"communication step {step_size!r} does not match the sample period "
                     f"dt = {dt!r} / substeps = {n}", self._STATUS.error)
            return False
        expect = self._t0 + (self._k + self._j / n) * dt
        if abs(current_time - expect) > 1e-6 * dt / n:
            self.log(f"communication point {current_time!r} out of sequence (expected "
                     f"{expect!r})", self._STATUS.error)
            return False
        if self._j == n - 1:
            t = self._time()
            u = [x if isinstance(x, float) else x.copy() for x in self._u]
            blk.outputs(t, *u)
            blk.update(t, *u)
            self._k += 1
            self._j = 0
        else:
            self._j += 1
        self._y = None
        return True

    def terminate(self):
        if self._blk is not None:
            self._blk.close()


class BlockSlave(BlockCore, _PyFmi2Slave):
    """A legcosim block behind the FMI 2.0 co-simulation interface (pythonfmu).

    The exported script subclasses it and sets ``SPEC`` (see ``runner.fmu.export.writer``)."""


def _kernel_outputs(blk) -> bool:
    """Whether ``blk.outputs`` runs its kernel's ``outputs`` function (a Python one) on the
    block's arrays, so that the state array is all it changes."""
    if type(blk).outputs is not KernelBlock.outputs:
        return False
    k = blk.kernel()
    return k is not None and k.outputs is not None and not k.native


def spec_width(spec: dict, port: int) -> int:
    return int(spec["outputs"][port][1])
