"""Test FMU (not the project's): first-order lag tau x' = u - x, exact for u held over the step."""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class PptcTestLag(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.tau = 0.5
        self.x0 = 0.0
        self.u = 0.0
        self.x = 0.0
        self.register_variable(Real("tau", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("x", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact))

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        for unknown in root.find("ModelStructure/Outputs"):
            unknown.set("dependencies", "")         # x is a state: no direct feedthrough
        return root

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        e = math.exp(-step_size / self.tau)
        self.x = self.u + (self.x - self.u) * e
        return True
