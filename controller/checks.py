"""The parameter rules of the controller, written once.

:class:`~pptc.controller.parameters.ControllerParameters` is the boundary that checks a whole design;
the pieces it is built from (:class:`~pptc.controller.performance.PerformanceFunction`,
:class:`~pptc.controller.performance.Band`, :class:`~pptc.controller.trajectory.SineTrajectory`,
:class:`~pptc.controller.basis.MTNBasis`) can be made on their own too, and apply the same rules
through these functions, so that a rule and its message exist in one place. Each raises
``ValueError`` naming the parameter.
"""

from __future__ import annotations

import math

__all__ = ["number", "finite", "positive", "integer_at_least"]


def number(value) -> bool:
    """A real number (int or float, not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def finite(name: str, value, what: str = "controller parameter") -> float:
    """``value`` as a float; it must be a finite number."""
    if not number(value) or not math.isfinite(value):
        raise ValueError(f"{what} {name} must be a finite number, got {value!r}")
    return float(value)


def positive(name: str, value, what: str = "controller parameter") -> float:
    """``value`` as a float; it must be a finite number > 0."""
    if not number(value) or not math.isfinite(value) or not value > 0:
        raise ValueError(f"{what} {name} must be a finite number > 0, got {value!r}")
    return float(value)


def integer_at_least(name: str, value, low: int, what: str = "controller parameter") -> int:
    """``value``; it must be an integer >= ``low``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{what} {name} must be an integer >= {low}, got {value!r}")
    return value
