"""Test FMU (not the project's): a ramp source u(t) = slope * t. No inputs."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class PptcTestSource(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.slope = 1.0
        self.u = 0.0
        self.register_variable(Real("slope", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.u = self.slope * start_time

    def do_step(self, current_time, step_size):
        self.u = self.slope * (current_time + step_size)
        return True
