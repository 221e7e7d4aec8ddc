"""Dahlquist's test equation x' = -k x as a model-exchange-only FMU (pythonfmu3, FMI 3.0),
for legcosim's tests: the fmu block integrates it (runner/fmu/me.py)."""
from pythonfmu3 import (Fmi3Causality, Fmi3Initial, Fmi3SlaveBase, Fmi3Variability, Float64,
                        ModelExchange)


class DahlquistME(Fmi3SlaveBase, ModelExchange):
    author = "legcosim tests"
    description = "x' = -k x, model exchange only"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time, self.k, self.x, self.derx = 0.0, 1.0, 1.0, 0.0
        C, V = Fmi3Causality, Fmi3Variability
        self.register_variable(Float64("time", causality=C.independent,
                                       variability=V.continuous))
        self.register_variable(Float64("x", causality=C.output, start=1,
                                       variability=V.continuous, initial=Fmi3Initial.exact))
        self.register_variable(Float64("derx", causality=C.local, variability=V.continuous,
                                       derivative=1))
        self.register_variable(Float64("k", causality=C.parameter, variability=V.fixed))

    def get_continuous_state_derivatives(self):
        self.derx = -self.k * self.x
        return [self.derx]
