"""Backlash-like hysteresis, eq. (2) of the paper, with its exact update.

The model (paper eq. 2, docs/equations.md, section 2) is

    d aleph/dt = hbar |dv/dt| (iota v - aleph) + Lambda dv/dt

It is rate-independent: aleph depends on the path of v, not on its speed, so
for a monotone move of v from v0 to v1 it has the closed form (docs/equations.md, section 2;
the paper's eq. 4 has a sign error in its first exponent)::

    s  = sign(v1 - v0),  w = aleph - iota v,  c = s (Lambda - iota) / hbar
    w1 = c + (w0 - c) exp(-hbar |v1 - v0|)
    aleph1 = iota v1 + w1

Under a zero-order hold, v moves once per communication point, so aleph jumps
by exactly this formula and then stays constant inside the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["HysteresisParameters", "BacklashHysteresis", "backlash_move", "backlash_rate"]


@dataclass(frozen=True)
class HysteresisParameters:
    """Parameters of the backlash-like hysteresis (paper eq. 2, Table 1).

    Parameters
    ----------
    hbar : float
        Rate of approach to the loop's asymptotes; must be > 0.
    iota : float
        Slope of the asymptotes; must be > Lambda.
    Lambda : float
        Slope right after a reversal is ``2 Lambda - iota`` (Table 1 prints Delta).
    """

    hbar: float = 1.0
    iota: float = 3.1635
    Lambda: float = 0.345

    def __post_init__(self) -> None:
        for name in ("hbar", "iota", "Lambda"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"hysteresis parameter {name} must be a finite number, got {value!r}")
        if not self.hbar > 0:
            raise ValueError(f"hysteresis parameter hbar must be > 0, got {self.hbar}")
        if not self.iota > self.Lambda:
            raise ValueError(
                f"hysteresis parameter iota must be > Lambda, got iota={self.iota}, Lambda={self.Lambda}"
            )


def backlash_rate(v: float, aleph: float, dv_dt: float, p: HysteresisParameters) -> float:
    """Right-hand side of eq. (2): d aleph/dt for the input ``v`` moving at ``dv_dt``.

    Used by the continuous-time reference (the sampled plant uses the exact jump of
    :func:`backlash_move` instead).
    """
    return p.hbar * abs(dv_dt) * (p.iota * v - aleph) + p.Lambda * dv_dt


def backlash_move(v0: float, aleph0: float, v1: float, p: HysteresisParameters) -> float:
    """Return aleph after a monotone move of the input from ``v0`` to ``v1``.

    Exact solution of eq. (2) along the path (docs/equations.md, section 2).

    Parameters
    ----------
    v0, aleph0 : float
        Input and output before the move.
    v1 : float
        Input after the move.
    p : HysteresisParameters

    Returns
    -------
    float
        aleph at the end of the move.

    Examples
    --------
    >>> p = HysteresisParameters()
    >>> backlash_move(0.0, 0.0, 0.0, p)
    0.0
    """
    dv = v1 - v0
    if dv == 0.0:
        return aleph0
    c = math.copysign(1.0, dv) * (p.Lambda - p.iota) / p.hbar
    w0 = aleph0 - p.iota * v0
    w1 = c + (w0 - c) * math.exp(-p.hbar * abs(dv))
    return p.iota * v1 + w1


class BacklashHysteresis:
    """Backlash-like hysteresis with explicit memory (last input, aleph).

    Parameters
    ----------
    hbar, iota, Lambda : float
        See :class:`HysteresisParameters`.
    aleph0 : float
        Initial output aleph(0).
    v0 : float
        Input the memory starts at (default 0).

    Examples
    --------
    >>> h = BacklashHysteresis()
    >>> round(h.move(1.0), 6)
    1.381868
    >>> h.v
    1.0
    """

    __slots__ = ("params", "v", "aleph")

    def __init__(
        self,
        hbar: float = 1.0,
        iota: float = 3.1635,
        Lambda: float = 0.345,
        aleph0: float = 0.0,
        v0: float = 0.0,
    ) -> None:
        self.params = HysteresisParameters(hbar, iota, Lambda)
        for name, value in (("aleph0", aleph0), ("v0", v0)):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"hysteresis parameter {name} must be a finite number, got {value!r}")
        self.v = float(v0)
        self.aleph = float(aleph0)

    def move(self, v1: float) -> float:
        """Move the input to ``v1`` (monotone path) and return the new aleph."""
        self.aleph = backlash_move(self.v, self.aleph, v1, self.params)
        self.v = float(v1)
        return self.aleph

    @property
    def memory(self) -> tuple[float, float]:
        """The internal state ``(last input v, aleph)``."""
        return (self.v, self.aleph)

    @memory.setter
    def memory(self, value: tuple[float, float]) -> None:
        self.v, self.aleph = float(value[0]), float(value[1])

