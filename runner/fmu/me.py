"""Model Exchange FMUs (FMI 2.0 and 3.0) in the ``fmu`` block.

An FMU that offers only Model Exchange, or one that offers both and is asked for it with
``fmi_type: ModelExchange``, runs as :class:`~.block.FMUModelExchange` (this module's
:class:`ModelExchange` over the block): the same ports, parameters, life cycle and faults as the co-simulation block (:mod:`.block`, :mod:`.lifecycle`), but its
step integrates the FMU's continuous states itself. The master's fixed step stays; inside
each step ``update(t, *u)`` holds the inputs (zero-order hold, as for a co-simulation FMU) and
integrates from t to t + dt with the block's solver, as ``fmpy.simulate_fmu(...,
fmi_type="ModelExchange")`` does between its communication points:

* **time events**: the FMU's ``nextEventTime`` inside the step ends an integration piece
  there (a time within ``math.isclose`` of the step's end is taken at the end, as fmpy does);
* **state events**: a sign change of an event indicator (from > 0 to <= 0 or from < 0 to
  >= 0, fmpy's rule) is located in time (``rk4``: bisection on the RK4 step from the piece's
  start to ``event_tol`` seconds, ending on the far side of the crossing; ``cvode``: CVode's
  own root finding) and the piece ends there;
* **step events**: ``completedIntegratorStep`` after every accepted step (unless the FMU says
  it is not needed) may ask for event mode;
* at every event the block runs the event iteration: ``enterEventMode``, then
  ``newDiscreteStates`` (FMI 2.0) / ``updateDiscreteStates`` (FMI 3.0) until no new
  discrete states are needed, then ``enterContinuousTimeMode``; the solver restarts from the
  states after the event. A request to terminate ends the run as a co-simulation FMU's stop
  request does. Initialization ends with the same event iteration (without enterEventMode);
* an input that changes between steps is a discontinuity of the right-hand side: CVode
  restarts there, and an event indicator that changes sign with it is an event at t.

Solvers (block parameters, recorded with the other parameters in ``run.json``):

* ``solver: cvode`` (the default, as fmpy's): SUNDIALS CVode (BDF, Newton with a dense
  Jacobian by differences) through fmpy's ``sundials`` module, relative tolerance ``rtol``,
  absolute tolerance ``rtol`` x the states' nominal values (fmpy's choice), internal steps of
  at most ``max_step`` seconds (default: unbounded) and never past the step's end (CVode's
  stop time), so the held inputs are never used beyond their step;
* ``solver: rk4``: classic fixed-step Runge-Kutta, ceil(dt / max_step) sub-steps per master
  step (default max_step = dt: one), state events located to ``event_tol``.

Both are deterministic (same diagram, bit-identical traces). The block runs in Python in
either engine (the compiled loop calls it back, ``run`` names it). The events of the last run
are kept in ``events`` (time, kind) for inspection.
"""
from __future__ import annotations

import collections
import functools
import math
from ctypes import POINTER, byref, c_double, c_int, c_void_p

import numpy as np

from legcosim.blocks.base import BlockError

from .errors import FMUError
from .interface import SOLVERS
from .lifecycle import float_slices

__all__ = ["ModelExchange"]

MAX_EVENT_ITERATIONS = 1000


class _NoInput:
    """fmpy's CVodeSolver applies its input signals in the root function; here the inputs
    are held by the block over the step."""

    @staticmethod
    def apply(*_a, **_k):
        pass


class CVodeFailure(Exception):
    """CVode gave up (its own error flag, not an FMU call's)."""


