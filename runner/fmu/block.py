"""The ``fmu`` block: an FMI 2.0 or 3.0 co-simulation FMU as a legcosim block.

Timing (co-simulation with zero-order hold): ``setup`` instantiates and initialises the FMU at
t = 0 and reads the initial outputs; ``outputs(t)`` returns the outputs read after the last
step, so the block is ``stateful`` (it breaks algebraic loops); ``update(t, *u)`` sets the
inputs, calls ``doStep(t, dt)`` and reads the outputs at t + dt. An FMU status worse than
warning raises :class:`FMUError` naming the FMI function, with the FMU's log messages.

Initial outputs that read inputs ("start on the reference"): an input that some output's
``ModelStructure/InitialUnknowns`` entry lists in its ``dependencies`` is an input the initial
outputs depend on. Its port is then declared ``feedthrough=True`` (the scheduler orders the
block after that input's driver), ``setup`` stops *in* initialization mode, and the first
``outputs(t, *u)`` call sets those inputs (FMI allows setting inputs in Initialization Mode),
calls ``exitInitializationMode`` and reads the initial outputs. The other inputs are not set
then (at t = 0 they may not be computed yet); they are set before every ``doStep``. FMUs
without such dependencies (no ``dependencies`` attribute, or one naming no input) are
initialised completely in ``setup``.

Direct feedthrough: an FMU whose ``ModelStructure/Outputs`` entries list inputs in their
``dependencies`` (an exported function block, e.g. ``legcosim export-fmu allocation``) is a
``function`` block: ``outputs(t, *u)`` sets the inputs and reads the outputs at the same
communication point (FMI 2.0/3.0 allow getting outputs after setting inputs), ``update``
then steps. An FMU whose outputs have no ``dependencies`` attribute keeps the stateful
protocol above.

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
its extraction folder and fmpy's function table (:mod:`.shared`); the last ``close`` (or a
``setup`` that fails) removes the folder.
"""
from __future__ import annotations

import collections
import ctypes
import logging
import operator
import os
from pathlib import Path
from typing import Any

import numpy as np

from legcosim.blocks.base import REQUIRED, Block, BlockError, Param, Port, TerminateSimulation

from .archive import archive_names, check_binary, library_entry
from .calls import NativeCalls
from .compiled import CompiledFMU
from .description import load
from .errors import FMUError, one_line, status_name
from .logs import LOGS, fmi2_callbacks, fmi3_logger, new_env_id
from .unload import free_instance, free_library
from .ports import plan_parameters, port_groups, select, structural_values, unit
from .shared import acquire
from .stepping import GeneralStep
from .typed import getter_name, setter_name

__all__ = ["FMUBlock"]

_pylog = logging.getLogger("legcosim.fmu")
_concatenate = np.concatenate
_sum = sum


