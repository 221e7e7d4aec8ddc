"""A bouncing ball written with pythonfmu (FMI 2.0 co-simulation), for legcosim's tests:
Real, Integer, Boolean and String variables made by a third-party exporter."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String


class BallPy2(Fmi2Slave):
    author = "legcosim tests"
    description = "bouncing ball (explicit Euler substeps), pythonfmu"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.h, self.v, self.g, self.e = 1.0, 0.0, 9.81, 0.7
        self.substeps = 10
        self.bounces = 0
        self.contact = False
        self.push = 0.0
        self.frozen = False
        self.label = "ball"
        C, V = Fmi2Causality, Fmi2Variability
        self.register_variable(Real("h", causality=C.output, variability=V.continuous, initial=Fmi2Initial.exact))
        self.register_variable(Real("v", causality=C.output, variability=V.continuous, initial=Fmi2Initial.exact))
        self.register_variable(Real("g", causality=C.parameter, variability=V.fixed))
        self.register_variable(Real("e", causality=C.parameter, variability=V.tunable))
        self.register_variable(Integer("substeps", causality=C.parameter, variability=V.fixed))
        self.register_variable(String("label", causality=C.parameter, variability=V.fixed))
        self.register_variable(Real("push", causality=C.input, variability=V.continuous))
        self.register_variable(Boolean("frozen", causality=C.input, variability=V.discrete))
        self.register_variable(Integer("bounces", causality=C.output, variability=V.discrete, initial=Fmi2Initial.exact))
        self.register_variable(Boolean("contact", causality=C.output, variability=V.discrete, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        if self.frozen:
            return True
        dt = step_size / self.substeps
        self.contact = False
        for _ in range(self.substeps):
            self.v += (self.push - self.g) * dt
            self.h += self.v * dt
            if self.h <= 0.0 and self.v < 0.0:
                self.h = -self.h
                self.v = -self.e * self.v
                self.bounces += 1
                self.contact = True
        return True
