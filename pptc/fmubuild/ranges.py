"""The ranges the project's models give their parameters, declared as ``min``/``max`` in the
modelDescription of the FMUs they are built into.

Neither pythonfmu 0.7.0 (``Real``, ``Integer``: ``start`` only) nor pythonfmu3 0.3.4 (``Float64``,
``Int32``: ``start``, ``unit``) lets a variable declare ``min`` or ``max``, so the build writes them
into the model description itself (:func:`declare_ranges`, a build step in the source hash). A host
can then refuse a value before it runs anything: ``pptc sweep`` refuses a study value outside a
parameter's range before any point runs, ``pptc run`` a scenario's (:mod:`pptc.master.validation`).

FMI's ``min`` and ``max`` are inclusive. A parameter that must be > 0 (a gain, a rate, w2) declares
``min`` = 5e-324, the smallest positive double: for doubles, ``x >= 5e-324`` is ``x > 0``. Ranges
that relate two parameters (``iota > Lambda``) cannot be declared; the model still refuses them at
initialization, as it refuses everything here.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["RANGES", "POSITIVE", "declare_ranges", "range_of"]

POSITIVE = 5e-324
"""The smallest positive double: ``min`` of a parameter that must be > 0."""

RANGES: dict = {
    "controller": ((r"k\d+|r\d+|sigma\d+|w[123]|iota_c|delta|rbf_half_width\d+", POSITIVE, None),
                   (r"m", 1, None), (r"rbf_centres\d+", 2, None), (r"approximator|band", 0, 1),
                   (r"violation_fraction", POSITIVE, 1.0), (r"v_rate_max", 0.0, None)),
    "plant": ((r"hbar|max_substep|v_rate_max", POSITIVE, None),),
    "reference": ((r"wn|zeta", 0.0, None), (r"max_substep", POSITIVE, None), (r"signal", 0, 4)),
}
"""Model package -> (parameter name pattern, min, max) as the model checks them (``controller/
parameters.py``, ``plant/hysteresis.py``, ``plant/integrate.py``, ``reference/prefilter.py``)."""


def range_of(package: str, name: str):
    """``(min, max)`` of parameter ``name`` of a ``package`` FMU (either None), or None if it has none."""
    for pattern, low, high in RANGES.get(package, ()):
        if re.fullmatch(pattern, name):
            return low, high
    return None


def _text(value) -> str:
    return repr(float(value)) if isinstance(value, float) else str(int(value))


def declare_ranges(fmu: Path, package: str) -> bool:
    """Write ``min``/``max`` into the modelDescription of the built FMU ``fmu`` (of model
    ``package``) for every parameter :data:`RANGES` gives one (FMI 2.0: on its ``Real`` or ``Integer``
    element; FMI 3.0: on its ``Float64`` or ``Int32``). Returns whether the FMU was rewritten."""
    from xml.etree import ElementTree as ET

    from .unload_hook import rewrite_members

    def declare(member: str, data: bytes):
        if member != "modelDescription.xml":
            return data
        root, changed = ET.fromstring(data), False
        for node in root.iter():
            name = node.get("name")
            found = range_of(package, name) if name and node.get("causality") == "parameter" else None
            if found is None:
                continue
            holder = node if node.tag in ("Float64", "Int32") else next(
                (child for child in node if child.tag in ("Real", "Integer")), None)
            if holder is None:
                continue
            for attr, value in zip(("min", "max"), found):
                if value is not None:
                    holder.set(attr, _text(value))
                    changed = True
        return ET.tostring(root, encoding="utf-8", xml_declaration=True) if changed else data
    return rewrite_members(fmu, declare)
