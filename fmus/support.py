"""What the plant and controller adapters share; no mathematics here.

- :func:`load_variant` - the FMU's build configuration (``pptc_variant.json``
  beside the adapter script inside an FMU; defaults when run from the repository);
- :class:`UnitReal` - a pythonfmu ``Real`` with a ``unit``;
- :func:`finish_model_description` - adds ``UnitDefinitions`` and the output
  dependencies (direct feedthrough) that pythonfmu does not write;
- :func:`fail` / :func:`reporting` - every failure is logged through the FMU
  logger at level error, then raised. pythonfmu turns any Python exception into
  ``fmi2Fatal`` and passes only "unknown error" to the importer, so the logged
  message is how the reason reaches the user.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Real
from pythonfmu.enums import Fmi2Status

__all__ = ["VARIANT_FILE", "load_variant", "UnitReal", "UNITS", "finish_model_description", "FmuFailure", "fail",
           "reporting", "check_finite"]

VARIANT_FILE = "pptc_variant.json"

UNITS = {
    "1": {},
    "s": {"s": "1"},
    "1/s": {"s": "-1"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
}
"""Units used by the FMUs, with their SI base-unit exponents."""


def load_variant(script_file: str, defaults: dict) -> dict:
    """The variant configuration beside ``script_file`` merged over ``defaults``."""
    path = Path(script_file).with_name(VARIANT_FILE)
    if not path.is_file():
        return dict(defaults)
    return {**defaults, **json.loads(path.read_text(encoding="utf-8"))}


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
    return root


class FmuFailure(RuntimeError):
    """A failure whose reason has already been logged through the FMU logger."""


def fail(slave, message: str):
    """Log ``message`` at level error through the FMU logger, then raise :class:`FmuFailure`."""
    slave.log(f"{slave.instance_name}: {message}", Fmi2Status.error)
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


def check_finite(slave, names, values, t: float) -> None:
    """Fail with a message naming the first NaN or infinite input."""
    for name, value in zip(names, values):
        if not math.isfinite(value):
            fail(slave, f"input {name} = {value} is not finite at t = {t:.9g} s")
