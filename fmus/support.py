"""The FMI 2.0 layer (pythonfmu): registers an adapter's :class:`~fmus.core.Interface`; no mathematics here.

:class:`Fmi2Layer` is mixed in between an adapter and ``pythonfmu.Fmi2Slave`` (see
:mod:`fmus.fmi2`). It provides what the adapter needs from FMI 2.0:

- ``register_interface(interface, accessors)`` - one pythonfmu variable per
  :class:`~fmus.core.Variable` (``Real`` with a ``unit``, ``Integer``, ``Boolean``), value
  references in the interface's order;
- ``to_xml`` - pythonfmu's model description plus the ``UnitDefinitions``, the output
  dependencies (direct feedthrough) and the ``InitialUnknowns`` that pythonfmu does not
  write;
- ``log_error(message)`` - a message at fmi2Error through the FMU logger.

The failure policy is in :mod:`fmus.core`.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real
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


_CLASSES = {"Integer": Integer, "Boolean": Boolean}


def _variable(v, getter, setter):
    kwargs = dict(causality=Fmi2Causality[v.causality], variability=Fmi2Variability[v.variability],
                  description=v.description, getter=getter, setter=setter)
    if v.initial is not None:
        kwargs["initial"] = Fmi2Initial[v.initial]
    if v.start is not None:
        kwargs["start"] = v.start
    if v.type == "Real":
        return UnitReal(v.name, unit=v.unit, **kwargs)
    return _CLASSES[v.type](v.name, **kwargs)


class Fmi2Layer:
    """FMI 2.0 half of a project FMU (between the adapter and ``Fmi2Slave`` in the MRO)."""

    def register_interface(self, interface, accessors: dict) -> None:
        """Register every variable of ``interface``; ``accessors``: name -> (getter, setter).

        A name without accessors gets pythonfmu's default (the adapter's attribute of that name)."""
        self.interface_description = interface
        for key, value in self.metadata.items():
            setattr(self, key, value)
        self.default_experiment = DefaultExperiment(*self.experiment)
        for v in interface.variables:
            self.register_variable(_variable(v, *accessors.get(v.name, (None, None))))

    def log_error(self, message: str) -> None:
        """Log ``message`` at level error through the FMU logger."""
        self.log(message, Fmi2Status.error)

    def to_xml(self, model_options=dict()):
        return finish_model_description(super().to_xml(model_options), self.interface_description)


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
    units = interface.units()
    if units:
        node = Element("UnitDefinitions")
        for name, exponents in units.items():
            unit = SubElement(node, "Unit", name=name)
            SubElement(unit, "BaseUnit", exponents) if exponents else None
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, node)
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        by_index = {int(u.get("index")): u for u in outputs.findall("Unknown")}
        for v in variables:
            if v.depends_on is None:
                continue
            node = by_index[index[v.name]]
            node.set("dependencies", " ".join(str(index[i]) for i in v.depends_on))
            if v.depends_on:
                node.set("dependenciesKind", " ".join("dependent" for _ in v.depends_on))
    # the outputs with initial="calculated", as FMI 2.0 requires (pythonfmu writes none); no
    # dependencies attribute: each may depend on every input and parameter
    structure = root.find("ModelStructure")
    calculated = [v for v in variables if v.causality == "output" and v.initial == "calculated"]
    if structure is not None and calculated and structure.find("InitialUnknowns") is None:
        unknowns = SubElement(structure, "InitialUnknowns")
        for v in calculated:
            SubElement(unknowns, "Unknown", index=str(index[v.name]))
    return root
