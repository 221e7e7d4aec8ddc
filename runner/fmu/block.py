"""The ``fmu`` block: an FMI 2.0 or 3.0 co-simulation FMU as a legcosim block (a Model Exchange
FMU becomes the subclass of :mod:`.me`, which integrates it between the steps).

Timing (co-simulation with zero-order hold): ``setup`` instantiates and initialises the FMU at
t = 0 and reads the initial outputs; ``outputs(t)`` returns the outputs read after the last
step, so the block is ``stateful`` (it breaks algebraic loops); ``update(t, *u)`` sets the
inputs, calls ``doStep(t, dt)`` and reads the outputs at t + dt. An FMU status worse than
warning raises :class:`FMUError` naming the FMI function, with the FMU's log messages.

Initial outputs that read inputs ("start on the reference"): an input that the
``ModelStructure/InitialUnknowns`` entry of some output lists in its ``dependencies`` is an
input the initial outputs depend on (entries of derivatives and states do not count: they
are not outputs). Its port is then declared ``feedthrough=True`` (the scheduler orders the
block after that input's driver), ``setup`` stops *in* initialization mode, and the first
``outputs(t, *u)`` call sets those inputs (FMI allows setting inputs in Initialization Mode),
calls ``exitInitializationMode`` and reads the initial outputs. The other inputs are not set
then (at t = 0 they may not be computed yet); they are set before every ``doStep``. FMUs
without such dependencies (no ``dependencies`` attribute, or one naming no input) are
initialised completely in ``setup``.

Direct feedthrough (:func:`.ports.feedthrough_inputs`): an input is direct feedthrough when
the ``ModelStructure/Outputs`` entry of a selected output lists it in its ``dependencies``,
or has no ``dependencies`` attribute (FMI 2.0 and 3.0: the output then depends on every
input); states listed there do not count. With every input direct (an exported function
block, e.g. ``legcosim export-fmu allocation``) the block is a ``function``, else it stays
``stateful`` with the direct inputs' ports marked ``feedthrough`` (the scheduler orders it
after their drivers): ``outputs(t, *u)`` sets the direct inputs and reads the outputs at the
same communication point (FMI 2.0/3.0 allow getting outputs after setting inputs), of any
type; ``update`` then sets every input and steps. Outputs whose ``dependencies`` name only
states (a Modelica tool's export of a continuous model) keep the stateful protocol above, so
two such FMUs wired back to back are no algebraic loop.

Parameters (``parameters:`` or direct keywords) are set before initialisation, by name, with
the variable's type (:func:`.ports.plan_parameters`).

Faults (a faulty FMU stops a run cleanly; nothing is lost). Problems of the *file* are found
when the block is built (:func:`.description.load`; the diagram is refused at load, pointing
at ``path:``). Problems of the *run* raise :class:`FMUError` (a :class:`BlockError`) from
``setup``, ``outputs`` or ``update``, which the master reports with the block and the time:
a binary that does not load (the working directory, which fmpy changes while loading, is
restored), a status worse than warning, and a non-finite output (NaN or Inf). A non-finite
output read after ``doStep(t, dt)`` is raised by the next ``outputs(t + dt)`` call, so the run
fails at the time the value belongs to, with the traces up to the step before. Messages are
one line; the FMU's last log messages are appended. After Error the FMU is not terminated
but freed; after Fatal no FMI function is called any more (FMI 2.0 / 3.0: the instance is
irreparably corrupted), so the instance is left allocated. The blocks of one FMU file share
its extraction folder (:mod:`.shared`); the last ``close`` (or a ``setup`` that fails)
removes it.
"""
from __future__ import annotations

import collections
import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from legcosim.blocks.base import REQUIRED, Block, BlockError, Param, Port, TerminateSimulation
from legcosim.blocks.kernel import KernelBlock

from .calls import NativeCalls
from .compiled import CompiledFMU
from .description import load
from .errors import FMUError
from .interface import check_options, interface
from .lifecycle import FMULifeCycle
from .me import ModelExchange
from .ports import (feedthrough_inputs, plan_parameters, port_groups, select, structural_values, unit)
from .stepping import GeneralStep

__all__ = ["FMUBlock"]

