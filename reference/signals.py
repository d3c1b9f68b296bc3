"""The raw reference signals r(t): sine, step, square, ramp and table.

Each signal is a small frozen object with ``value(t)`` (r(t); right-continuous at a
jump), ``left(t)`` (the left limit r(t-), which the prefilter's RK4 uses at the end of a
substep, so that a jump on a substep boundary is integrated exactly) and ``derivative(t)``
(the right-hand derivative dr/dt, 0 across a jump: what the FMU reports as ``yr_dot`` when
there is no prefilter). Plain Python floats, no numpy.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

__all__ = ["Sine", "Step", "Square", "Ramp", "Table", "SIGNALS", "make_signal"]

TWO_PI = 2.0 * math.pi


def _check_finite(owner: str, **values) -> None:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{owner} parameter {name} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class Sine:
    """r(t) = amplitude sin(frequency t + phase) + offset.

    Parameters
    ----------
    amplitude : float
        Amplitude A.
    frequency : float
        Angular frequency w in rad/s.
    phase : float
        Phase phi in rad.
    offset : float
        Constant added to the sine.
    """

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("sine", amplitude=self.amplitude, frequency=self.frequency, phase=self.phase,
                      offset=self.offset)

    def value(self, t: float) -> float:
        """r(t)."""
        return self.amplitude * math.sin(self.frequency * t + self.phase) + self.offset

    left = value   # continuous

    def derivative(self, t: float) -> float:
        """dr/dt = A w cos(w t + phi)."""
        return self.amplitude * self.frequency * math.cos(self.frequency * t + self.phase)


@dataclass(frozen=True)
class Step:
    """r(t) = offset for t < step_time, offset + amplitude for t >= step_time.

    Parameters
    ----------
    amplitude : float
        Height of the step.
    step_time : float
        Time of the step in s; r(step_time) is already the upper value.
    offset : float
        Value before the step.
    """

    amplitude: float = 1.0
    step_time: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("step", amplitude=self.amplitude, step_time=self.step_time, offset=self.offset)

    def value(self, t: float) -> float:
        """r(t)."""
        return self.offset + self.amplitude if t >= self.step_time else self.offset

    def left(self, t: float) -> float:
        """r(t-): the lower value up to and including ``step_time``."""
        return self.offset + self.amplitude if t > self.step_time else self.offset

    def derivative(self, t: float) -> float:
        """0 (the jump has no derivative)."""
        return 0.0


@dataclass(frozen=True)
class Square:
    """r(t) = offset + amplitude s(t), s = +1 on the first half of each period, -1 on the second.

    With p(t) = (frequency t + phase) / (2 pi), s(t) = +1 if p - floor(p) < 1/2, else -1: the
    sign of sin(frequency t + phase), taken as +1 at its upward zero crossings and -1 at its
    downward ones (including phase = pi at t = 0, exactly). Jumps at every half period pi/w.

    Parameters
    ----------
    amplitude : float
        Amplitude A (the wave goes from offset - A to offset + A).
    frequency : float
        Angular frequency w in rad/s (period 2 pi / w).
    phase : float
        Phase phi in rad; phi = pi starts the wave on its lower level.
    offset : float
        Mean value.
    """

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("square", amplitude=self.amplitude, frequency=self.frequency, phase=self.phase,
                      offset=self.offset)

    def value(self, t: float) -> float:
        """r(t)."""
        p = (self.frequency * t + self.phase) / TWO_PI
        return self.offset + (self.amplitude if p - math.floor(p) < 0.5 else -self.amplitude)

    def left(self, t: float) -> float:
        """r(t-): +A on (0, 1/2] of each period in p, -A elsewhere."""
        p = (self.frequency * t + self.phase) / TWO_PI
        return self.offset + (self.amplitude if 0.0 < p - math.floor(p) <= 0.5 else -self.amplitude)

    def derivative(self, t: float) -> float:
        """0 (constant between the jumps)."""
        return 0.0


@dataclass(frozen=True)
class Ramp:
    """r(t) = offset + slope max(0, t - start_time).

    Parameters
    ----------
    slope : float
        Rate of rise after ``start_time`` (per s).
    start_time : float
        Time in s where the ramp leaves ``offset``.
    offset : float
        Value up to ``start_time``.
    """

    slope: float = 1.0
    start_time: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("ramp", slope=self.slope, start_time=self.start_time, offset=self.offset)

    def value(self, t: float) -> float:
        """r(t)."""
        return self.offset + self.slope * (t - self.start_time) if t > self.start_time else self.offset

    left = value   # continuous

    def derivative(self, t: float) -> float:
        """Right-hand derivative: ``slope`` from ``start_time`` on, 0 before."""
        return self.slope if t >= self.start_time else 0.0


class Table:
    """Linear interpolation in (times, values), held constant before the first and after the last point.

    Parameters
    ----------
    times : sequence of float
        Strictly increasing, finite, at least 2 points.
    values : sequence of float
        Finite, as many as ``times``.

    Raises
    ------
    ValueError
        One line naming the first offending point (0-based index).
    """

    __slots__ = ("times", "values")

    def __init__(self, times, values) -> None:
        times, values = [float(t) for t in times], [float(v) for v in values]
        if len(times) != len(values):
            raise ValueError(f"table has {len(times)} times but {len(values)} values")
        if len(times) < 2:
            raise ValueError(f"table needs at least 2 points, got {len(times)}")
        for i, (t, v) in enumerate(zip(times, values)):
            if not (math.isfinite(t) and math.isfinite(v)):
                raise ValueError(f"table point {i}: time {t!r} and value {v!r} must be finite")
            if i and not t > times[i - 1]:
                raise ValueError(f"table point {i}: time {t!r} is not greater than the previous time "
                                 f"{times[i - 1]!r} (times must be strictly increasing)")
        self.times, self.values = tuple(times), tuple(values)

    def __eq__(self, other) -> bool:
        return isinstance(other, Table) and (self.times, self.values) == (other.times, other.values)

    def __repr__(self) -> str:
        return f"Table({len(self.times)} points, {self.times[0]!r}..{self.times[-1]!r} s)"

    def _segment(self, t: float) -> int:
        """Index i of the segment [times[i], times[i+1]) holding t (t inside the table)."""
        return bisect.bisect_right(self.times, t) - 1

    def value(self, t: float) -> float:
        """r(t): linear between the points, the first/last value outside."""
        ts, vs = self.times, self.values
        if t <= ts[0]:
            return vs[0]
        if t >= ts[-1]:
            return vs[-1]
        i = self._segment(t)
        t0, t1 = ts[i], ts[i + 1]
        if t == t0:
            return vs[i]
        return vs[i] + (vs[i + 1] - vs[i]) * ((t - t0) / (t1 - t0))

    left = value   # continuous

    def derivative(self, t: float) -> float:
        """Right-hand derivative: the slope of the segment starting at or before t, 0 outside."""
        ts, vs = self.times, self.values
        if t < ts[0] or t >= ts[-1]:
            return 0.0
        i = self._segment(t)
        return (vs[i + 1] - vs[i]) / (ts[i + 1] - ts[i])


SIGNALS = ("sine", "step", "square", "ramp", "table")
"""Signal kinds by index: the FMU parameter ``signal`` is the position in this tuple."""


def make_signal(kind: str, amplitude: float = 1.0, frequency: float = 1.0, phase: float = 0.0,
                offset: float = 0.0, step_time: float = 1.0, start_time: float = 0.0, slope: float = 1.0,
                table: Table | None = None):
    """The signal of kind ``kind`` (one of :data:`SIGNALS`) from the parameters it uses.

    Parameters
    ----------
    kind : str
        ``"sine"``, ``"step"``, ``"square"``, ``"ramp"`` or ``"table"``.
    amplitude, frequency, phase, offset : float
        Sine and square: all four; step: ``amplitude``, ``offset``; ramp: ``offset``.
    step_time : float
        Step only.
    start_time, slope : float
        Ramp only.
    table : Table, optional
        Required for ``"table"``.

    Returns
    -------
    Sine, Step, Square, Ramp or Table
    """
    if kind == "sine":
        return Sine(amplitude, frequency, phase, offset)
    if kind == "step":
        return Step(amplitude, step_time, offset)
    if kind == "square":
        return Square(amplitude, frequency, phase, offset)
    if kind == "ramp":
        return Ramp(slope, start_time, offset)
    if kind == "table":
        if table is None:
            raise ValueError("signal table needs a table (build the FMU with pptc build --reference-table)")
        return table
    raise ValueError(f"unknown signal {kind!r}; one of {', '.join(SIGNALS)}")
