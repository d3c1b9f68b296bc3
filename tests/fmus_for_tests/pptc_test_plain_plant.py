"""Test FMU (not the project's): a plant written by hand with pythonfmu, as a user would, with no
output dependencies declared (pythonfmu writes none): x1' = x2, x2' = v - x2, exact per step for v held."""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class PptcTestPlainPlant(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v = 0.0
        self.x1 = 0.0
        self.x2 = 0.0
        self.register_variable(Real("v", causality=Fmi2Causality.input, start=0.0))
        for name in ("x1", "x2"):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        e = math.exp(-step_size)
        x2 = self.v + (self.x2 - self.v) * e
        self.x1 += self.v * step_size + (self.x2 - self.v) * (1.0 - e)
        self.x2 = x2
        return True
