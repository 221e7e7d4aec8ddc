"""The FMU block's life cycle (a mixin of :class:`~.block.FMUBlock`): extracting the archive,
loading the binary and instantiating the FMU (``setup``), binding the raw calls of the step
(:class:`~.calls.NativeCalls`), setting parameters and initialising (FMI 2.0: setupExperiment
and initialization mode; FMI 3.0: configuration mode for structural parameters, then
initialization mode), ``reset`` (fmiReset, or a fresh instance) and ``close`` (terminate and
free once; after Fatal the instance is left alone, FMI 2.0 / 3.0). The blocks of one FMU
file share its extraction folder and fmpy's function table (:mod:`.shared`). Every failed FMI
call becomes an :class:`~.errors.FMUError` naming the function, its status and the FMU's last log
messages (:meth:`FMULifeCycle._fail`). The block's construction and its Float64 step are in
:mod:`.block`, the general step and the stop requests in :mod:`.stepping`.
"""
from __future__ import annotations

import logging
import operator
import os

from legcosim.blocks.base import BlockError

from .archive import archive_names, check_binary, library_entry
from .calls import NativeCalls
from .errors import FMUError, one_line, status_name
from .logs import LOGS, fmi2_callbacks, fmi3_logger, new_env_id
from .shared import acquire
from .typed import getter_name, setter_name
from .unload import free_instance, free_library

__all__ = ["FMULifeCycle"]

_pylog = logging.getLogger("legcosim.fmu")


def float_slices(*port_groups) -> list[list]:
    """Per list of port groups: ``(a, b)`` for each port, its values in the Float64 buffer
    (None: a port of another type)."""
    out = []
    for groups in port_groups:
        slices, k = [], 0
        for g in groups:
            slices.append((k, k + g.width) if g.is_float else None)
            k += g.width if g.is_float else 0
        out.append(slices)
    return out


class FMULifeCycle:
    """Set up, initialise, reset and close the FMU of an :class:`~.block.FMUBlock`."""

    # the interface of the FMU the block runs: the model description's attribute (the Model
    # Exchange block of :mod:`.me` sets "modelExchange") and its FMI 3.0 instantiate function
    _interface = "coSimulation"

    @property
    def _iface(self):
        return getattr(self.model_description, self._interface)

    def _slave_class(self):
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave
        me = self._interface == "modelExchange"
        return ((FMU2Model if me else FMU2Slave) if self.fmi_version == 2 else
                (FMU3Model if me else FMU3Slave))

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
        self._sync_flag()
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
                         self._iface.modelIdentifier)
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
        if self._slave is not None or self._unzipdir:  # set up before: start afresh
            self.close()
        self.__dict__.pop("_arrays", None)  # a new instance: pack() anew (its addresses)
        self._failed = self._fatal = False
        self._bad = None
        self.log.clear()
        md = self.model_description
        self._claim_instance()
        self._unzipdir = self._extract()
        kw = dict(guid=md.guid, unzipDirectory=self._unzipdir,
                  modelIdentifier=self._iface.modelIdentifier,
                  instanceName=self.name or self._iface.modelIdentifier)
        slave = None
        try:
            cwd = os.getcwd()
        except OSError:  # already gone (someone else's failed load): nothing to restore
            cwd = None
        try:
            # fmpy changes the working directory to the binary's folder while loading it and
            # does not change it back when loading fails: restore it in any case
            try:
                slave = self._binary.slave(self._slave_class(), kw)
            except Exception as e:  # noqa: BLE001 - missing or unloadable binary
                lib = library_entry(self.fmi_version, self._iface.modelIdentifier)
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
                self._call("fmi3Instantiate" + self._interface[0].upper() + self._interface[1:],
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
        self._in_slices, self._out_slices = float_slices(self._in_groups, self._out_groups)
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
        self._apply_parameters("initialization")  # the inputs' start values from YAML
        if self._init_in:  # the initial outputs read inputs: finish at the first outputs()
            # reading the outputs in initialization mode runs the model's initialisation now,
            # so that bad parameter values fail in setup, not at the first step
            self._read_outputs()
            self._pending = self._in_init = True
            self._sync_flag()
            return
        self._exit_initialization()

    def _exit_initialization(self) -> None:
        s = self._slave
        if self.fmi_version == 2:
            self._call("fmi2ExitInitializationMode", s.exitInitializationMode)
        else:
            self._call("fmi3ExitInitializationMode", s.exitInitializationMode)
        self._initialized_now()

    def _initialized_now(self) -> None:
        """After initialization (either interface): the state flags, then the initial
        outputs read and checked."""
        self._initialized = True
        self._pending = self._in_init = False
        self._sync_flag()
        self._read_outputs()
        bad = self._nonfinite(0.0, "the initial outputs")
        if bad is not None:
            raise bad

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
        self._take_outputs()  # (after a compiled run: the outputs it ended with)
        slave, self._slave = self._slave, None
        self._pending = self._in_init = False
        self._sync_flag()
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
