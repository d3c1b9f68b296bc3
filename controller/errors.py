"""Exceptions of the controller: a bound violation is a status, not a crash."""

from __future__ import annotations

__all__ = ["BoundViolation", "InitialErrorOutsideBand"]


class BoundViolation(Exception):
    """|e1| reached ``fraction`` of the band edge at a communication point.

    Past the edge tan() of the error transformation (eq. 14) wraps and the
    loop diverges, so the controller stops here instead (docs/equations.md, section 6).

    Attributes
    ----------
    t : float
        Time of the violating sample.
    e1 : float
        Tracking error at ``t``.
    edge : float
        Band edge on the side of ``e1`` (omega/2 for the symmetric band).
    ratio : float
        ``|e1| / |edge|``, >= ``fraction``.
    fraction : float
        The detection threshold.
    """

    def __init__(self, t: float, e1: float, edge: float, ratio: float, fraction: float) -> None:
        self.t, self.e1, self.edge, self.ratio, self.fraction = t, e1, edge, ratio, fraction
        super().__init__(
            f"prescribed performance bound violated at t = {t:.9g} s: e1 = {e1:.6g}, band edge = {edge:.6g}, "
            f"|e1|/edge = {ratio:.6g} >= {fraction:g}"
        )


class InitialErrorOutsideBand(ValueError):
    """e1(0) is not strictly inside the band: the controller refuses to start."""

    def __init__(self, t: float, e1: float, lower: float, upper: float) -> None:
        self.t, self.e1, self.lower, self.upper = t, e1, lower, upper
        super().__init__(
            f"initial tracking error e1({t:g}) = {e1:.6g} lies outside the prescribed band "
            f"({lower:.6g}, {upper:.6g}); choose w1, w2 (omega(0) = w1 + w2) or the initial state so that it lies inside"
        )