@functools.lru_cache(maxsize=1)
def _cvode_class():
    """fmpy's CVodeSolver with CVode's stop time (never integrate past the step's end) and a
    step that reports roots only (fmpy's reports any positive CVode flag)."""
    from fmpy.sundials import CVodeSolver
    from fmpy.sundials.cvode import (CV_ROOT_RETURN, CVode, CVodeGetRootInfo, CV_NORMAL)
    from fmpy.sundials.libraries import sundials_cvode
    from fmpy.sundials.sundials_types import realtype

    set_stop = sundials_cvode.CVodeSetStopTime
    set_stop.argtypes = [c_void_p, realtype]
    set_stop.restype = c_int

    class StopCVode(CVodeSolver):
        failure = None  # an exception of an FMU call inside CVode's callbacks

        def f(self, t, y, ydot, user_data):  # (an exception must not cross into C)
            try:
                return super().f(t, y, ydot, user_data)
            except BaseException as e:  # noqa: BLE001 - handed to step()
                self.failure = self.failure or e
                return -1  # CVode: unrecoverable, CVode() returns an error flag

        def g(self, t, y, gout, user_data):
            try:
                return super().g(t, y, gout, user_data)
            except BaseException as e:  # noqa: BLE001
                self.failure = self.failure or e
                return -1

        def step(self, t, t_next):
            set_stop(self.cvode_mem, t_next)
            self.get_x(self.px, self.nx)
            tret = realtype(0.0)
            flag = CVode(self.cvode_mem, t_next, self.x, byref(tret), CV_NORMAL)
            if self.failure is not None:
                e, self.failure = self.failure, None
                raise e
            self.set_x(self.px, self.nx)
            roots = np.zeros(self.nz, dtype=np.int32)
            if flag == CV_ROOT_RETURN:
                CVodeGetRootInfo(self.cvode_mem, np.ctypeslib.as_ctypes(roots))
            elif flag < 0:
                info = self.error_info or (flag, "CVode", "", "")
                raise CVodeFailure(f"CVode error {info[0]} in {info[1]}: {info[3]}")
            return bool(roots.any()), tret.value

    return StopCVode


