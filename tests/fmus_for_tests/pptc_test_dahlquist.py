"""Test FMU (not the project's): Dahlquist's x' = -k x, forward Euler over the step.

``x`` is an output with ``initial="exact"`` (settable before initialization, FMI 2.0);
``der_x`` is an output with ``initial="calculated"`` and ``revision`` a constant: neither may be
given a start value. ``guess`` is a local with ``initial="approx"`` (settable only before
initialization mode): it is copied to ``guess_used`` when initialization mode is entered.
"""

from xml.etree.ElementTree import SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


def declare_initial_unknowns(root):
    """ModelStructure/InitialUnknowns: the outputs with initial="calculated" (pythonfmu writes none)."""
    variables = list(root.find("ModelVariables"))
    indices = [str(i + 1) for i, sv in enumerate(variables)
               if sv.get("causality") == "output" and sv.get("initial") == "calculated"]
    if indices:
        unknowns = SubElement(root.find("ModelStructure"), "InitialUnknowns")
        for index in indices:
            SubElement(unknowns, "Unknown", index=index, dependencies="")


class PptcTestDahlquist(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.x, self.guess, self.guess_used, self.revision = 1.0, 1.0, 0.5, 0.0, 2
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, start=1.0))
        self.register_variable(Real("der_x", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.calculated, getter=lambda: -self.k * self.x))
        self.register_variable(Real("guess", causality=Fmi2Causality.local, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.approx, start=0.5))
        self.register_variable(Real("guess_used", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.discrete, initial=Fmi2Initial.calculated,
                                    getter=lambda: self.guess_used))
        self.register_variable(Integer("revision", causality=Fmi2Causality.local,
                                       variability=Fmi2Variability.constant))

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        for unknown in root.find("ModelStructure/Outputs"):
            unknown.set("dependencies", "")
        declare_initial_unknowns(root)
        return root

    def enter_initialization_mode(self):
        self.guess_used = self.guess

    def do_step(self, current_time, step_size):
        self.x += step_size * (-self.k * self.x)
        return True
