"""Test FMU: y = k*u + bias (u, y in ft), updated in do_step from the input held at the step start."""
from pythonfmu import Fmi2Causality, Fmi2Variability, Real

from unitslave import UnitSlave


class Gain(UnitSlave):
    author = "boostsim tests"
    description = "gain"
    units = {"u": "ft", "y": "ft", "bias": "ft"}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.bias = 0.0
        self.u = 0.0
        self.y = 0.0
        self.u0 = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("bias", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("u0", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.u0 = self.u
        self.y = self.k * self.u + self.bias

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u + self.bias
        return True