_concatenate = np.concatenate
_sum = sum


class FMUBlock(FMULifeCycle, CompiledFMU, GeneralStep, KernelBlock, Block):
    """An FMI 2.0 or 3.0 FMU: co-simulation stepped with the block's sample period, or
    Model Exchange integrated between the samples by the block's solver.

    Equations: those of the FMU. The block itself implements the zero-order-hold master
    protocol: y(t_k) are the outputs read after ``doStep(t_{k-1}, dt)`` (after initialisation
    for k = 0), and the inputs u(t_k) are held over [t_k, t_k + dt]. A Model Exchange FMU
    (``fmi_type: ModelExchange``, or one that offers nothing else) is integrated over
    [t_k, t_k + dt] with those inputs held, by ``solver: cvode`` (SUNDIALS CVode, ``rtol``)
    or ``rk4`` (ceil(dt / max_step) sub-steps), with its time, state and step events and
    event iterations (runner/fmu/me.py).

    Its ports are the FMU's inputs and outputs (variables ``q[1]``, ``q[2]`` form the vector
    port ``q``); its FMU parameters are set directly (``e: 0.5``) or in ``parameters:``.
    ``legcosim inspect X.fmu`` lists what a given FMU becomes.
    """

    type_name = "fmu"
    kind = "stateful"
    params = (
        Param("path", REQUIRED, doc="the .fmu file", kind="path"),
        Param("parameters", None, doc="mapping name -> value, set before initialisation; an "
              "input's start value too "
              "(a list value sets a q[1..n] group)", kind="any"),
        Param("inputs", None, doc="input port names to use, in order (default: all)",
              kind="any"),
        Param("outputs", None, doc="output port names to use, in order (default: all)",
              kind="any"),
        Param("validate", True, doc="validate the FMU with fmpy first (a defect that fmpy's "
              "simulation tolerates is one warning)", kind="bool"),
        Param("strict", False, doc="refuse an FMU with any defect fmpy's validation finds, "
              "also those its simulation tolerates", kind="bool"),
        Param("logging", False, doc="switch on the FMU's debug logging (messages are "
              "collected in .log)", kind="bool"),
        Param("isolate", False, doc="run the FMU in a worker process: a segfault, exit() or "
              "hang inside it fails the run instead of ending legcosim (runner/engine/isolate.py)",
              kind="bool"),
        Param("timeout", None, unit="s", doc="seconds one call into the FMU may take before "
              "its worker is killed and the run fails (implies isolate)",
              check=lambda v: None if v > 0 else "must be > 0"),
        # Model Exchange (runner/fmu/me.py)
        Param("fmi_type", None, doc="ModelExchange or CoSimulation: the interface of an FMU "
              "that offers both (default: CoSimulation when offered)", kind="any"),
        Param("solver", None, doc="Model Exchange: cvode (default; SUNDIALS CVode through "
              "fmpy) or rk4 (fixed-step, ceil(dt / max_step) sub-steps per step)", kind="any"),
        Param("rtol", None, doc="Model Exchange, cvode: relative tolerance (default 1e-6; "
              "absolute: rtol x the states' nominals)",
              check=lambda v: None if v > 0 else "must be > 0"),
        Param("max_step", None, unit="s", doc="Model Exchange: the longest internal step "
              "(cvode: default unbounded; rk4: the sub-step, default the block's step)",
              check=lambda v: None if v > 0 else "must be > 0"),
        Param("event_tol", None, unit="s", doc="Model Exchange, rk4: the time to which a "
              "state event is located (default 1e-12 s; cvode locates its roots itself)",
              check=lambda v: None if v > 0 else "must be > 0"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values: Any):
        # keyword arguments that are not block parameters are FMU parameters
        self._ctor = (name, dt, dict(values))  # rebuilds the block in an isolated worker
        own = {p.name for p in self.param_specs()}
        direct = {k: values.pop(k) for k in list(values) if k not in own}
        super().__init__(name, dt, **values)
        # the parameters 'inputs'/'outputs' must not shadow the methods of the same names
        self.input_names = self.__dict__.pop("inputs")
        self.output_names = self.__dict__.pop("outputs")
        path = Path(self.path)
        if not path.is_file():
            from .make.build import FMUS_DIR, built_fmu, default_out_dir

            path = built_fmu(path) or path
            if not path.is_file():  # the build hint only where a shipped diagram looks
                shipped = path.parent.resolve() == (FMUS_DIR / "build").resolve()
                raise BlockError(f"FMU file '{self.path}' not found" + (
                    f" (the shipped FMUs are built by `legcosim build-fmus` or `make fmus`, "
                    f"into {default_out_dir()})" if shipped else ""), "path")
        from .description import STRICT

        self.strict = bool(self.strict or STRICT.get())
        md, self.fmi_version = load(path, self.validate, self.fmi_type, self.strict)
        self.model_description = md
        me = interface(md, path, self.fmi_type) == "modelExchange"
        check_options(self, me)
        self._path = path

        if self.parameters is not None and not isinstance(self.parameters, dict):
            raise BlockError("'parameters' must be a mapping name -> value", "parameters")
        both = set(direct) & set(self.parameters or {})
        if both:
            k = sorted(both)[0]
            raise BlockError(f"FMU parameter '{k}' is given twice (directly and in "
                             "'parameters')", k)
        given = {**(self.parameters or {}), **direct}
        structural = structural_values(md, given)

        def ports(causality, what):
            groups, aliases, refused = port_groups(md, causality, structural)
            return select(groups, getattr(self, what[:-1] + "_names"), what, aliases, refused)

        self._in_groups = ports("input", "inputs")
        self._out_groups = ports("output", "outputs")
        self._plan_ports()
        v = self.fmi_version
        self._param_plan = plan_parameters(md, self.parameters or {}, "parameters",
                                           fmi_version=v, structural=structural)
        self._param_plan += plan_parameters(md, direct, None, [p.name for p in self.params],
                                            fmi_version=v, structural=structural)
        # ports of other types than Float64 go through the general (slower) step
        self._typed = not all(g.is_float for g in self._in_groups + self._out_groups)
        if self._typed:
            self.update = self._update_general

        self._slave = None
        self._unzipdir: str | None = None
        self._binary = None     # the unpacked file, shared with the other blocks of it
        self._env_id = 0
        self._failed = False    # an FMI call returned Error/Fatal: no terminate, no stepping
        self._fatal = False     # Fatal: no FMI call at all any more (not even freeInstance)
        self._initialized = False
        self._pending = False   # outputs() has work first: finish initialization, or raise
        self._in_init = False   # in initialization mode until the first outputs() call
        self._bad: FMUError | None = None  # a non-finite output, raised by the next outputs()
        self._abandoned = None  # the instance left alone after a Fatal status
        self.log: collections.deque = collections.deque(maxlen=200)
        self._y: tuple = ()
        self._native: NativeCalls | None = None
        self._stop: TerminateSimulation | None = None  # the FMU asked to stop
        if me:  # the same block, stepped by a solver of its own (runner/fmu/me.py)
            self.__class__ = FMUModelExchange
            self._me_init()
        if self.isolate or self.timeout is not None:
            self.run_isolated(self.timeout)

    def _plan_ports(self) -> None:
        """The ports of the selected input and output groups and which inputs are direct
        feedthrough (:func:`.ports.feedthrough_inputs`): the block is a ``function`` when every
        input is, else ``stateful`` with those inputs marked ``feedthrough``."""
        md = self.model_description
        direct, init, assumed = feedthrough_inputs(md, self._in_groups, self._out_groups,
                                                   not getattr(self, "_delayed", False))
        self._assumed_in = assumed
        self._direct_in = direct
        self._init_in = init
        self.in_ports = tuple(Port(g.name, g.width, unit(g.first), g.first.description or "",
                                   feedthrough=i in direct or i in init)
                              for i, g in enumerate(self._in_groups))
        self.out_ports = tuple(Port(g.name, g.width, unit(g.first), g.first.description or "")
                               for g in self._out_groups)
        self._direct = bool(direct)
        # every input direct: a function block (outputs read the inputs of the same instant)
        self._all_direct = self._direct and len(direct) == len(self._in_groups)
        self.kind = "function" if self._all_direct else "stateful"

    def break_assumed_feedthrough(self, cycle: str) -> bool:
        """The algebraic loop ``cycle`` runs through this block: if only outputs that declare
        no dependencies make it feedthrough for some inputs (FMI: they depend on every
        input), read those inputs with a one-step delay from now on (what co-simulation
        masters do with such a loop) and say so in one warning; True if it did. A block with
        ``strict: true`` or ``isolate: true``, or with declared feedthrough only, does not."""
        import warnings

        from .errors import FMUWarning

        if self.strict or getattr(self, "_delayed", False) or not (
                set(self._assumed_in) & set(self._direct_in)) or \
                getattr(self, "isolated", None) is not None:  # (its worker would not know)
            return False
        names = [self._in_groups[i].name for i in self._assumed_in]
        self._delayed = True
        self._plan_ports()
        warnings.warn(FMUWarning(
            f"algebraic loop {cycle}: block '{self.name}' ({self._path.name}) has outputs "
            f"that declare no dependencies (FMI: on every input), so the loop is broken "
            f"there: its input{'s' if len(names) > 1 else ''} {', '.join(names)} reach "
            f"its outputs one step later ('strict: true' refuses the loop)"), stacklevel=3)
        return True

    def unconnected_inputs(self, names) -> None:
        """The wiring found no connection to the inputs ``names``: run without those ports,
        the inputs keeping their start values (the FMU's, or one set like a parameter,
        ``u: 0.7``), as fmpy's simulation and other masters do; one note says so."""
        import warnings

        from .errors import FMUNote

        gone = set(names)
        start = {}
        for ph, _t, vrs, vals, _key in self._param_plan:
            if ph == "initialization":
                start.update(zip(vrs, vals))
        said = []
        for g in self._in_groups:
            if g.name in gone:
                vals = [start.get(x.valueReference, x.start) for x in g.variables]
                shown = vals[0] if len(vals) == 1 else vals
                said.append(f"{g.name} = {shown}")
        self._in_groups = [g for g in self._in_groups if g.name not in gone]
        self.input_names = [g.name for g in self._in_groups]
        self._plan_ports()
        typed = not all(g.is_float for g in self._in_groups + self._out_groups)
        if self._typed and not typed:
            self.__dict__.pop("update", None)
        self._typed = typed
        iso = getattr(self, "isolated", None)
        if iso is not None:  # the worker rebuilds the block with the inputs that are left
            iso.factory[4]["inputs"] = list(self.input_names)
        warnings.warn(FMUNote(f"block '{self.name}': input{'s' if len(said) > 1 else ''} "
                              f"not connected, at the start value: {', '.join(said)}"),
                      stacklevel=2)

    def run_isolated(self, timeout: float | None = None) -> None:
        """From now on run the FMU in a worker process (:mod:`legcosim.runner.engine.isolate`)."""
        from legcosim.runner.engine.isolate import isolate_rebuilt

        isolate_rebuilt(self, self._ctor, ("isolate", "timeout"), timeout)

    def _before_outputs(self, t, u, in_update: bool = False) -> None:
        """The work that ``outputs``/``update`` must do first (``self._pending``): raise the
        non-finite output found by the last step, end the run the FMU asked to end (at the
        ``update`` after the last sample is logged), or finish the initialization."""
        bad = self._bad
        if bad is not None:  # raised again by every later call, until reset()
            raise FMUError(str(bad), bad.function, bad.status, bad.messages)
        if self._stop is not None:
            if in_update:
                raise self._stop
            return
        self._finish_initialization(t, u)

    def _finish_initialization(self, t, u) -> None:
        """Set the inputs the initial outputs depend on (in initialization mode), leave
        initialization mode and read the initial outputs."""
        if self._slave is None or self._failed or not self._in_init:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "exitInitializationMode")
        for i in self._init_in:
            g, ab = self._in_groups[i], self._in_slices[i]
            if ab is None:
                self._set_typed(i, g, u[i], t, " (initial input)")
                continue
            vals = [u[i]] if g.width == 1 else list(np.asarray(u[i], dtype=float))
            st = self._native.set_some([x.valueReference for x in g.variables], vals)
            if st > 1:
                raise self._fail(self._names[0], st, detail=f" for the initial input "
                                 f"{self.in_ports[i].name}={u[i]!r} at t={t!r}")
        self._exit_initialization()

    def _read_outputs(self) -> None:
        st = self._f_get(*self._get_args)
        if st > 1:
            raise self._fail(self._names[2], st)
        self._convert_outputs()

    def _convert_outputs(self) -> None:
        if self._typed:
            self._convert_general()
        elif self._out_scalar:
            self._y = tuple(self._out_buf[:self._nout])
        elif self._out_vector:
            self._y = self._out_views(self._out_np.copy())
        else:
            buf = self._out_np
            self._y = tuple(float(buf[a]) if b - a == 1 else buf[a:b].copy()
                            for a, b in self._out_slices)

    # -- stepping ---------------------------------------------------------------------------
    def outputs(self, t, *u):
        if self._pending:
            self._before_outputs(t, u)
        if self._direct:
            self._feedthrough(t, u)
        return self._y

    def _feedthrough(self, t, u) -> None:
        """Direct feedthrough: set the inputs the outputs depend on, read the outputs for
        them (same instant)."""
        if self._slave is None or self._failed:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "getReal")
        if self._all_direct and not self._typed:
            if self._nin:
                self._set_inputs(t, u)
        else:  # only the direct inputs (the others' drivers may not have run yet)
            for i in self._direct_in:
                g, ab = self._in_groups[i], self._in_slices[i]
                if ab is None:
                    self._set_typed(i, g, u[i], t)
                    continue
                vals = [u[i]] if g.width == 1 else list(np.asarray(u[i], dtype=float))
                st = self._native.set_some([x.valueReference for x in g.variables], vals)
                if st > 1:
                    raise self._fail(self._names[0], st,
                                     detail=f" for inputs {self._input_text(u)} at t={t!r}")
        st = self._f_get(*self._get_args)
        if st > 1:
            raise self._fail(self._names[2], st, detail=f" at t={t!r}")
        self._convert_outputs()
        x = _sum(self._out_mv[:self._nout])
        if x - x != 0.0:
            bad = self._nonfinite(t, f"for inputs {self._input_text(u)}")
            if bad is not None:
                raise bad

    def update(self, t, *u):
        """The Float64 fast path (the general path is :meth:`_update_general`)."""
        if self._pending:  # update without a preceding outputs() call, or a stop request
            self._before_outputs(t, u, True)
        if self._slave is None or self._failed:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "doStep")
        if self._nin:
            self._set_inputs(t, u)
        st = self._f_step(self._cp, ctypes.c_double(t), self._dt_c, *self._step_tail)
        if st or (self._flag_word is not None and self._flag_word.value):
            self._step_status(t, st)
            if self._stop is not None:
                return
        st = self._f_get(*self._get_args)
        if st > 1:
            raise self._fail(self._names[2], st, detail=f" after the step from t={t!r}")
        self._convert_outputs()
        x = _sum(self._out_mv)
        if x - x != 0.0:  # NaN or Inf among the outputs (or a finite sum that overflowed)
            bad = self._nonfinite(t + self.dt, f"read after {self._names[1]}(t={t!r}, "
                                  f"dt={self.dt!r})")
            if bad is not None:  # raised by the next outputs(), at the time it belongs to
                self._pend_bad(bad)

    def _set_inputs(self, t, u) -> None:
        """Set the Float64 inputs ``u`` (one fmi2SetReal / fmi3SetFloat64 call)."""
        if self._in_scalar:
            self._in_buf[:] = u
        elif self._in_vector:
            _concatenate(u, out=self._in_np)
        else:
            buf = self._in_np
            for (a, b), x in zip(self._in_slices, u):
                buf[a:b] = x
        st = self._f_set(*self._set_args)
        if st > 1:
            raise self._fail(self._names[0], st,
                             detail=f" for inputs {self._input_text(u)} at t={t!r}")


class FMUModelExchange(ModelExchange, FMUBlock):
    """The ``fmu`` block for a Model Exchange FMU, integrated by the block's own solver
    (:mod:`.me`). :class:`FMUBlock` becomes one when its FMU runs as Model Exchange."""
