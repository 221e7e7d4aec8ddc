"""The FMU block's general step, the FMU's own stop request and the faults of a step (a
mixin of FMUBlock).

The general step serves FMUs with ports of other types than Float64 (:mod:`.typed`): the
Float64 ports still go through the raw calls, the others through fmpy's typed setters and
getters. Stop requests: FMI 2.0 ``fmi2DoStep`` returning Discard with
``fmi2GetBooleanStatus(fmi2Terminated)`` true, FMI 3.0 ``terminateSimulation = true``. The
outputs the FMU then has are kept as the last sample (logged at the end of the step) and the
next ``update`` raises :class:`TerminateSimulation`, so the run ends with status
``terminated`` at that time, the reason naming the FMU's time and its last log messages; a
request in the run's last step, after which no ``update`` follows, is reported to the master
by :meth:`stop_request`. A Discard without a request to stop fails the run at that step
(:data:`DISCARD` says why). The block instantiates FMI 3.0 FMUs with
``earlyReturnAllowed = false``, so a step that does not ask to stop is complete; an FMU that
returns early anyway (FMI 3.0: earlyReturn may only be true when allowed) fails the run.
An FMU that declares ``canBeInstantiatedOnlyOncePerProcess = true`` gets one live instance
per process (:meth:`_claim_instance`; an isolated block has a process of its own).
"""
from __future__ import annotations

import ctypes
import math

from legcosim.blocks.base import TerminateSimulation

from .errors import FMUError
from .typed import from_fmi, setter_name, to_fmi

__all__ = ["GeneralStep", "DISCARD"]

# FMI 2.0 (fmi2DoStep) on Discard: "If possible, the master should retry the simulation with
# a shorter communication step size" -- which needs the FMU state saved before the step
# (fmi2GetFMUState/fmi2SetFMUState) and a master that can change its step. The fmu block
# steps on the diagram's fixed grid of integer ticks (and tells the FMU so with
# noSetFMUStatePriorToCurrentPoint = true), so it cannot: the run fails at that step.
DISCARD = ("FMI's remedy is to redo the step with a shorter communication step (restoring "
           "the FMU state saved before it); the fmu block steps on the diagram's fixed grid "
           "and cannot, so the run fails here (a smaller step may avoid the discard)")

_sum = sum
# (modelIdentifier, guid) -> the block holding the one instance of an FMU that declares
# canBeInstantiatedOnlyOncePerProcess = true
_ONCE: dict = {}


