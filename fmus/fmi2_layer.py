"""The FMI 2.0 layer (pythonfmu): registers an adapter's :class:`~pptc.fmus.core.Interface`; no mathematics here.

:class:`Fmi2Layer` is mixed in between an adapter and ``pythonfmu.Fmi2Slave`` (see
:mod:`pptc.fmus.fmi2_script`). It provides what the adapter needs from FMI 2.0:

- the pythonfmu classes and enumerations with which :meth:`pptc.fmus.core.Adapter.register_interface`
  makes one variable per :class:`~pptc.fmus.core.Variable` (``Real`` with a ``unit``, ``Integer``,
  ``Boolean``, ``String``), value references in the interface's order;
- ``finish_model_description`` - what :meth:`pptc.fmus.core.Adapter.to_xml` adds to pythonfmu's model
  description: the ``UnitDefinitions``, the output dependencies (direct feedthrough) and the
  ``InitialUnknowns`` that pythonfmu does not write;
- ``ERROR_STATUS`` - fmi2Error, the level :meth:`pptc.fmus.core.Adapter.log_error` logs at.

The failure policy is in :mod:`pptc.fmus.core`.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = ["Fmi2Layer", "UnitReal", "finish_model_description"]


class UnitReal(Real):
    """A Real variable with a ``unit`` attribute."""

    def __init__(self, name: str, unit: str = "1", **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return node


def finish_model_description(root: Element, interface) -> Element:
    """Add UnitDefinitions, output dependencies and InitialUnknowns to pythonfmu's model description.

    Parameters
    ----------
    root : Element
        ``fmiModelDescription`` as produced by ``Fmi2Slave.to_xml``.
    interface : fmus.core.Interface
        The registered interface (value reference = position).
    """
    variables = interface.variables
    interface.add_unit_definitions(root)
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        interface.set_output_dependencies({int(u.get("index")): u for u in outputs.findall("Unknown")},  # type: ignore[arg-type]
                                          index.__getitem__)
    # the outputs with initial="calculated", as FMI 2.0 requires (pythonfmu writes none); no
    # dependencies attribute: each may depend on every input and parameter
    structure = root.find("ModelStructure")
    calculated = [v for v in variables if v.causality == "output" and v.initial == "calculated"]
    if structure is not None and calculated and structure.find("InitialUnknowns") is None:
        unknowns = SubElement(structure, "InitialUnknowns")
        for v in calculated:
            SubElement(unknowns, "Unknown", index=str(index[v.name]))
    return root


class Fmi2Layer:
    """FMI 2.0 half of a project FMU (between the adapter and ``Fmi2Slave`` in the MRO): what
    :meth:`pptc.fmus.core.Adapter.register_interface` registers the interface with."""

    CAUSALITY, VARIABILITY, INITIAL = Fmi2Causality, Fmi2Variability, Fmi2Initial
    VARIABLE_CLASSES = {"Real": UnitReal, "Integer": Integer, "Boolean": Boolean, "String": String}
    DEFAULT_EXPERIMENT = DefaultExperiment
    ERROR_STATUS = Fmi2Status.error
    finish_model_description = staticmethod(finish_model_description)   # for Adapter.to_xml

    def layer_float_accessors(self, first_vr: int) -> dict:
        """No Real variable besides the interface's (FMI 2.0 has no independent variable to declare)."""
        return {}
