"""Test FMU (not the project's): a bouncing ball, the states as outputs with initial="exact".

``h`` and ``v`` are outputs with ``initial="exact"`` (how many third-party FMUs declare initial
states; FMI 2.0 lets a master set them before initialization). Over a step: free fall, exact for
constant g; when h would cross 0, the state is reset at the impact (an event-like jump of v:
v -> -e v) and the fall goes on from there. ``bounces`` (Integer) counts the resets,
``impact`` (Boolean) is true in the step after one.
"""

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class PptcTestBall(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.g, self.e = 9.81, 0.7
        self.h, self.v = 1.0, 0.0
        self.bounces, self.impact = 0, False
        self.register_variable(Real("g", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("e", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("h", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, start=1.0))
        self.register_variable(Real("v", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, start=0.0))
        self.register_variable(Integer("bounces", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact, start=0))
        self.register_variable(Boolean("impact", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact, start=False))

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        for unknown in root.find("ModelStructure/Outputs"):
            unknown.set("dependencies", "")         # states: no direct feedthrough
        return root

    def do_step(self, current_time, step_size):
        left, self.impact = step_size, False
        while left > 0:
            # time to the ground: h + v s - g s^2 / 2 = 0
            s = (self.v + math.sqrt(self.v * self.v + 2 * self.g * max(self.h, 0.0))) / self.g
            if s >= left or abs(self.v) < 1e-3 and self.h <= 1e-9:
                self.h = max(self.h + self.v * left - 0.5 * self.g * left * left, 0.0)
                self.v = self.v - self.g * left if self.h > 0 else 0.0
                break
            self.h, self.v = 0.0, -self.e * (self.v - self.g * s)      # the reset
            self.bounces += 1
            self.impact = True
            left -= s
        return True
