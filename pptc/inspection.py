"""``pptc inspect``: every variable of an FMI 2.0 FMU, as a table or as JSON.

Works on any FMI 2.0 FMU (only its ``modelDescription.xml`` is read, nothing is
loaded or run), on a built-in FMU name (built if needed) and on a plant
description file (its FMU built if needed).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

__all__ = ["InspectError", "resolve_fmu", "describe_fmu", "format_table"]

COLUMNS = ("name", "causality", "variability", "type", "start", "unit", "description")


class InspectError(ValueError):
    """The argument is not an FMU, a built-in name or a plant description; one line."""


def resolve_fmu(target: str, log=print) -> Path:
    """The ``.fmu`` file for ``target``: a path, a built-in FMU name or a plant description."""
    from plant import DescriptionError

    from .build import VARIANTS, build_all, build_description, default_fmu_dir, fmu_path

    builtin = [v.name for v in VARIANTS]
    if target in builtin:
        build_all(default_fmu_dir(), names=[target], log=log)
        return fmu_path(target)
    path = Path(target)
    if path.suffix == ".toml":
        try:
            return build_description(path, default_fmu_dir(), log=log)
        except DescriptionError as exc:
            raise InspectError(str(exc)) from None
    if not path.exists():
        from .master.names import hint

        raise InspectError(f"{target}: no such file and no built-in FMU of that name"
                           f"{hint(target, builtin, '; built-in FMUs: ' + ', '.join(builtin))}")
    if not path.is_file():
        raise InspectError(f"{target}: is not a file")
    return path


def describe_fmu(target: str, log=print) -> dict:
    """``{"fmu", "fmiVersion", "modelName", "description", "variables": [...]}`` for ``target``.

    Raises
    ------
    InspectError
        If ``target`` cannot be resolved or its model description cannot be read.
    """
    from fmpy import read_model_description

    path = resolve_fmu(target, log)
    try:
        md = read_model_description(str(path), validate=False)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError, SyntaxError) as exc:
        raise InspectError(f"{path}: not a readable FMU ({type(exc).__name__}: {exc})") from None
    except Exception as exc:   # noqa: BLE001 - fmpy raises many kinds on a malformed description
        raise InspectError(f"{path}: not a readable FMU ({type(exc).__name__}: {exc})") from None
    variables = []
    for v in md.modelVariables:
        variables.append({
            "name": v.name, "valueReference": v.valueReference, "causality": v.causality,
            "variability": v.variability, "initial": v.initial, "type": v.type,
            "start": v.start, "unit": getattr(v, "unit", None) or (v.declaredType.unit if v.declaredType
                                                                     is not None and hasattr(v.declaredType, "unit")
                                                                     else None),
            "description": v.description,
        })
    return {"fmu": str(path), "fmiVersion": md.fmiVersion, "modelName": md.modelName,
            "description": md.description, "variables": variables}


def format_table(info: dict, causality: str | None = None) -> str:
    """A plain-text table of :func:`describe_fmu`'s variables, optionally of one causality."""
    rows = [[str(v[c]) if v[c] is not None else "" for c in COLUMNS] for v in info["variables"]
            if causality is None or v["causality"] == causality]
    widths = [max([len(c)] + [len(r[i]) for r in rows]) for i, c in enumerate(COLUMNS[:-1])]
    lines = [f"{info['modelName']} (FMI {info['fmiVersion']}): {info['description'] or ''}".rstrip(),
             f"{info['fmu']}", ""]
    header = "  ".join(c.ljust(w) for c, w in zip(COLUMNS[:-1], widths)) + "  " + COLUMNS[-1]
    lines += [header, "-" * len(header)]
    lines += ["  ".join(r[i].ljust(w) for i, w in enumerate(widths)) + "  " + r[-1] for r in rows]
    lines.append(f"({len(rows)} variables)")
    return "\n".join(lines)
