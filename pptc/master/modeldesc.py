"""Model descriptions as the master uses them: checked archives, FMI 3.0 types under their FMI 2.0 names.

:func:`load_model_description` gives FMI 3.0 variables the name of their FMI 2.0 counterpart in
``type`` (Float64 -> Real, Int32 -> Integer; Boolean, String, Enumeration as they are), so that
connections between FMI 2.0 and 3.0 FMUs type-check; other FMI 3.0 types (Float32, Int8 ...
UInt64, Binary, Clock) keep their name and are refused where they would be read or written.
"""

from __future__ import annotations

from pathlib import Path

from .archive import check_fmu_archive

__all__ = ["load_model_description", "is_fmi3"]

_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
               "Enumeration": "Enumeration"}
"""FMI 3.0 type -> the FMI 2.0 type name the master uses for it."""


def load_model_description(path: Path):
    """Check the archive (:mod:`pptc.master.archive`) and return its model description.

    FMI 3.0: each variable's ``type`` becomes its FMI 2.0 counterpart's name (see the module's
    docstring)."""
    md = check_fmu_archive(Path(path))
    if md.fmiVersion.startswith("3."):
        for v in md.modelVariables:
            v.type = _FMI3_TYPES.get(v.type, v.type)
    return md


def is_fmi3(md) -> bool:
    """Whether ``md`` describes an FMI 3.0 FMU."""
    return md.fmiVersion.startswith("3.")
