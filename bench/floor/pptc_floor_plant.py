"""Trivial FMU with the plant FMU's interface (1 input, 5 outputs): the FMI floor of a step.

Used by bench/run_example1.py; do_step does no work.
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class FloorPlant(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v = 0.0
        self.x1 = self.x2 = self.x3 = self.y = self.aleph = 0.0
        self.register_variable(Real("v", causality=Fmi2Causality.input, start=0.0))
        for name in ("x1", "x2", "x3", "y", "aleph"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))

    def to_xml(self, model_options=dict()):
        # the plant FMU's model structure: only aleph depends directly on v (value reference 0)
        root = super().to_xml(model_options)
        deps = {"x1": "", "x2": "", "x3": "", "y": "", "aleph": "1"}
        for unknown in root.find("ModelStructure/Outputs"):
            name = list(self.vars.values())[int(unknown.get("index")) - 1].name
            unknown.set("dependencies", deps[name])
        return root

    def do_step(self, current_time, step_size):
        return True
