"""Actuator limits on the command v, applied before the hysteresis (eq. 2): range and rate.

A description may give ``v_min``, ``v_max`` and ``v_rate_max`` (each optional; a key not given is
no limit of that kind). At each communication point t_k the value applied to the hysteresis is::

    u_k = clip(v(t_k), a_{k-1} - v_rate_max (t_k - t_{k-1}), a_{k-1} + v_rate_max (t_k - t_{k-1}))
    a_k = clip(u_k, v_min, v_max)

with a_{k-1} the value applied at the previous point t_{k-1}; at the first point only the range
applies (a_0 = clip(v(t_0), v_min, v_max)). The limiter's memory (a_{k-1}, t_{k-1}) is explicit
state (:attr:`ActuatorLimiter.memory`), saved and restored with the plant's. t_k is the plant's
own time at the point (:class:`pptc.plant.HystereticPlant`: the start, then ``t + h`` of the step
before), for the preview (the FMU's output ``v_applied``) and the move alike, so the value
shown is the value applied.
"""

from __future__ import annotations

import math

__all__ = ["LIMIT_KEYS", "ActuatorLimiter", "check_limits"]

LIMIT_KEYS = ("v_min", "v_max", "v_rate_max")
"""The description keys (and FMU parameters) of the actuator limits."""


def check_limits(limits: dict) -> None:
    """``limits`` (some of :data:`LIMIT_KEYS` -> value) are finite, v_min < v_max, v_rate_max > 0.

    Raises
    ------
    ValueError
        One line naming the parameter.
    """
    for key, value in limits.items():
        if key not in LIMIT_KEYS:
            raise ValueError(f"unknown actuator limit {key!r} (known: {', '.join(LIMIT_KEYS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"actuator limit {key} must be a finite number, got {value!r}")
    if "v_min" in limits and "v_max" in limits and not limits["v_min"] < limits["v_max"]:
        raise ValueError(f"actuator limit v_max must be > v_min, got v_min = {limits['v_min']}, "
                         f"v_max = {limits['v_max']}")
    if "v_rate_max" in limits and not limits["v_rate_max"] > 0:
        raise ValueError(f"actuator limit v_rate_max must be > 0, got {limits['v_rate_max']}")


class ActuatorLimiter:
    """Range and rate limits on v at the communication points (module docstring).

    Parameters
    ----------
    v_min, v_max : float, optional
        Range of the applied value (None: unbounded on that side).
    v_rate_max : float, optional
        Largest rate of change of the applied value between two points, per second (None: none).

    Raises
    ------
    ValueError
        As :func:`check_limits`.
    """

    def __init__(self, v_min: float | None = None, v_max: float | None = None,
                 v_rate_max: float | None = None) -> None:
        given = {k: v for k, v in (("v_min", v_min), ("v_max", v_max), ("v_rate_max", v_rate_max)) if v is not None}
        check_limits(given)
        self.v_min, self.v_max, self.v_rate_max = v_min, v_max, v_rate_max
        self.memory: tuple[float, float] | None = None
        """``(a_{k-1}, t_{k-1})``, the value applied at the previous point and its time; None before
        the first point."""

    def preview(self, v: float, t: float) -> float:
        """The value that applying ``v`` at time ``t`` would give, without committing it."""
        if self.v_rate_max is not None and self.memory is not None:
            previous, t_previous = self.memory
            room = self.v_rate_max * (t - t_previous)
            v = min(max(v, previous - room), previous + room)
        if self.v_min is not None:
            v = max(v, self.v_min)
        if self.v_max is not None:
            v = min(v, self.v_max)
        return v

    def apply(self, v: float, t: float) -> float:
        """Apply ``v`` at time ``t``: the limited value, remembered with ``t``."""
        applied = self.preview(v, t)
        self.memory = (applied, float(t))
        return applied
