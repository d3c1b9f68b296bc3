"""Test FMU (not the project's): Integer, Boolean, String and Enumeration inputs, outputs and parameters.

pythonfmu has no Enumeration class: ``mode_in``, ``mode_out`` and ``mode_par`` are Integers in
Python (FMI 2.0 reads and writes Enumerations with the Integer functions) and are declared as
``Enumeration`` of the type ``Mode`` (off = 0, slow = 1, fast = 2) in the model description.

Per step: ``count`` += ``n_par``; outputs, all direct feedthrough of the inputs:
``i_out = i_in * n_par + count``, ``b_out = b_in xor flag_par``, ``s_out = label|s_in|count`` (a
label with a comma and a quote by default: results.csv must quote it), ``mode_out`` =
``mode_in`` or ``mode_par`` when ``mode_in`` is off, ``r_out = 0.5 * count + i_in``.
"""

from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String

def declare_initial_unknowns(root):
    """ModelStructure/InitialUnknowns: the outputs with initial="calculated" (pythonfmu writes none)."""
    variables = list(root.find("ModelVariables"))
    indices = [str(i + 1) for i, sv in enumerate(variables)
               if sv.get("causality") == "output" and sv.get("initial") == "calculated"]
    if indices:
        unknowns = SubElement(root.find("ModelStructure"), "InitialUnknowns")
        for index in indices:
            SubElement(unknowns, "Unknown", index=index, dependencies="")


ENUMS = ("mode_in", "mode_out", "mode_par")
ITEMS = (("off", 0), ("slow", 1), ("fast", 2))


class PptcTestTypes(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.n_par, self.flag_par, self.label, self.mode_par = 3, False, 'a,"b"', 1
        self.i_in, self.b_in, self.s_in, self.mode_in = 0, False, "", 0
        self.count = 0
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        inp = dict(causality=Fmi2Causality.input, variability=Fmi2Variability.discrete)
        out = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                   initial=Fmi2Initial.calculated)
        self.register_variable(Integer("n_par", **par))
        self.register_variable(Boolean("flag_par", **par))
        self.register_variable(String("label", **par))
        self.register_variable(Integer("mode_par", **par))
        self.register_variable(Integer("i_in", start=0, **inp))
        self.register_variable(Boolean("b_in", start=False, **inp))
        self.register_variable(String("s_in", start="", **inp))
        self.register_variable(Integer("mode_in", start=0, **inp))
        self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.exact, start=0))
        self.register_variable(Integer("i_out", getter=lambda: self.i_in * self.n_par + self.count, **out))
        self.register_variable(Boolean("b_out", getter=lambda: self.b_in != self.flag_par, **out))
        self.register_variable(String("s_out", getter=lambda: f"{self.label}|{self.s_in}|{self.count}", **out))
        self.register_variable(Integer("mode_out", getter=lambda: self.mode_in or self.mode_par, **out))
        self.register_variable(Real("r_out", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.calculated, getter=lambda: 0.5 * self.count + self.i_in))

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        types = Element("TypeDefinitions")
        enum = SubElement(SubElement(types, "SimpleType", name="Mode"), "Enumeration")
        for name, value in ITEMS:
            SubElement(enum, "Item", name=name, value=str(value))
        root.insert(list(root).index(root.find("CoSimulation")) + 1, types)
        for sv in root.find("ModelVariables"):
            if sv.get("name") in ENUMS:
                integer = sv.find("Integer")
                integer.tag = "Enumeration"
                integer.set("declaredType", "Mode")
        declare_initial_unknowns(root)
        return root

    def do_step(self, current_time, step_size):
        self.count += self.n_par
        return True
