"""Test FMU (not the project's): misbehaves on purpose from ``at`` (s) on, as ``mode`` says.

``mode`` 0: behaves (y = u); 1: y becomes NaN; 2: y becomes +inf; 3: doStep sleeps for ever;
4: doStep busy-loops for ever; 5: the process ends at once (``os._exit(9)``); 6: segfault.
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class PptcTestHostile(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.at = 0.5
        self.mode = 0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        import os
        import time

        self.y = self.u + current_time
        if current_time >= self.at - 1e-12:
            if self.mode == 1:
                self.y = float("nan")
            elif self.mode == 2:
                self.y = float("inf")
            elif self.mode == 3:
                while True:
                    time.sleep(1000)
            elif self.mode == 4:
                while True:
                    pass
            elif self.mode == 5:
                os._exit(9)
            elif self.mode == 6:
                import ctypes

                ctypes.string_at(0)
        return True