class GeneralStep:
    """Methods of :class:`FMUBlock` for typed ports and stop requests."""

    def _set_typed(self, i, g, x, t, what="") -> None:
        try:
            vals = to_fmi(g, x)
        except ValueError as e:
            raise FMUError(f"FMU block '{self.name}' ({self._path.name}): input "
                           f"'{g.name}' ({g.type}){what} at t={t!r}: {e}", "set" + g.type,
                           None, tuple(self.log)) from None
        name = setter_name(g.type, self.fmi_version)
        self._call(name, getattr(self._slave, name), [v.valueReference for v in g.variables],
                   vals)

    def _convert_general(self) -> None:
        """The outputs when some ports are not Float64: the Float64 buffer (already read)
        and one typed get per other port."""
        buf = self._out_np
        y = [None if ab is None else (float(buf[ab[0]]) if ab[1] - ab[0] == 1
                                      else buf[ab[0]:ab[1]].copy())
             for ab in self._out_slices]
        v3 = self.fmi_version == 3
        for i, g, get in self._typed_out:
            vrs = [x.valueReference for x in g.variables]
            vals = self._call(get.__name__, get, vrs, g.width) if v3 else \
                self._call(get.__name__, get, vrs)
            try:
                y[i] = from_fmi(g, vals)
            except ValueError as e:
                raise FMUError(f"FMU block '{self.name}' ({self._path.name}): output {e}",
                               get.__name__, None, tuple(self.log)) from None
        self._y = tuple(y)

    def _update_general(self, t, *u):
        """One step when some ports are not Float64 (the same protocol as :meth:`update`)."""
        if self._pending:
            self._before_outputs(t, u, True)
        if self._slave is None or self._failed:
            raise FMUError(f"FMU block '{self.name}': the FMU is not set up or failed "
                           "before; call reset()", "doStep")
        if self._nin:
            buf = self._in_np
            for ab, x in zip(self._in_slices, u):
                if ab is not None:
                    buf[ab[0]:ab[1]] = x
            st = self._f_set(*self._set_args)
            if st > 1:
                raise self._fail(self._names[0], st,
                                 detail=f" for inputs {self._input_text(u)} at t={t!r}")
        for i, g, _set in self._typed_in:
            self._set_typed(i, g, u[i], t)
        st = self._f_step(self._cp, ctypes.c_double(t), self._dt_c, *self._step_tail)
        if st or (self._flag_word is not None and self._flag_word.value):
            self._step_status(t, st)
            if self._stop is not None:
                return
        self._read_outputs()
        x = _sum(self._out_mv[:self._nout])
        if x - x != 0.0:
            bad = self._nonfinite(t + self.dt, f"read after {self._names[1]}(t={t!r}, "
                                  f"dt={self.dt!r})")
            if bad is not None:
                self._pend_bad(bad)

    def _step_status(self, t, st) -> None:
        """After a doStep that did not simply succeed: a Warning is fine; a request to stop
        (FMI 2.0: Discard and fmi2Terminated; FMI 3.0: terminateSimulation) keeps the
        outputs as the last sample and ends the run at the next update; anything else
        fails. A Discard without a request to stop fails with :data:`DISCARD` (why a
        fixed-step master cannot retry)."""
        end = t + self.dt
        if self.fmi_version == 2:
            if st == 1:
                return
            if st == 2:
                from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
                s = self._slave
                try:
                    terminated = bool(s.getBooleanStatus(fmi2Terminated))
                except Exception:  # noqa: BLE001 - status function not provided
                    terminated = False
                try:
                    when = float(s.getRealStatus(fmi2LastSuccessfulTime))
                except Exception:  # noqa: BLE001
                    when = None
                if terminated:
                    self._request_stop(t, t if when is None else when,
                                       "fmi2DoStep returned Discard and "
                                       "fmi2GetBooleanStatus(fmi2Terminated) is true")
                    return
                raise self._discarded(t, when)
            raise self._fail(self._names[1], st, detail=f" at t={t!r}, dt={self.dt!r}")
        early, last = self._flags[2].value, self._flags[3].value
        if st == 2 and not self._term.value:
            raise self._discarded(t, last)
        if st > 2:
            raise self._fail(self._names[1], st, detail=f" at t={t!r}, dt={self.dt!r}")
        if self._term.value:  # lastSuccessfulTime is the FMU's time if it returned early
            self._request_stop(t, last if early else end,
                               "fmi3DoStep returned terminateSimulation = true")
        elif early:  # not allowed: the block instantiates with earlyReturnAllowed = false
            raise self._fail(self._names[1], st, detail=(
                f" with earlyReturn = true at t={t!r}, dt={self.dt!r} (it stopped at "
                f"lastSuccessfulTime={last!r} without asking to end the simulation, but the "
                "block instantiated it with earlyReturnAllowed = false, so FMI 3.0 does not "
                "allow an early return; the fmu block steps on a fixed grid)"))

    def _discarded(self, t, when):
        """The FMUError for a Discard without a request to stop."""
        upto = "" if when is None else f"; it computed up to t={when!r}"
        return self._fail(self._names[1], 2, detail=(
            f" at t={t!r}, dt={self.dt!r} without asking to stop{upto}. {DISCARD}"))

    def _nonfinite(self, t_out: float, when: str) -> FMUError | None:
        """An FMUError naming the non-finite values in the output buffer (None if all are
        finite: the caller's quick test is a sum, which may overflow)."""
        bad = []
        for g, ab in zip(self._out_groups, self._out_slices):
            if ab is None:
                continue
            for k in range(ab[0], ab[1]):
                x = self._out_buf[k]
                if not math.isfinite(x):
                    label = g.name if g.width == 1 else f"{g.name}[{k - ab[0] + 1}]"
                    if len(g.variables) == g.width:
                        label = g.variables[k - ab[0]].name
                    bad.append(f"{label}={x!r}")
        if not bad:
            return None
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        return FMUError(f"FMU block '{self.name}' ({self._path.name}): non-finite output "
                        f"{', '.join(bad[:4])}{more} at t={t_out:.12g} ({when})"
                        f"{self._messages()}", self._names[2], 0, tuple(self.log))

    def _pend_bad(self, bad: FMUError) -> None:
        """The non-finite output ``bad``, read after a step, is raised by the next call."""
        self._bad = bad
        self._pending = True
        self._sync_flag()

    def _input_text(self, u) -> str:
        return ", ".join(f"{p.name}={x!r}" for p, x in zip(self.in_ports, u))

    def _claim_instance(self) -> None:
        """FMI 2.0 / 3.0 ``canBeInstantiatedOnlyOncePerProcess = true``: one live instance
        of the FMU per process (an isolated block runs in a process of its own)."""
        cs = self._iface
        if not getattr(cs, "canBeInstantiatedOnlyOncePerProcess", False):
            return
        key = (cs.modelIdentifier, self.model_description.guid)
        owner = _ONCE.get(key)
        if owner is not None and owner is not self:
            raise FMUError(
                f"FMU block '{self.name}' ({self._path.name}): the FMU declares "
                f"canBeInstantiatedOnlyOncePerProcess = true and block '{owner.name}' already "
                "has an instance of it in this process; give the others 'isolate: true' "
                "(each runs in a worker process of its own)", "instantiate")
        _ONCE[key] = self

    def _release_instance(self) -> None:
        cs = self._iface
        key = (cs.modelIdentifier, self.model_description.guid)
        if _ONCE.get(key) is self:
            del _ONCE[key]

    def _request_stop(self, t, when: float, how: str) -> None:
        """Keep the outputs the FMU has now as the last sample; the next update ends the run
        (status "terminated")."""
        try:
            self._read_outputs()
        except FMUError:  # the outputs before the step stay the last sample
            pass
        self._stop = TerminateSimulation(
            f"FMU block '{self.name}' ({self._path.name}) asked to stop the simulation at "
            f"t={when:.12g} in the step from t={t!r}: {how}{self._messages()}")
        self._stop_at = t + self.dt  # the time of the last sample (the end of this step)
        self._pending = True
        self._sync_flag()

    def stop_request(self):
        """``(time of the last sample, reason)`` if the FMU asked to stop and no later
        ``update`` raised it (a request in the run's last step), else None."""
        stop = self._stop
        return None if stop is None else (self._stop_at, str(stop))

