"""What every adapter shares, independent of the FMI version; no mathematics here.

- :class:`Variable`, :class:`Interface` - the one description of an FMU's interface
  (names, causality, variability, type, unit, description, start, initial, output
  dependencies) that both adapter layers register from: :mod:`pptc.fmus.fmi2_layer`
  (FMI 2.0, pythonfmu) and :mod:`pptc.fmus.fmi3_layer` (FMI 3.0, pythonfmu3);
- :class:`Adapter` - the batched Real and Integer accessors both layers route to;
- the failure policy: :class:`FmuFailure`, :func:`fail`, :func:`reporting`,
  :func:`step_reporting`, :func:`first_non_finite`.

Failure policy (fmus/README.md, "Failures"; measured in ``tests/test_fmu_errors.py`` and
``tests/test_error_message.py``): every failure is logged at level error and recorded in the String
output ``error_message`` (:data:`ERROR_MESSAGE`); invalid parameters and unexpected exceptions raise
(fmi2Error / fmi3Error with the binary ``pptc build`` ships, :mod:`pptc.fmubuild.error_status`);
what goes wrong during a run makes ``do_step`` return False (discard: the instance stays valid).

An adapter (a model class of :mod:`pptc.fmus.plant_fmu`, :mod:`pptc.fmus.controller_fmu`,
:mod:`pptc.fmus.reference_fmu`) is a mixin: the FMI layer (:mod:`pptc.fmus.fmi2_script`,
:mod:`pptc.fmus.fmi3_script`) combines it with the pythonfmu base class and provides
``ERROR_STATUS`` (its library's error status, for :meth:`Adapter.log_error`) and
``finish_model_description`` (for :meth:`Adapter.to_xml`); the adapter provides ``interface()`` and
``accessors()``.
"""

from __future__ import annotations

import functools
import importlib
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["AUTHOR", "LICENSE", "VERSION", "DEFAULT_EXPERIMENT", "UNITS", "ERROR_MESSAGE", "Variable", "Interface",
           "Adapter", "wrapped", "error_message_variable", "FmuFailure", "fail", "reporting", "step_reporting",
           "first_non_finite"]

