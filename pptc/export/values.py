"""A scenario's parameter value as an exported file holds it: typed, or as text.

One conversion for every export: the SSD's parameter sets (:mod:`pptc.export.ssp`), the
container's parameters (:mod:`pptc.export.container`) and the defaults of an archive's FMUs
(:mod:`pptc.export.archive_fmus`). An Enumeration given by item name becomes its value (FMI 2.0
sets enumerations through fmi2SetInteger), a Real given as a TOML integer becomes a float.
"""

from __future__ import annotations

from ..master.validation import fmi_value

__all__ = ["typed_value", "value_text"]


def typed_value(variable, value):
    """``value`` of the FMU variable ``variable`` (fmpy's ``ModelVariable``) as a Python ``bool``,
    ``int`` (Integer, Enumeration), ``str`` or ``float``."""
    kind = variable.type
    if kind == "Boolean":
        return bool(value)
    if kind in ("Integer", "Enumeration"):
        return int(fmi_value(variable, value))
    if kind == "String":
        return str(value)
    return float(value)


def value_text(variable, value) -> str:
    """:func:`typed_value` as the text of an XML or JSON attribute: ``true``/``false``, the integer,
    the string itself, or the float's shortest exact form."""
    typed = typed_value(variable, value)
    if isinstance(typed, bool):
        return "true" if typed else "false"
    return typed if isinstance(typed, str) else repr(typed)
