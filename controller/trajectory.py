"""The desired trajectory y_r(t) = A sin(w t + phi) + offset (paper eqs. 81-82)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .checks import finite

__all__ = ["SineTrajectory"]


@dataclass(frozen=True)
class SineTrajectory:
    """y_r(t) = amplitude sin(frequency t + phase) + offset.

    Example 1 uses 0.35 sin t, Example 2 0.4 sin t. ``frequency`` is angular (rad/s).
    """

    amplitude: float = 0.35
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency", "phase", "offset"):
            finite(name, getattr(self, name), "reference parameter")

    def __call__(self, t, fn=math):
        return self.amplitude * fn.sin(self.frequency * t + self.phase) + self.offset
