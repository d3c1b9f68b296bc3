"""The FMI 3.0 layer (pythonfmu3): registers an adapter's :class:`~pptc.fmus.core.Interface`; no mathematics here.

:class:`Fmi3Layer` is mixed in between an adapter and ``pythonfmu3.Fmi3Slave`` (see
:mod:`pptc.fmus.fmi3_script`); it is the FMI 3.0 counterpart of :class:`pptc.fmus.fmi2_layer.Fmi2Layer` and
registers the same interface: the same names, value references, units, descriptions and
start values, with the FMI 3.0 types (Real -> Float64, Integer -> Int32, Boolean ->
Boolean, String -> String). ``finish_model_description`` (through :meth:`pptc.fmus.core.Adapter.to_xml`)
adds what pythonfmu3 0.3.4 does not write:

- the output dependencies (``ModelStructure/Output`` ``dependencies`` by value reference;
  ``dependencies=""``: none at the same communication point);
- ``UnitDefinitions`` (units are written from the interface, with their SI base units);
- the independent variable ``time`` (FMI 3.0 requires one), after every other variable so
  that the value references stay those of the FMI 2.0 FMU.

``time`` is not a pythonfmu3 variable (pythonfmu3 0.3.4 would write it with the attributes of
an ordinary one); :meth:`Fmi3Layer.layer_float_accessors` gives it to the adapter's batched
Float64 accessors, so that ``fmi3GetFloat64`` reads it alone or with the others (the adapter's
clock: the start time, then the end of the last step), and ``fmi3SetFloat64`` on it is refused
(fmi3Error, logged), as FMI 3.0 has it.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import (Boolean, DefaultExperiment, Fmi3Causality, Fmi3Initial, Fmi3Status, Fmi3Variability, Float64,
                        Int32, String)
from pythonfmu3.fmi3slave import Fmi3StepResult

__all__ = ["Fmi3Layer", "finish_model_description"]


def finish_model_description(root: Element, interface) -> Element:
    """Add UnitDefinitions, output dependencies and the independent ``time`` to pythonfmu3's model description."""
    variables = interface.variables
    interface.add_unit_definitions(root)
    SubElement(root.find("ModelVariables"), "Float64", name="time", valueReference=str(len(variables)),  # type: ignore[arg-type]
               causality="independent", variability="continuous", description="simulation time")
    vr = {v.name: i for i, v in enumerate(variables)}
    outputs = root.find("ModelStructure").findall("Output")      # type: ignore[union-attr]
    interface.set_output_dependencies({int(u.get("valueReference")): u for u in outputs},  # type: ignore[arg-type]
                                      vr.__getitem__)
    return root


class Fmi3Layer:
    """FMI 3.0 half of a project FMU (between the adapter and ``Fmi3Slave`` in the MRO): what
    :meth:`pptc.fmus.core.Adapter.register_interface` registers the interface with."""

    CAUSALITY, VARIABILITY, INITIAL = Fmi3Causality, Fmi3Variability, Fmi3Initial
    VARIABLE_CLASSES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}
    DEFAULT_EXPERIMENT = DefaultExperiment
    ERROR_STATUS = Fmi3Status.error
    DISCARDED = Fmi3StepResult(status=Fmi3Status.discard, terminateSimulation=True)
    """What fmi3DoStep answers for a step the adapter refuses (``do_step`` returns False: a bound violation,
    a NaN input ...): fmi3Discard with terminateSimulation true (lastSuccessfulTime: the step's start), the
    FMI 3.0 form of pythonfmu 0.7.0's fmi2Discard with fmi2Terminated true."""
    finish_model_description = staticmethod(finish_model_description)   # for Adapter.to_xml
    time: float                                                          # the adapter's clock

    def layer_float_accessors(self, first_vr: int) -> dict:
        """``{value reference: (getter, setter)}`` of ``time``, whose value reference ``first_vr`` follows
        the interface's variables (:func:`finish_model_description`)."""
        return {first_vr: (lambda: self.time, _set_time)}


def _set_time(value) -> None:
    raise TypeError(f"time is the independent variable: fmi3EnterInitializationMode and fmi3DoStep set it, "
                    f"fmi3SetFloat64 does not (got {value!r})")
