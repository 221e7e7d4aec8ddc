"""Three tanks written with pythonfmu3 (FMI 3.0 co-simulation), for legcosim's tests: Float64
array variables, Int32, Int64, UInt64 and Boolean ports, a String parameter and the FMU's
own request to stop (terminateSimulation), made by a third-party exporter."""
import numpy as np
from pythonfmu3 import (Boolean, Dimension, Fmi3Causality, Fmi3Initial, Fmi3Slave,
                        Fmi3StepResult, Fmi3Variability, Float64, Int32, Int64, String, UInt64)


class Tank3(Fmi3Slave):
    author = "legcosim tests"
    description = "three leaking tanks y' = gain u - leak y (exact exponential step)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.gain, self.leak = 2.0, 0.5
        self.u = np.zeros(3)
        self.y = np.ones(3)
        self.offset = 0
        self.steps = 0
        self.stamp = 0
        self.full = False
        self.limit = 5.0
        self.label = "tanks"
        C, V = Fmi3Causality, Fmi3Variability
        dim = [Dimension(start="3")]
        self.register_variable(Float64("time", causality=C.independent,
                                       variability=V.continuous))
        self.register_variable(Float64("gain", causality=C.parameter, variability=V.fixed,
                                       start=2.0))
        self.register_variable(Float64("leak", causality=C.parameter, variability=V.tunable,
                                       start=0.5))
        self.register_variable(Float64("limit", causality=C.parameter, variability=V.fixed,
                                       start=5.0, description="stop when a tank exceeds it"))
        self.register_variable(String("label", causality=C.parameter, variability=V.fixed,
                                      start="tanks"))
        self.register_variable(Float64("u", causality=C.input, variability=V.continuous,
                                       start=np.zeros(3), dimensions=dim,
                                       setter=self._set_u))
        self.register_variable(Int64("offset", causality=C.input, variability=V.discrete,
                                     start=0))
        self.register_variable(Float64("y", causality=C.output, variability=V.continuous,
                                       initial=Fmi3Initial.exact, start=np.ones(3),
                                       dimensions=dim))
        self.register_variable(Int32("steps", causality=C.output, variability=V.discrete,
                                     initial=Fmi3Initial.exact, start=0))
        self.register_variable(UInt64("stamp", causality=C.output, variability=V.discrete,
                                      initial=Fmi3Initial.exact, start=0))
        self.register_variable(Boolean("full", causality=C.output, variability=V.discrete,
                                       initial=Fmi3Initial.exact, start=False))

    def _set_u(self, values):
        # an explicit setter: pythonfmu3 0.3.4's own array setter calls
        # np.reshape(newshape=...), which numpy 2.4 no longer accepts
        self.u = np.asarray(values, dtype=float).reshape(3)

    def do_step(self, current_time, step_size):
        a = np.exp(-self.leak * step_size)
        self.y = a * self.y + (1.0 - a) * self.gain * np.asarray(self.u) / self.leak
        self.steps += 1
        self.stamp = 2**40 + self.steps * 1000 + int(self.offset) + len(self.label)
        self.full = bool(np.max(self.y) > self.limit)
        return Fmi3StepResult(terminateSimulation=self.full)