UNITS = {
    "1": {},
    "s": {"s": "1"},
    "1/s": {"s": "-1"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
}
"""Units used by the FMUs, with their SI base-unit exponents."""

AUTHOR, LICENSE, VERSION = "pptc-fmu", "MIT", "0.1.0"
DEFAULT_EXPERIMENT = (0.0, 50.0, 1e-3)
"""Model metadata shared by the FMUs; DefaultExperiment (start, stop, step): 0..50 s at 1 ms, as the paper's examples."""

CAUSALITIES = ("input", "output", "parameter")
VARIABILITIES = ("continuous", "discrete", "fixed")
TYPES = ("Real", "Integer", "Boolean", "String")
INITIALS = (None, "exact", "calculated")
ERROR_MESSAGE = "error_message"
"""The String output every FMU has: why it failed, the text logged ("" while all is well; see
:meth:`Adapter.log_error`); part of the FMU state."""


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU interface.

    ``type`` is the FMI 2.0 name (Real, Integer, Boolean, String); the FMI 3.0 layer maps it to
    Float64, Int32, Boolean, String. A Real has a unit ("1" unless given); the others none. ``start`` None means "the getter's value when the model
    description is written" (parameters: the default). ``depends_on`` (outputs only) names
    the inputs the output depends on directly at the same communication point; None: not
    declared (dependent on every input).
    """

    name: str
    causality: str
    variability: str
    type: str
    description: str
    unit: str | None = None
    start: float | str | None = None
    initial: str | None = None
    depends_on: tuple[str, ...] | None = None

    def __post_init__(self):
        for attr, allowed in (("causality", CAUSALITIES), ("variability", VARIABILITIES), ("type", TYPES),
                              ("initial", INITIALS)):
            if getattr(self, attr) not in allowed:
                raise ValueError(f"variable {self.name}: {attr} {getattr(self, attr)!r} is not one of {allowed}")
        if self.type == "Real" and self.unit is None:
            object.__setattr__(self, "unit", "1")
        if self.depends_on is not None and self.causality != "output":
            raise ValueError(f"variable {self.name}: only outputs have dependencies")


@dataclass(frozen=True)
class Interface:
    """An FMU's variables in value-reference order (value reference = position, from 0).

    ``extra_units``: unit names a variable may have besides those of :data:`UNITS` (the units of a
    plant description's ``[units]`` table); they are written without base units."""

    variables: tuple[Variable, ...]
    extra_units: tuple[str, ...] = ()
    by_name: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "by_name", {v.name: v for v in self.variables})
        if len(self.by_name) != len(self.variables):
            raise ValueError("interface: variable names are not unique")
        for v in self.variables:
            if v.unit is not None and v.unit not in UNITS and v.unit not in self.extra_units:
                raise ValueError(f"variable {v.name}: unit {v.unit!r} is not defined in fmus.core.UNITS "
                                 f"nor in the interface's extra_units")
        inputs = {v.name for v in self.variables if v.causality == "input"}
        for v in self.variables:
            unknown = set(v.depends_on or ()) - inputs
            if unknown:
                raise ValueError(f"variable {v.name}: depends on {sorted(unknown)}, which are not inputs")

    def units(self) -> dict:
        """The units used, sorted by name: name -> SI base-unit exponents (empty for an extra unit, one
        a plant description declares: a name only)."""
        return {name: UNITS.get(name, {}) for name in sorted({v.unit for v in self.variables} - {None})}  # type: ignore[arg-type,type-var]

    def names(self, causality: str | None = None) -> list[str]:
        """Variable names in value-reference order (of one causality)."""
        return [v.name for v in self.variables if causality is None or v.causality == causality]

    def value_reference(self, name: str) -> int:
        return self.variables.index(self.by_name[name])

    def add_unit_definitions(self, root) -> None:
        """Insert ``UnitDefinitions`` (each unit used, with its SI base units) after the
        ``CoSimulation`` element of a model description, where FMI 2.0 and 3.0 both place it."""
        from xml.etree.ElementTree import Element, SubElement

        units = self.units()
        if not units or root.find("UnitDefinitions") is not None:
            return
        node = Element("UnitDefinitions")
        for name, exponents in units.items():
            unit = SubElement(node, "Unit", name=name)
            if exponents:
                SubElement(unit, "BaseUnit", exponents)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, node)

    def set_output_dependencies(self, unknowns: dict, reference) -> None:
        """Write each output's ``dependencies`` (and ``dependenciesKind``) on its ModelStructure node.

        ``unknowns``: the nodes by a variable's key; ``reference(name)``: that key (FMI 2.0: the
        1-based index; FMI 3.0: the value reference). ``dependencies=""`` declares none."""
        for v in self.variables:
            if v.depends_on is None:
                continue
            node = unknowns[reference(v.name)]
            node.set("dependencies", " ".join(str(reference(i)) for i in v.depends_on))
            if v.depends_on:
                node.set("dependenciesKind", " ".join("dependent" for _ in v.depends_on))


def wrapped(variant: dict | None, package: str, **in_package) -> tuple[dict, object]:
    """What an adapter wraps: its variant and its model package (``pptc.plant``, ``pptc.controller``,
    ``pptc.reference`` or an FMU's renamed copy of one), imported.

    Parameters
    ----------
    variant : dict or None
        In an FMU, its variant file (``pptc_variant.json`` beside the adapter, :mod:`pptc.fmubuild.builder`),
        which names the renamed model package (``core``) and this module (``fmucore``); None in-process.
    package : str
        The adapter's ``__package__`` (``pptc.fmus`` when imported in-process, as in the tests).
    **in_package
        The variant in-process: ``fmu`` (the FMU's name), ``core`` (the model package, a sibling of
        ``package``: ``"plant"``) and any other key the adapter reads.

    Returns
    -------
    tuple
        ``(variant, model package)``; the variant in-process names the package's own modules.
    """
    if variant is None:
        variant = {**in_package, "core": f"{package.rpartition('.')[0]}.{in_package['core']}", "fmucore": __name__}
    return variant, importlib.import_module(variant["core"])


def error_message_variable(depends_on: tuple[str, ...] = ()) -> Variable:
    """The :data:`ERROR_MESSAGE` output (last in every interface, so that the other value references stay
    as they were); ``depends_on``: the inputs whose values at a communication point can set it."""
    return Variable(ERROR_MESSAGE, "output", "discrete", "String",
                    "why the instance failed (a refused initialization, a failed or discarded step), "
                    "as logged; empty while all is well", start="", initial="exact", depends_on=depends_on)