class ModelExchange:
    """What the ``fmu`` block does differently for a Model Exchange FMU (see the module doc):
    the methods of :class:`~.block.FMUModelExchange`, which is this mixin over
    :class:`~.block.FMUBlock` (the block becomes one when its FMU runs as Model Exchange)."""

    _interface = "modelExchange"

    def _me_init(self) -> None:
        md = self.model_description
        self.__dict__.pop("update", None)  # (the typed co-simulation step)
        self._nx = int(md.numberOfContinuousStates)
        self._nz = int(md.numberOfEventIndicators or 0)
        self._solver_name = self.solver or "cvode"
        if self._solver_name not in SOLVERS:
            raise BlockError(f"solver must be one of {', '.join(SOLVERS)}, not "
                             f"{self.solver!r}", "solver")
        self._rtol = 1e-6 if self.rtol is None else float(self.rtol)
        self._event_tol = 1e-12 if self.event_tol is None else float(self.event_tol)
        for k, v in (("rtol", self._rtol), ("event_tol", self._event_tol),
                     ("max_step", self.max_step)):
            if v is not None and not v > 0:
                raise BlockError(f"'{k}' must be > 0", k)
        self._cis = bool(getattr(self._iface, "needsCompletedIntegratorStep", True))
        self._solver = None
        self._t_step = 0.0
        self.events: collections.deque = collections.deque(maxlen=100_000)

    def solver_options(self) -> dict:
        """The solver and its settings as the run uses them (``run.json``, ``solvers``)."""
        opts = {"fmi_type": "ModelExchange", "solver": self._solver_name,
                "max_step": self.max_step}
        if self._solver_name == "cvode":
            opts["rtol"] = self._rtol
        else:
            opts["event_tol"] = self._event_tol
            opts["max_step"] = self.dt if self.max_step is None else self.max_step
        return opts

    def why_not_compiled(self) -> str | None:
        return "it integrates a Model Exchange FMU with its solver in Python"

    # -- binding: fmpy's calls and the buffers ----------------------------------------------
    def _bind(self) -> None:
        s, v3 = self._slave, self.fmi_version == 3
        self._native = None
        fin = [g for g in self._in_groups if g.is_float]
        fout = [g for g in self._out_groups if g.is_float]
        self._in_vr = [x.valueReference for g in fin for x in g.variables]
        self._out_vr = [x.valueReference for g in fout for x in g.variables]
        self._nin, self._nout = len(self._in_vr), len(self._out_vr)
        self._in_np = np.zeros(self._nin)
        self._out_np = self._out_buf = np.zeros(self._nout)
        self._get_f = (lambda vr: s.getFloat64(vr, len(vr))) if v3 else s.getReal
        self._set_f = s.setFloat64 if v3 else s.setReal
        self._names = (("fmi3SetFloat64", "integrate", "fmi3GetFloat64") if v3 else
                       ("fmi2SetReal", "integrate", "fmi2GetReal"))
        self._in_slices, self._out_slices = float_slices(self._in_groups, self._out_groups)
        from .typed import getter_name, setter_name
        self._typed_in = [(i, g, getattr(s, setter_name(g.type, self.fmi_version)))
                          for i, g in enumerate(self._in_groups) if not g.is_float]
        self._typed_out = [(i, g, getattr(s, getter_name(g.type, self.fmi_version)))
                           for i, g in enumerate(self._out_groups) if not g.is_float]
        nx = max(self._nx, 1)
        self._x = np.zeros(nx)
        self._dx = np.zeros(nx)
        self._z = np.zeros(max(self._nz, 1))
        self._px = self._x.ctypes.data_as(POINTER(c_double))
        self._pdx = self._dx.ctypes.data_as(POINTER(c_double))
        self._pz = self._z.ctypes.data_as(POINTER(c_double))
        self._f_x = s.getContinuousStates
        self._f_setx = s.setContinuousStates
        self._f_dx = s.getContinuousStateDerivatives if v3 else s.getDerivatives
        self._f_z = s.getEventIndicators
        self._f_time = s.setTime
        self._f_nominal = s.getNominalsOfContinuousStates
        self._new_states = s.updateDiscreteStates if v3 else s.newDiscreteStates
        self._u_last = None

    # -- reading and writing -----------------------------------------------------------------
    def _read_outputs(self) -> None:
        if self._nout:
            self._out_np[:] = self._call(self._names[2], self._get_f, self._out_vr)
        self._convert_outputs()

    def _convert_outputs(self) -> None:
        if self._typed:
            self._convert_general()
            return
        buf = self._out_np
        self._y = tuple(float(buf[a]) if b - a == 1 else buf[a:b].copy()
                        for a, b in self._out_slices)

    def _set_port(self, i, x, t, what="") -> None:
        g, ab = self._in_groups[i], self._in_slices[i]
        if ab is None:
            self._set_typed(i, g, x, t, what)
            return
        vals = [float(x)] if g.width == 1 else [float(v) for v in np.asarray(x, dtype=float)]
        self._call(self._names[0], self._set_f, [v.valueReference for v in g.variables],
                   vals)

    def _set_inputs(self, t, u) -> None:
        for i, x in enumerate(u):
            self._set_port(i, x, t)

    def _feedthrough(self, t, u) -> None:
        """Outputs that read the inputs of the same instant (in continuous-time mode)."""
        self._alive("getReal")
        self._set_inputs(t, u)
        self._read_outputs()
        self._check_finite(t, f"for inputs {self._input_text(u)}", now=True)

    def _finish_initialization(self, t, u) -> None:
        if self._slave is None or self._failed or not self._in_init:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "exitInitializationMode")
        for i in self._init_in:
            self._set_port(i, u[i], t, " (initial input)")
        self._exit_initialization()

    def _alive(self, function: str) -> None:
        if self._slave is None or self._failed:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", function)

    def _check_finite(self, t, when, now=False) -> None:
        if not np.isfinite(self._out_np).all():
            self._out_buf = self._out_np.tolist()  # (Python floats in the message)
            bad = self._nonfinite(t, when)
            if bad is not None:
                if now:
                    raise bad
                self._pend_bad(bad)

    # -- initialization ----------------------------------------------------------------------
    def _exit_initialization(self) -> None:
        s = self._slave
        name = "fmi2ExitInitializationMode" if self.fmi_version == 2 else \
            "fmi3ExitInitializationMode"
        self._call(name, s.exitInitializationMode)
        self.events.clear()
        self._next_event = math.inf
        self._iterate_events(0.0, "initialization", enter=False)
        if self._stop is not None:
            raise FMUError(f"FMU block '{self.name}' ({self._path.name}): the FMU asked to "
                           "terminate in its initial event iteration", name)
        self._initialized_now()
        self._u_last = None
        self._start_solver(0.0)

    def _start_solver(self, t) -> None:
        self._solver = None
        self._states()
        self._indicators()
        self._z_prev = self._z.copy()
        if self._solver_name == "cvode" and self._nx:
            try:
                self._solver = _cvode_class()(
                    nx=self._nx, nz=self._nz, get_x=self._f_x, set_x=self._f_setx,
                    get_dx=self._f_dx, get_z=self._f_z, get_nominals=self._f_nominal,
                    set_time=self._f_time, input=_NoInput(), startTime=t,
                    maxStep=self.max_step if self.max_step is not None else math.inf,
                    relativeTolerance=self._rtol, maxNumSteps=100_000)
            except FMUError:
                raise
            except Exception as e:  # noqa: BLE001 - CVode refused the problem
                raise self._error(f"CVode cannot start at t={t!r}: {e}", "cvode") from None

    # -- the FMU's continuous-time calls ----------------------------------------------------------
    def _states(self) -> None:
        if self._nx:
            self._call("getContinuousStates", self._f_x, self._px, self._nx)

    def _indicators(self) -> None:
        if self._nz:
            self._call("getEventIndicators", self._f_z, self._pz, self._nz)

    def _put(self, t, x) -> None:
        self._call("setTime", self._f_time, t)
        if self._nx:
            self._x[:self._nx] = x
            self._call("setContinuousStates", self._f_setx, self._px, self._nx)

    def _deriv(self, t, x) -> np.ndarray:
        self._put(t, x)
        self._call("getDerivatives", self._f_dx, self._pdx, self._nx)
        return self._dx[:self._nx].copy()

    def _rk4(self, t, h, x0) -> np.ndarray:
        k1 = self._deriv(t, x0)
        k2 = self._deriv(t + 0.5 * h, x0 + (0.5 * h) * k1)
        k3 = self._deriv(t + 0.5 * h, x0 + (0.5 * h) * k2)
        k4 = self._deriv(t + h, x0 + h * k3)
        return x0 + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def _crossed(self, z0, z1) -> bool:
        return bool(np.any(((z0 > 0) & (z1 <= 0)) | ((z0 < 0) & (z1 >= 0))))

    def _z_at(self, t, x) -> np.ndarray:
        self._put(t, x)
        self._indicators()
        return self._z[:self._nz].copy()

    # -- the step ----------------------------------------------------------------------------
    def update(self, t, *u):
        if self._pending:
            self._before_outputs(t, u, True)
        self._alive("integrate")
        self._t_step = t
        t_end = t + self.dt
        self._call("setTime", self._f_time, t)
        self._set_inputs(t, u)
        self._inputs_changed(t, u)
        if self._stop is None:
            self._integrate(t, t_end)
        if self._stop is not None:
            return
        self._read_outputs()
        self._check_finite(t_end, f"after integrating from t={t!r} to {t_end!r}")

    def _inputs_changed(self, t, u) -> None:
        """A changed input is a discontinuity of the right-hand side: an indicator that
        changes sign with it is an event at t; CVode restarts."""
        key = tuple(np.asarray(x, dtype=float).tobytes() if not isinstance(x, (str, bytes))
                    else x for x in u)
        if key == self._u_last:
            return
        first = self._u_last is None
        self._u_last = key
        if self._nz:
            self._indicators()
            z = self._z[:self._nz].copy()
            if self._crossed(self._z_prev[:self._nz], z):
                self._iterate_events(t, "input")
                return
        if not first and self._solver is not None:
            self._states()
            self._solver.reset(t)

    def _integrate(self, t, t_end) -> None:
        while True:
            target = t_end
            time_event = False
            te = self._next_event
            if te <= t_end or math.isclose(te, t_end):
                time_event = True
                if not math.isclose(te, t_end):
                    target = max(te, t)
            if target > t:
                state_event, t = self._piece(t, target)
            else:
                state_event, t = False, target
            if state_event:
                time_event = time_event and math.isclose(t, target)
            self._call("setTime", self._f_time, t)
            step_event = False
            if self._cis:
                step_event, term = self._call("completedIntegratorStep",
                                              self._slave.completedIntegratorStep, True)
                if term:
                    self._terminate(t, "completedIntegratorStep")
                    return
            if state_event or time_event or step_event:
                kind = "state" if state_event else ("time" if time_event else "step")
                self._iterate_events(t, kind)
                if self._stop is not None:
                    return
            else:
                self._indicators()
                self._z_prev = self._z.copy()
            if t >= t_end or math.isclose(t, t_end):
                return

    def _piece(self, t0, t1):
        """Integrate from t0 towards t1: ``(state event?, time reached)``; the FMU holds the
        states at that time."""
        if not self._nx:  # no continuous states: only the indicators move (with time)
            return self._piece_rk4(t0, t1)
        if self._solver is not None:
            from fmpy.fmi1 import FMICallException
            try:
                state_event, t = self._solver.step(t0, t1)
            except FMICallException as e:  # an FMU call inside CVode's callbacks
                raise self._fail(e.function, e.status, detail=f" integrating from "
                                 f"t={t0!r} to {t1!r}") from None
            except CVodeFailure as e:
                raise self._error(f"CVode failed integrating from t={t0!r} to {t1!r}: {e}",
                                  "CVode") from None
            self._call("setTime", self._f_time, t)
            return state_event, t
        return self._piece_rk4(t0, t1)

    def _piece_rk4(self, t0, t1):
        hmax = self.max_step if self.max_step is not None else self.dt
        n = max(1, math.ceil((t1 - t0) / hmax - 1e-9))
        h = (t1 - t0) / n
        self._states()
        x = self._x[:self._nx].copy()
        z0 = self._z_prev[:self._nz].copy()
        for k in range(n):
            ta = t0 + k * h
            hb = (t1 - ta) if k == n - 1 else h
            xb = self._rk4(ta, hb, x) if self._nx else x
            if self._nz:
                zb = self._z_at(ta + hb, xb)
                if self._crossed(z0, zb):
                    lo, hi = 0.0, hb
                    while hi - lo > self._event_tol:
                        mid = 0.5 * (lo + hi)
                        if mid <= lo or mid >= hi:
                            break
                        xm = self._rk4(ta, mid, x) if self._nx else x
                        if self._crossed(z0, self._z_at(ta + mid, xm)):
                            hi = mid
                        else:
                            lo = mid
                    xb = self._rk4(ta, hi, x) if self._nx else x
                    self._put(ta + hi, xb)
                    return True, ta + hi
                z0 = zb
            else:
                self._put(ta + hb, xb)
            x = xb
        self._put(t1, x)
        return False, t1

    def _iterate_events(self, t, kind, enter=True) -> None:
        """Event mode at t: the discrete states until they settle, then continuous-time
        mode; the solver restarts from the states after the event."""
        s, v3 = self._slave, self.fmi_version == 3
        if enter:
            self._call("enterEventMode", s.enterEventMode)
        name = "fmi3UpdateDiscreteStates" if v3 else "fmi2NewDiscreteStates"
        for _ in range(MAX_EVENT_ITERATIONS):
            need, term, _nom, _val, defined, t_next = self._call(name, self._new_states)
            if term:
                self._terminate(t, name)
                return
            if not need:
                break
        else:
            raise self._error(f"the event iteration at t={t!r} did not end after "
                              f"{MAX_EVENT_ITERATIONS} rounds of {name}", name)
        self._next_event = float(t_next) if defined else math.inf
        if self._next_event <= t and kind == "time":
            raise self._error(f"{name} at the time event t={t!r} gave the next event time "
                              f"{self._next_event!r}, which is not later", name)
        self._call("enterContinuousTimeMode", s.enterContinuousTimeMode)
        self.events.append((float(t), kind))
        self._states()
        self._indicators()
        self._z_prev = self._z.copy()
        if self._solver is not None:
            self._solver.reset(t)

    def _terminate(self, t, function) -> None:
        self._request_stop(self._t_step, t, f"{function} returned terminateSimulation = true")

    def close(self) -> None:
        self._solver = None  # (CVode's memory, before the instance goes)
        super().close()
