"""What the plant and controller adapters share; no mathematics here.

- :func:`load_variant` - the FMU's build configuration (``pptc_variant.json``
  beside the adapter script inside an FMU; defaults when run from the repository);
- :class:`UnitReal` - a pythonfmu ``Real`` with a ``unit``;
- :func:`finish_model_description` - adds ``UnitDefinitions`` and the output
  dependencies (direct feedthrough) that pythonfmu does not write;
- :func:`log_error`, :func:`fail`, :func:`reporting`, :func:`step_reporting` -
  how failures reach the importer.

Failure policy (pythonfmu 0.7.0 constraints, measured in ``tests/test_fmu_errors.py``):

- pythonfmu turns any Python exception into ``fmi2Fatal`` and passes only
  "unknown error" on; after ``fmi2Fatal`` FMI 2.0 allows no further call, and
  pythonfmu double-frees its Python objects if ``fmi2FreeInstance`` is called
  anyway (a later segmentation fault). So exceptions are used only where FMI
  offers no other way to fail: invalid parameters at initialization.
- Everything that can go wrong during a run (a bound violation, a NaN input, a
  non-finite state) is logged and makes ``do_step`` return False, which
  pythonfmu reports as ``fmi2Discard``: the instance stays valid, can be read,
  restored to a saved state, terminated and freed.
- pythonfmu delivers log messages only when the importer instantiates with
  ``loggingOn = fmi2True``; with logging off even errors are dropped.
"""

from __future__ import annotations

import functools
import math
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import DefaultExperiment, Real
from pythonfmu.enums import Fmi2Status

__all__ = ["AUTHOR", "LICENSE", "VERSION", "DEFAULT_EXPERIMENT", "get_real", "set_real", "UnitReal", "UNITS", "finish_model_description", "FmuFailure", "log_error", "fail", "reporting",
           "step_reporting", "first_non_finite"]

UNITS = {
    "1": {},
    "s": {"s": "1"},
    "1/s": {"s": "-1"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
}
"""Units used by the FMUs, with their SI base-unit exponents."""


AUTHOR, LICENSE, VERSION = "pptc-fmu", "MIT", "0.1.0"
DEFAULT_EXPERIMENT = DefaultExperiment(start_time=0.0, stop_time=50.0, step_size=1e-3)
"""Model metadata shared by the FMUs: 0..50 s at 1 ms, as the paper's examples."""


def _real_tables(slave):
    tables = getattr(slave, "_pptc_real_tables", None)
    if tables is None:
        reals = {vr: v for vr, v in slave.vars.items() if isinstance(v, Real)}
        tables = slave._pptc_real_tables = ({vr: v.getter for vr, v in reals.items()},
                                            {vr: v.setter for vr, v in reals.items()})
    return tables


def get_real(slave, vrs):
    """``Fmi2Slave.get_real`` without pythonfmu's per-variable ABC ``isinstance`` check."""
    getters = _real_tables(slave)[0]
    try:
        return [float(getters[vr]()) for vr in vrs]
    except KeyError as exc:
        raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type Real!") from None


def set_real(slave, vrs, values) -> None:
    """``Fmi2Slave.set_real`` with the setters looked up once."""
    setters = _real_tables(slave)[1]
    for vr, value in zip(vrs, values):
        try:
            setter = setters[vr]
        except KeyError:
            raise TypeError(f"Variable with valueReference={vr} is not of type Real!") from None
        setter(value)


class UnitReal(Real):
    """A Real variable with a ``unit`` attribute (one of :data:`UNITS`)."""

    def __init__(self, name: str, unit: str = "1", **kwargs):
        super().__init__(name, **kwargs)
        if unit not in UNITS:
            raise ValueError(f"unit {unit!r} is not defined in fmus.support.UNITS")
        self.unit = unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return node


def finish_model_description(root: Element, variables, dependencies: dict[str, list[str]]) -> Element:
    """Add UnitDefinitions and output dependencies to pythonfmu's model description.

    Parameters
    ----------
    root : Element
        ``fmiModelDescription`` as produced by ``Fmi2Slave.to_xml``.
    variables : iterable of ScalarVariable
        The registered variables in value-reference order.
    dependencies : dict
        Output name -> names of the inputs it depends on directly (an empty list
        means no direct feedthrough). Outputs not listed keep pythonfmu's default
        (dependent on everything).
    """
    variables = list(variables)
    used = sorted({getattr(v, "unit", None) for v in variables} - {None})
    if used:
        units = Element("UnitDefinitions")
        for name in used:
            unit = SubElement(units, "Unit", name=name)
            SubElement(unit, "BaseUnit", UNITS[name]) if UNITS[name] else None
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, units)
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        by_index = {int(u.get("index")): u for u in outputs.findall("Unknown")}
        for name, inputs in dependencies.items():
            node = by_index[index[name]]
            node.set("dependencies", " ".join(str(index[i]) for i in inputs))
            if inputs:
                node.set("dependenciesKind", " ".join("dependent" for _ in inputs))
    _add_initial_unknowns(root, variables, index)
    return root


def _add_initial_unknowns(root: Element, variables, index) -> None:
    """List the outputs with initial="calculated" in ``ModelStructure/InitialUnknowns``, as FMI 2.0 requires
    (pythonfmu writes none). No ``dependencies`` attribute: each may depend on every input and parameter."""
    structure = root.find("ModelStructure")
    calculated = [v for v in variables if getattr(v, "causality", None) is not None
                  and v.causality.name == "output" and v.initial is not None and v.initial.name == "calculated"]
    if structure is None or not calculated or structure.find("InitialUnknowns") is not None:
        return
    unknowns = SubElement(structure, "InitialUnknowns")
    for v in calculated:
        SubElement(unknowns, "Unknown", index=str(index[v.name]))


class FmuFailure(RuntimeError):
    """A failure whose reason has already been logged through the FMU logger."""


def log_error(slave, message: str) -> None:
    """Log ``message`` at level error through the FMU logger."""
    slave.log(message, Fmi2Status.error)


def fail(slave, message: str):
    """Log ``message`` at level error, then raise :class:`FmuFailure` (fmi2Fatal for the importer)."""
    log_error(slave, message)
    raise FmuFailure(message)


def reporting(method):
    """Decorator: log any unexpected exception of an FMI entry point before it propagates."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except FmuFailure:
            raise
        except Exception as exc:  # noqa: BLE001 - everything must reach the importer's log
            fail(self, f"{method.__name__} failed: {type(exc).__name__}: {exc}")

    return wrapper


def step_reporting(method):
    """Decorator for ``do_step``: an unexpected exception is logged and the step discarded."""

    @functools.wraps(method)
    def wrapper(self, current_time, step_size):
        try:
            return method(self, current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - a failed step must not become fmi2Fatal
            log_error(self, f"do_step at t = {current_time:.9g} s failed: {type(exc).__name__}: {exc}")
            return False

    return wrapper


def first_non_finite(names, values):
    """``(name, value)`` of the first NaN or infinite value, or None."""
    for name, value in zip(names, values):
        if not math.isfinite(value):
            return name, value
    return None