class FmuFailure(RuntimeError):
    """A failure whose reason has already been logged through the FMU logger."""


def fail(slave, message: str):
    """Log and record ``message`` (:meth:`Adapter.log_error`), then raise :class:`FmuFailure` (fmi2Error,
    fmi3Error for the importer)."""
    slave.log_error(message, replace=True)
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
        except Exception as exc:  # noqa: BLE001 - a failed step must not become fatal
            self.log_error(f"do_step at t = {current_time:.9g} s failed: {type(exc).__name__}: {exc}")
            return False

    return wrapper


def first_non_finite(names, values):
    """``(name, value)`` of the first NaN or infinite value, or None."""
    for name, value in zip(names, values):
        if not math.isfinite(value):
            return name, value
    return None


class Adapter:
    """Base of the adapters: the batched accessors both layers route their Real and Integer calls to.

    pythonfmu's own ``get_real``/``get_float64`` check every variable's class with an ABC
    ``isinstance`` at every call; here each distinct request (a tuple of value references) is
    compiled once, at its first call, into a reader or a writer (:meth:`float_reader`,
    :meth:`float_writer`, :meth:`integer_reader`) that the later calls with the same value
    references run directly. An adapter overrides these for the requests it answers faster (a whole
    block of outputs from one evaluation) and falls back to the generic per-variable ones.
    Readers return a new list (pythonfmu's wrappers index the result as a list).
    """

    # for the type checker: what the FMI layer (fmus.fmi2_layer, fmus.fmi3_layer) and pythonfmu's slave
    # class supply after this mixin in the class's MRO
    DEFAULT_EXPERIMENT: Any
    CAUSALITY: Any
    VARIABILITY: Any
    INITIAL: Any
    VARIABLE_CLASSES: Any
    ERROR_STATUS: Any
    layer_float_accessors: Any
    vars: Any
    register_variable: Any
    log: Any

    metadata = {"author": AUTHOR, "license": LICENSE, "version": VERSION}
    experiment = DEFAULT_EXPERIMENT

    def register_interface(self, interface, accessors: dict) -> None:
        """Register every variable of ``interface`` with the FMI layer in the class's MRO.

        ``accessors``: name -> (getter, setter); a name without accessors gets pythonfmu's default
        (the adapter's attribute of that name). The layer (``fmus.fmi2_layer.Fmi2Layer``,
        ``fmus.fmi3_layer.Fmi3Layer``) supplies its library's enumerations (``CAUSALITY``,
        ``VARIABILITY``, ``INITIAL``), variable classes by type (``VARIABLE_CLASSES``; Real ones
        take a ``unit``) and ``DEFAULT_EXPERIMENT`` class: the registration itself is written once."""
        self.interface_description = interface
        self._error_message = ""
        accessors = {ERROR_MESSAGE: (self._get_error_message, None), **accessors}
        for key, value in self.metadata.items():
            setattr(self, key, value)
        self.default_experiment = self.DEFAULT_EXPERIMENT(*self.experiment)
        for v in interface.variables:
            getter, setter = accessors.get(v.name, (None, None))
            kwargs = dict(causality=self.CAUSALITY[v.causality], variability=self.VARIABILITY[v.variability],
                          description=v.description, getter=getter, setter=setter)
            if v.initial is not None:
                kwargs["initial"] = self.INITIAL[v.initial]
            if v.start is not None:
                kwargs["start"] = v.start
            cls = self.VARIABLE_CLASSES[v.type]
            self.register_variable(cls(v.name, unit=v.unit, **kwargs) if v.type == "Real" else cls(v.name, **kwargs))

    def to_xml(self, model_options=dict()):
        """The library's model description (``Fmi2Slave.to_xml``, ``Fmi3Slave.to_xml``), finished by the layer's
        ``finish_model_description`` with what the library does not write (units, output dependencies ...)."""
        return self.finish_model_description(super().to_xml(model_options),  # type: ignore[attr-defined,misc]
                                             self.interface_description)

    def log_error(self, message: str, replace: bool = False) -> None:
        """Log ``message`` at level error (the layer's ``ERROR_STATUS``) through the FMU logger and record
        it as :data:`ERROR_MESSAGE`: a run-time failure only when no reason is recorded yet (the first one
        is what ended the run), a refusal (``replace``, from :func:`fail`) always."""
        if replace or not self._error_message:
            self._error_message = message
        self.log(message, self.ERROR_STATUS)

    def _get_error_message(self) -> str:
        return self._error_message

    def parameter_accessors(self, name: str) -> tuple:
        """``(getter, setter)`` of parameter ``name``, kept in the adapter's ``params`` dict (read at each
        call: a restored FMU state replaces the dict)."""
        return (lambda: self.params[name],  # type: ignore[attr-defined]
                lambda value: self.params.__setitem__(name, value))  # type: ignore[attr-defined]

    def bind_accessors(self) -> None:
        """Index the getters and setters of the Real variables (with the layer's own, after the interface's:
        FMI 3.0's ``time``) and the getters of the Integer ones (call after registering); no request is
        compiled yet."""
        variables = self.interface_description.variables
        reals = [vr for vr, v in enumerate(variables) if v.type == "Real"]
        self._float_getters = {vr: self.vars[vr].getter for vr in reals}
        self._float_setters = {vr: self.vars[vr].setter for vr in reals}
        for vr, (getter, setter) in self.layer_float_accessors(len(variables)).items():   # FMI 3.0: time
            self._float_getters[vr], self._float_setters[vr] = getter, setter
        self._integer_getters = {vr: self.vars[vr].getter for vr, v in enumerate(variables) if v.type == "Integer"}
        self._float_readers: dict = {}
        self._float_writers: dict = {}
        self._integer_readers: dict = {}

    def get_floats(self, vrs) -> list:
        """The values of the Real variables ``vrs`` (a list of float)."""
        key = tuple(vrs)
        read = self._float_readers.get(key)
        if read is None:
            read = self._float_readers[key] = self.float_reader(key)
        return read()

    def set_floats(self, vrs, values) -> None:
        """Set the Real variables ``vrs`` to ``values``."""
        key = tuple(vrs)
        write = self._float_writers.get(key)
        if write is None:
            write = self._float_writers[key] = self.float_writer(key)
        write(values)

    def get_integers(self, vrs) -> list:
        """The values of the Integer variables ``vrs`` (a list of int)."""
        key = tuple(vrs)
        read = self._integer_readers.get(key)
        if read is None:
            read = self._integer_readers[key] = self.integer_reader(key)
        return read()

    def float_reader(self, vrs: tuple):
        """A function of no arguments returning the values of the Real variables ``vrs`` (a new list
        of float), through each variable's getter.

        Raises
        ------
        TypeError
            If a value reference is not that of a Real variable (as pythonfmu's ``get_real``).
        """
        return _reader(self._float_getters, vrs, float, "Real (Float64)")

    def integer_reader(self, vrs: tuple):
        """As :meth:`float_reader`, for Integer variables (a new list of int)."""
        return _reader(self._integer_getters, vrs, int, "Integer (Int32)")

    def float_writer(self, vrs: tuple):
        """A function of ``values`` setting the Real variables ``vrs`` through their setters, in order.

        Raises
        ------
        TypeError
            If a value reference is not that of a Real variable (as pythonfmu's ``set_real``); a
            variable without a setter (an output) raises when written, as before.
        """
        setters = _lookup(self._float_setters, vrs, "Real (Float64)")

        def write(values):
            for setter, value in zip(setters, values):
                setter(value)
        return write


def _lookup(table: dict, vrs: tuple, type_name: str) -> tuple:
    """The entries of ``table`` for ``vrs``; TypeError naming the first value reference not in it."""
    missing = [vr for vr in vrs if vr not in table]
    if missing:
        raise TypeError(f"Variable with valueReference={missing[0]} is not of type {type_name}!")
    return tuple(table[vr] for vr in vrs)


def _reader(getters: dict, vrs: tuple, convert, type_name: str):
    """A reader of ``vrs`` through their ``getters``, each value passed through ``convert``."""
    funcs = _lookup(getters, vrs, type_name)
    if len(funcs) == 1:
        (func,) = funcs
        return lambda: [convert(func())]
    return lambda: [convert(func()) for func in funcs]
