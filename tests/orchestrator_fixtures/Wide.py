"""Benchmark/test FMU: N Real inputs u<i> and N Real outputs y<i> = 0.5*u<i> + t (N = 20)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

N = 20


class Wide(Fmi2Slave):
    author = "boostsim tests"
    description = "many inputs and outputs"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i in range(N):
            setattr(self, f"u{i}", 0.0)
            setattr(self, f"y{i}", 0.0)
            self.register_variable(Real(f"u{i}", causality=Fmi2Causality.input))
        for i in range(N):
            self.register_variable(Real(f"y{i}", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        d = self.__dict__
        for i in range(N):
            d[f"y{i}"] = 0.5 * d[f"u{i}"] + t
        return True
