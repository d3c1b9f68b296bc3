"""Trivial FMU with the controller FMU's interface (4 inputs, 14 outputs): the FMI floor.

Used by bench/run_example1.py; v and the diagnostics are constants, do_step does no work.
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real

OUTPUTS = ("v", "yr", "e1", "zeta1", "omega", "band_lower", "band_upper", "bound_ratio", "z2", "z3",
           "theta1_norm", "theta2_norm", "theta3_norm")


class FloorController(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x1 = self.x2 = self.x3 = self.yr_in = 0.0
        self.status = 0
        for name in ("x1", "x2", "x3", "yr_in"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))
        self.register_variable(Integer("status", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact))

    def to_xml(self, model_options=dict()):
        # the controller FMU's model structure: the norms depend on no input, the rest on all four
        root = super().to_xml(model_options)
        for unknown in root.find("ModelStructure/Outputs"):
            name = list(self.vars.values())[int(unknown.get("index")) - 1].name
            unknown.set("dependencies", "" if name.endswith("_norm") else "1 2 3 4")
        return root

    def do_step(self, current_time, step_size):
        return True
