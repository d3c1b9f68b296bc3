"""The checks every key of a plant description shares: the error type, numbers, known keys.

A plant description (:mod:`pptc.plant.description`) is checked key by key; every mistake is a
:class:`DescriptionError` of one line, ``file: key: problem``, naming the offending name and the
closest valid one.
"""

from __future__ import annotations

import math

from .expressions import closest

__all__ = ["DescriptionError", "finite", "known", "states_up_to"]


class DescriptionError(ValueError):
    """A mistake in a plant description: ``file: key: problem``."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where + ': ' if where else ''}{problem}")


def finite(source, where, value) -> float:
    """``value`` as a finite float, else a :class:`DescriptionError` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DescriptionError(source, where, f"must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise DescriptionError(source, where, "is too large") from None
    if not math.isfinite(number):
        raise DescriptionError(source, where, f"must be finite, got {value!r}")
    return number


def known(source, where, table: dict, allowed) -> None:
    """Every key of ``table`` is one of ``allowed`` (else: the closest one named)."""
    for key in table:
        if key not in allowed:
            near = closest(str(key), allowed)
            raise DescriptionError(source, f"{where}.{key}" if where else key, "unknown key" +
                                   (f"; did you mean {near!r}?" if near else "") + f" (allowed: {', '.join(allowed)})")


def states_up_to(k: int) -> str:
    """``"x1 only"`` for k = 1, ``"x1..xk only"`` otherwise: the states row k of eq. (1) may use."""
    return "x1 only" if k == 1 else f"x1..x{k} only"
