"""Test FMU (not the project's): asks to end the simulation at ``stop_at``.

A staircase ``n`` (Integer: +1 per ``period`` s) with ``y = n * height``. The step that would
pass ``stop_at`` does not happen: ``do_step`` returns False without logging an error.
pythonfmu 0.7.0 turns that into fmi2Discard and answers fmi2GetBooleanStatus(fmi2Terminated)
with true (fmi2LastSuccessfulTime: the step's start), which is how an FMU asks to terminate
(the modelica Reference FMU ``Stair`` does it at t = 9 s).
"""

from xml.etree.ElementTree import SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


def declare_initial_unknowns(root):
    """ModelStructure/InitialUnknowns: the outputs with initial="calculated" (pythonfmu writes none)."""
    variables = list(root.find("ModelVariables"))
    indices = [str(i + 1) for i, sv in enumerate(variables)
               if sv.get("causality") == "output" and sv.get("initial") == "calculated"]
    if indices:
        unknowns = SubElement(root.find("ModelStructure"), "InitialUnknowns")
        for index in indices:
            SubElement(unknowns, "Unknown", index=index, dependencies="")


class PptcTestStopper(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.stop_at, self.period, self.height = 0.55, 0.1, 0.5
        self.n, self.stopped = 0, False
        self.register_variable(Real("stop_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("period", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("height", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("n", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.exact, start=0))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                    initial=Fmi2Initial.calculated, getter=lambda: self.n * self.height))
        self.register_variable(Boolean("stopped", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.calculated,
                                       getter=lambda: self.stopped))

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        declare_initial_unknowns(root)
        return root

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if end > self.stop_at + 1e-12:
            self.stopped = True
            return False                    # no error logged: a request to terminate, not a failure
        self.n = int(end / self.period + 1e-9)
        return True
