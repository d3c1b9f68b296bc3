"""Units of a plant description: the optional ``[units]`` table.

Keys: ``x1``..``xn``, ``v``, ``aleph``, ``y`` and the ``[parameters]`` names; values: unit strings
such as ``"rad"``, ``"rad/s"``, ``"N.m"`` (non-empty, printable, no surrounding blanks, at most
:data:`MAX_UNIT_LENGTH` characters). The strings are names, not parsed: the plant FMU writes each
distinct one as a ``<Unit name=...>`` of its model description. A variable without a unit keeps
the FMU's default (``"1"``). The other FMU variables follow (:func:`variable_units`): ``y`` has
x1's unit (and ``y`` and ``x1`` must agree if both are given), ``x<i>_0`` x_i's, ``v0``,
``v_applied``, ``v_min`` and ``v_max`` v's, ``aleph0`` aleph's, ``v_rate_max`` v's per second.
"""

from __future__ import annotations

from .fields import DescriptionError, known

__all__ = ["MAX_UNIT_LENGTH", "unit_keys", "check_units", "variable_units"]

MAX_UNIT_LENGTH = 64
"""Longest unit string accepted."""


def unit_keys(order: int, parameters) -> list[str]:
    """The keys a ``[units]`` table may have, for a plant of ``order`` with these parameters."""
    return [f"x{i}" for i in range(1, order + 1)] + ["v", "aleph", "y"] + list(parameters)


def check_units(source, table, order: int, parameters) -> dict:
    """The ``[units]`` table, checked: unknown keys name the closest valid one, each value a unit string.

    Raises
    ------
    DescriptionError
    """
    if not isinstance(table, dict):
        raise DescriptionError(source, "units", 'must be a table of name = "unit"')
    known(source, "units", table, unit_keys(order, parameters))
    for key, unit in table.items():
        if (not isinstance(unit, str) or not unit or len(unit) > MAX_UNIT_LENGTH or not unit.isprintable()
                or unit.strip() != unit):
            raise DescriptionError(source, f"units.{key}", f"must be a unit string (non-empty, printable, no "
                                                           f"surrounding blanks, at most {MAX_UNIT_LENGTH} "
                                                           f"characters), got {unit!r}")
    if "x1" in table and "y" in table and table["x1"] != table["y"]:
        raise DescriptionError(source, "units.y", f"y = x1, so its unit is x1's ({table['x1']!r}), got "
                                                  f"{table['y']!r}")
    return dict(table)


def variable_units(units: dict, order: int) -> dict:
    """Unit of every plant FMU variable that has one from ``units`` (a checked table)."""
    out = dict(units)
    if "y" in units and "x1" not in units:
        out["x1"] = units["y"]
    if "x1" in out:
        out["y"] = out["x1"]
    for i in range(1, order + 1):
        if f"x{i}" in out:
            out[f"x{i}_0"] = out[f"x{i}"]
    if "aleph" in out:
        out["aleph0"] = out["aleph"]
    if "v" in out:
        for name in ("v0", "v_applied", "v_min", "v_max"):
            out[name] = out["v"]
        out["v_rate_max"] = f"{out['v']}/s"
    return out
