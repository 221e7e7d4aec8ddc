"""Run time of the FMI 3.0 FMUs that ``legcosim export-fmu --fmi 3`` writes (pythonfmu3): the
block behind :class:`legcosim.runner.fmu.export.slave.BlockCore`, as the FMI 2.0 export, with FMI
3.0's variable classes (Float64, Int32, Boolean, String) after the independent variable
``time`` (value reference 0) and its step result (what the FMU needs at run time is in
:mod:`legcosim.runner.fmu.export.slave`)."""
from __future__ import annotations

from pythonfmu3 import Boolean, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3StepResult, \
    Fmi3Variability, Float64, Int32, String

from .slave import BlockCore

__all__ = ["BlockSlave3"]

_TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}


class BlockSlave3(BlockCore, Fmi3Slave):
    """A legcosim block behind the FMI 3.0 co-simulation interface (pythonfmu3)."""

    _STATUS = Fmi3Status

    def _before_variables(self) -> None:
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       getter=self._clock), nested=False)

    def _clock(self) -> float:
        if self._blk is None:
            return self._t0
        return self._t0 + (self._k + self._j / self._substeps) * self._blk.dt

    def _variable(self, vtype: str, name: str, causality: str, getter, setter) -> None:
        fixed = causality == "parameter"
        variability = Fmi3Variability.fixed if fixed else (
            Fmi3Variability.continuous if vtype == "Real" else Fmi3Variability.discrete)
        self.register_variable(_TYPES[vtype](name, causality=Fmi3Causality[causality],
                                             variability=variability, getter=getter,
                                             setter=setter), nested=False)

    def enter_initialization_mode(self):
        pass

    def do_step(self, current_time, step_size):
        ok = BlockCore.do_step(self, current_time, step_size)
        return Fmi3StepResult(status=Fmi3Status.ok if ok else Fmi3Status.error)
