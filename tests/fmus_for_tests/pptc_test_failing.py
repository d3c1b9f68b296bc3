"""Test FMU (not the project's): passes u through to y and fails at a chosen time.

``mode`` 0: doStep returns False (fmi2Discard) from ``fail_at`` on; 1: raises (fmi2Fatal).
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class PptcTestFailing(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail_at = 1.0
        self.mode = 0
        self.u = 0.0
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, getter=lambda: self.u))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at - 1e-12:
            self.log(f"failing on purpose at t = {current_time:.6g}", Fmi2Status.error)
            if self.mode == 1:
                raise RuntimeError("failing on purpose")
            return False
        return True