class FMUBlock(CompiledFMU, GeneralStep, Block):
    """A co-simulation FMU (FMI 2.0 or 3.0) stepped with the block's sample period.

    Equations: those of the FMU. The block itself implements the zero-order-hold master
    protocol: y(t_k) are the outputs read after ``doStep(t_{k-1}, dt)`` (after initialisation
    for k = 0), and the inputs u(t_k) are held over [t_k, t_k + dt].
    """

    type_name = "fmu"
    kind = "stateful"
    params = (
        Param("path", REQUIRED, doc="the .fmu file", kind="path"),
        Param("parameters", None, doc="mapping name -> value, set before initialisation "
              "(a list value sets a q[1..n] group)", kind="any"),
        Param("inputs", None, doc="input port names to use, in order (default: all)",
              kind="any"),
        Param("outputs", None, doc="output port names to use, in order (default: all)",
              kind="any"),
        Param("validate", True, doc="validate the FMU with fmpy first", kind="bool"),
        Param("logging", False, doc="switch on the FMU's debug logging (messages are "
              "collected in .log)", kind="bool"),
        Param("isolate", False, doc="run the FMU in a worker process: a segfault, exit() or "
              "hang inside it fails the run instead of ending legcosim (runner/isolate.py)",
              kind="bool"),
        Param("timeout", None, unit="s", doc="seconds one call into the FMU may take before "
              "its worker is killed and the run fails (implies isolate)",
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
            from ..fmubuild import built_fmu, default_out_dir

            path = built_fmu(path) or path
        if not path.is_file():
            raise BlockError(f"FMU file '{self.path}' not found (the shipped FMUs are built by "
                             f"`legcosim build-fmus` or `make fmus`, into {default_out_dir()})",
                             "path")
        md, self.fmi_version = load(path, self.validate)
        self.model_description = md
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
        # inputs that the initial outputs read (InitialUnknowns dependencies)
        init_deps = set()
        for unk in md.initialUnknowns:
            for dv in unk.dependencies or ():
                if dv.causality == "input":
                    init_deps.add(dv.valueReference)
        self._init_in = [i for i, g in enumerate(self._in_groups)
                         if any(x.valueReference in init_deps for x in g.variables)]
        self.in_ports = tuple(Port(g.name, g.width, unit(g.first), g.first.description or "",
                                   feedthrough=i in self._init_in)
                              for i, g in enumerate(self._in_groups))
        self.out_ports = tuple(Port(g.name, g.width, unit(g.first), g.first.description or "")
                               for g in self._out_groups)
        in_vrs = {x.valueReference for g in self._in_groups for x in g.variables}
        self._direct = any(dv.causality == "input" and dv.valueReference in in_vrs
                           for unk in md.outputs for dv in (unk.dependencies or ()))
        if self._direct:  # outputs read inputs of the same instant (see the module doc)
            self.kind = "function"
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
        if self.isolate or self.timeout is not None:
            self.run_isolated(self.timeout)

    def run_isolated(self, timeout: float | None = None) -> None:
        """From now on run the FMU in a worker process (:mod:`legcosim.runner.isolate`)."""
        from ..isolate import isolate_rebuilt

        isolate_rebuilt(self, self._ctor, ("isolate", "timeout"), timeout)

    # -- FMU life cycle ---------------------------------------------------------------------
    def _messages(self, n: int = 4) -> str:
        recent = list(self.log)[-n:]
        if not recent:
            return ""
        return "; FMU log: " + " | ".join(
            f"[{status_name(s)}] {one_line(msg, 300)}"
            for s, _c, msg in recent)

    def _fail(self, function: str, status: int | None, param: str | None = None,
              detail: str = "") -> FMUError:
        if status is None or status >= 3:
            self._failed = True
        if status is not None and status >= 4:
            self._fatal = True
        label = status_name(status)
        msg = (f"FMU block '{self.name}' ({self._path.name}): {function} "
               f"returned {label}{detail}{self._messages()}")
        return FMUError(msg, function, status, tuple(self.log), param)

    def _call(self, function: str, fn, *args, param: str | None = None):
        """Call a high-level fmpy method; turn FMI failures into FMUError."""
        from fmpy.fmi1 import FMICallException
        try:
            return fn(*args)
        except FMICallException as e:
            raise self._fail(e.function, e.status, param) from None
        except FMUError:
            raise
        except Exception as e:
            raise self._fail(function, None, param, f" ({e})") from None

    def _error(self, what: str, function: str = "setup") -> FMUError:
        return FMUError(f"FMU block '{self.name}' ({self._path.name}): {one_line(what, 600)}",
                        function)

    def _extract(self) -> str:
        """The FMU's extraction folder (after checking the archive again: the file may have
        changed since the block was built), shared with the other live blocks of the same
        file (:mod:`.shared`)."""
        try:
            names = archive_names(self._path)
            check_binary(self._path, names, self.fmi_version,
                         self.model_description.coSimulation.modelIdentifier)
        except BlockError as e:
            raise self._error(str(e)) from None
        except OSError as e:  # the file went away
            raise self._error(f"cannot read the FMU: {e}") from None
        try:
            self._binary = acquire(self._path)
            return self._binary.folder
        except BlockError as e:  # the process's budget for unpacked FMUs
            raise self._error(str(e)) from None
        except Exception as e:  # noqa: BLE001 - a corrupt member, a full disk, ...
            raise self._error(f"cannot extract the FMU: {type(e).__name__}: {e}") from None

    def setup(self) -> None:
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave
        if self._slave is not None or self._unzipdir:  # set up before: start afresh
            self.close()
        self._failed = self._fatal = False
        self._bad = None
        self.log.clear()
        md = self.model_description
        self._claim_instance()
        self._unzipdir = self._extract()
        kw = dict(guid=md.guid, unzipDirectory=self._unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=self.name or md.coSimulation.modelIdentifier)
        slave = None
        try:
            cwd = os.getcwd()
        except OSError:  # already gone (someone else's failed load): nothing to restore
            cwd = None
        try:
            # fmpy changes the working directory to the binary's folder while loading it and
            # does not change it back when loading fails: restore it in any case
            try:
                slave = self._binary.slave(FMU2Slave if self.fmi_version == 2 else FMU3Slave,
                                           kw)
            except Exception as e:  # noqa: BLE001 - missing or unloadable binary
                lib = library_entry(self.fmi_version, md.coSimulation.modelIdentifier)
                text = str(e).replace(self._unzipdir + os.sep, "")
                text = text.replace(f"Failed to load shared library {lib}. ", "").replace(
                    f"{lib}: ", "").replace(f"Cannot find shared library {lib}.", "missing")
                raise self._error(f"cannot load the binary {lib}: {text}") from None
            finally:
                if cwd is not None:
                    os.chdir(cwd)
            if self.fmi_version == 2:
                self._env_id = new_env_id()
                LOGS[self._env_id] = self.log
                self._callbacks = fmi2_callbacks(self._env_id)
                self._call("fmi2Instantiate", lambda: slave.instantiate(
                    callbacks=self._callbacks, loggingOn=self.logging))
            else:
                log_message = fmi3_logger(self.log)
                self._call("fmi3InstantiateCoSimulation",
                           lambda: slave.instantiate(loggingOn=self.logging,
                                                     logMessage=log_message))
        except BaseException:  # no instance: unload the library, remove the files
            if slave is not None:
                try:
                    free_library(slave)
                except Exception:  # noqa: BLE001
                    pass
            self._cleanup_files()
            raise
        self._slave = slave
        self._bind()
        try:
            self._initialize()
        except BaseException:
            self.close()
            raise

    def _bind(self) -> None:
        """Bind the raw calls (:class:`NativeCalls`) for the Float64 ports and keep what the
        step needs at hand; the other ports get their typed setters/getters."""
        fin = [g for g in self._in_groups if g.is_float]
        fout = [g for g in self._out_groups if g.is_float]
        in_vr = [x.valueReference for g in fin for x in g.variables]
        out_vr = [x.valueReference for g in fout for x in g.variables]
        c = self._native = NativeCalls(self._slave, self.fmi_version, in_vr, out_vr, self.dt,
                                       sum(g.width for g in fin), sum(g.width for g in fout))
        self._comp, self._cp, self._dt_c = c.comp, c.cp, c.dt_c
        self._nin, self._nout = c.nin, c.nout
        self._in_vr, self._in_buf, self._in_np = c.in_vr, c.in_buf, c.in_np
        self._out_vr, self._out_buf, self._out_np, self._out_mv = (c.out_vr, c.out_buf,
                                                                   c.out_np, c.out_mv)
        self._set_args, self._get_args, self._step_tail = c.set_args, c.get_args, c.step_tail
        self._names, self._term, self._flags = c.names, c.term, c.flags
        self._flag_word = c.flag_word
        self._f_set, self._f_step, self._f_get = c.f_set, c.f_step, c.f_get
        # (a, b): the values of port i in the Float64 buffer (None: a port of another type)
        self._in_slices, self._out_slices = [], []
        for groups, slices in ((self._in_groups, self._in_slices),
                               (self._out_groups, self._out_slices)):
            k = 0
            for g in groups:
                slices.append((k, k + g.width) if g.is_float else None)
                k += g.width if g.is_float else 0
        s, v = self._slave, self.fmi_version
        self._typed_in = [(i, g, getattr(s, setter_name(g.type, v)))
                          for i, g in enumerate(self._in_groups) if not g.is_float]
        self._typed_out = [(i, g, getattr(s, getter_name(g.type, v)))
                           for i, g in enumerate(self._out_groups) if not g.is_float]
        self._in_scalar = all(g.width == 1 for g in self._in_groups)
        self._out_scalar = all(g.width == 1 for g in self._out_groups)
        # all-vector ports: one concatenate into the input buffer, and the outputs as views
        # of one fresh copy of the output buffer (one C call each instead of a loop)
        self._in_vector = bool(self._in_groups) and all(g.width > 1 for g in self._in_groups)
        self._out_vector = bool(self._out_groups) and all(
            g.width > 1 for g in self._out_groups)
        if self._out_vector and not self._typed:
            get = operator.itemgetter(*(slice(a, b) for a, b in self._out_slices))
            self._out_views = get if len(self._out_slices) > 1 else (lambda y: (get(y),))

    def native(self) -> NativeCalls:
        """The raw calls of the set-up instance (C function pointers, instance pointer,
        value references and buffers; see :class:`NativeCalls`)."""
        if self._slave is None or self._native is None:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up", "native")
        return self._native

    def _apply_parameters(self, phase: str) -> None:
        s = self._slave
        for ph, vtype, vrs, vals, param in self._param_plan:
            if ph == phase:
                name = setter_name(vtype, self.fmi_version)
                self._call(name, getattr(s, name), vrs, vals, param=param)

    def _initialize(self) -> None:
        s = self._slave
        self._initialized = False
        self._pending = self._in_init = False
        self._bad = None
        self._stop = None
        if self.fmi_version == 2:
            self._call("fmi2SetupExperiment", lambda: s.setupExperiment(startTime=0.0))
            self._apply_parameters("instantiated")
            self._call("fmi2EnterInitializationMode", s.enterInitializationMode)
        else:
            if any(p[0] == "configuration" for p in self._param_plan):
                self._call("fmi3EnterConfigurationMode", s.enterConfigurationMode)
                self._apply_parameters("configuration")
                self._call("fmi3ExitConfigurationMode", s.exitConfigurationMode)
            self._apply_parameters("instantiated")
            self._call("fmi3EnterInitializationMode",
                       lambda: s.enterInitializationMode(startTime=0.0))
        if self._init_in:  # the initial outputs read inputs: finish at the first outputs()
            # reading the outputs in initialization mode runs the model's initialisation now,
            # so that bad parameter values fail in setup, not at the first step
            self._read_outputs()
            self._pending = self._in_init = True
            return
        self._exit_initialization()

    def _exit_initialization(self) -> None:
        s = self._slave
        if self.fmi_version == 2:
            self._call("fmi2ExitInitializationMode", s.exitInitializationMode)
        else:
            self._call("fmi3ExitInitializationMode", s.exitInitializationMode)
        self._initialized = True
        self._pending = self._in_init = False
        self._read_outputs()
        bad = self._nonfinite(0.0, "the initial outputs")
        if bad is not None:
            raise bad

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
        """Direct feedthrough: set the inputs, read the outputs for them (same instant)."""
        if self._slave is None or self._failed:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "getReal")
        if self._typed:
            raise FMUError(f"FMU block '{self.name}': direct feedthrough needs Float64 ports "
                           "only", "getReal")
        if self._nin:
            self._set_inputs(t, u)
        st = self._f_get(*self._get_args)
        if st > 1:
            raise self._fail(self._names[2], st, detail=f" at t={t!r}")
        self._convert_outputs()
        x = _sum(self._out_mv)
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
                self._bad = bad
                self._pending = True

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

    # -- reset / close ----------------------------------------------------------------------
    def reset(self) -> None:
        if self._slave is not None and not self._failed:
            s = self._slave
            try:
                if self.fmi_version == 2:
                    fmi2_callbacks(0)  # re-claim fmpy's logger proxy for the dispatcher
                self._call("fmi2Reset" if self.fmi_version == 2 else "fmi3Reset", s.reset)
                self.log.clear()
                self._initialize()
                return
            except FMUError:
                pass  # fall back to a fresh instance
        self.setup()

    def _cleanup_files(self) -> None:
        if self._env_id:
            LOGS.pop(self._env_id, None)
            self._env_id = 0
        if self._binary is not None:
            b, self._binary, self._unzipdir = self._binary, None, None
            b.release()

    def close(self) -> None:
        """Terminate (unless the FMU is in its error state) and free the instance, once.

        After Fatal no FMI function may be called for the FMU (FMI 2.0 / 3.0): the instance
        and its library are then left as they are (only the files are removed)."""
        slave, self._slave = self._slave, None
        self._pending = self._in_init = False
        try:
            if slave is not None and self._fatal:
                self._abandoned = slave  # keep the object; never call into it again
                _pylog.info("FMU block '%s': Fatal status; the instance is not freed",
                            self.name)
            elif slave is not None:
                try:
                    if self._initialized and not self._failed:
                        slave.terminate()
                except Exception:
                    pass
                finally:
                    self._initialized = False
                    try:
                        free_instance(slave)
                    except Exception:
                        pass
        finally:
            self._cleanup_files()
            if not self._fatal:  # an abandoned instance still exists
                self._release_instance()

    def __del__(self):  # a last resort; the runner calls close()
        try:
            self.close()
        except Exception:
            pass
