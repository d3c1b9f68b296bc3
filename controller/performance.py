"""Prescribed performance: the funnel omega(t) and the error transformation.

Paper eqs. 10-22, resolved in docs/equations.md, section 3::

    omega(t) = w1 exp(-w3 t) + w2                      (eq. 10)
    e1 = x1 - y_r
    zeta1 = tan((e1/omega - b) / a)                     (eq. 14 inverted)
    Ybar  = 1 / (a omega cos^2((e1/omega - b) / a))

with a = (hi - lo)/pi and b = (hi + lo)/2 for a band lo*omega < e1 < hi*omega.
The paper's R(zeta) = arctan(zeta)/pi gives the symmetric band (-1/2, 1/2),
the default. The asymmetric band of eqs. 11-12 is (-delta, 1) for e1(0) >= 0
and (-1, delta) for e1(0) < 0 (e1(0) = 0 takes the first, as eq. 11 does for
e1(0) > 0: a decision, since the paper leaves it open).

The functions accept a math-like module ``fn`` (``math`` or ``cmath``) so
that the continuous-time oracle can differentiate them by complex step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .checks import positive

__all__ = ["PerformanceFunction", "Band"]


@dataclass(frozen=True)
class PerformanceFunction:
    """omega(t) = w1 exp(-w3 t) + w2 (eq. 10); all three must be > 0.

    Examples
    --------
    >>> PerformanceFunction().omega(0.0)
    0.35
    """

    w1: float = 0.3
    w2: float = 0.05
    w3: float = 0.1

    def __post_init__(self) -> None:
        for name in ("w1", "w2", "w3"):
            positive(name, getattr(self, name))

    def omega(self, t, fn=math):
        """omega(t)."""
        return self.w1 * fn.exp(-self.w3 * t) + self.w2

    def omega_dot(self, t, fn=math):
        """d omega/dt = -w1 w3 exp(-w3 t)."""
        return -self.w1 * self.w3 * fn.exp(-self.w3 * t)


@dataclass(frozen=True)
class Band:
    """The band lo*omega(t) < e1 < hi*omega(t), lo < 0 < hi.

    Examples
    --------
    >>> Band.symmetric()
    Band(lo=-0.5, hi=0.5)
    >>> Band.asymmetric(0.5, e1_0=-0.1)
    Band(lo=-1.0, hi=0.5)
    """

    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not (self.lo < 0.0 < self.hi):
            raise ValueError(f"band must satisfy lo < 0 < hi, got ({self.lo}, {self.hi})")

    @classmethod
    def symmetric(cls) -> "Band":
        """The paper's band (-1/2, 1/2) (docs/equations.md, section 3)."""
        return cls(-0.5, 0.5)

    @classmethod
    def asymmetric(cls, delta: float, e1_0: float) -> "Band":
        """Eqs. 11-12: (-delta, 1) if e1(0) >= 0, (-1, delta) if e1(0) < 0."""
        delta = positive("delta", delta)
        return cls(-float(delta), 1.0) if e1_0 >= 0.0 else cls(-1.0, float(delta))

    @property
    def a(self) -> float:
        """Scale of R(zeta) = a arctan(zeta) + b."""
        return (self.hi - self.lo) / math.pi

    @property
    def b(self) -> float:
        """Offset of R(zeta)."""
        return 0.5 * (self.hi + self.lo)

    def edges(self, omega: float) -> tuple[float, float]:
        """The band's lower and upper edges at funnel width ``omega``."""
        return (self.lo * omega, self.hi * omega)

    def ratio(self, e1: float, omega: float) -> float:
        """|e1| over the edge on e1's side: 1 at the edge, < 1 inside."""
        return e1 / (self.hi * omega) if e1 >= 0.0 else e1 / (self.lo * omega)

    def transform(self, e1, omega, fn=math):
        """Return ``(zeta1, Ybar)`` for e1 strictly inside the band (eq. 14, 20)."""
        a = self.a
        arg = (e1 / omega - self.b) / a
        c = fn.cos(arg)
        return fn.tan(arg), 1.0 / (a * omega * c * c)
