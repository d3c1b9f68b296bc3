"""``pptc inspect``: every variable of an FMI 2.0 or 3.0 FMU, as a table or as JSON.

Works on any FMU (only its ``modelDescription.xml`` is read, nothing is
loaded or run), on a built-in FMU name (built if needed) and on a plant
description file (its FMU built if needed).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError

__all__ = ["resolve_fmu", "describe_fmu", "format_table"]

COLUMNS = ("name", "causality", "variability", "type", "start", "unit", "description")


def resolve_fmu(target: str, log=print) -> Path:
    """The ``.fmu`` file for ``target``: a path, a built-in FMU name or a plant description.

    Raises
    ------
    pptc.errors.InputError
        Not a file, a built-in name or a valid plant description (one line).
    """
    from ..fmubuild import BUILTIN_NAMES, build_builtin, build_description

    if target in BUILTIN_NAMES:
        return build_builtin(target, log=log, same_tool=False)
    path = Path(target)
    if path.suffix == ".toml":
        return build_description(path, log=log, same_tool=False)
    if not path.exists():
        from ..names import hint

        raise InputError(f"no such file and no built-in FMU of that name"
                         f"{hint(target, BUILTIN_NAMES, '; built-in FMUs: ' + ', '.join(BUILTIN_NAMES))}", target)
    if not path.is_file():
        raise InputError("is not a file", target)
    return path


def describe_fmu(target: str, log=print) -> dict:
    """``{"fmu", "fmiVersion", "modelName", "description", "variables": [...]}`` for ``target``.

    Raises
    ------
    pptc.errors.InputError
        If ``target`` cannot be resolved, is not FMI 2.0 or 3.0 (:func:`pptc.master.archive.check_fmi_version`,
        shared with ``pptc run``) or its model description cannot be read.
    """
    from fmpy import read_model_description

    from ..master.archive import check_fmi_version

    path = resolve_fmu(target, log)
    check_fmi_version(path)         # the check pptc run makes: "FMI version 1.0 is not supported"
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:   # noqa: BLE001 - fmpy raises many kinds on a malformed description
        raise InputError(f"not a readable FMU ({type(exc).__name__}: {exc})", path) from None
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
