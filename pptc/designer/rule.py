"""The rule of a starting design (docs/design.md): what is fixed by the plant, what is searched.

Fixed by what the engineer knows of the plant (:func:`known_design`): the controller of the plant's
order; its known input gains ``g1..gn`` (the description's gains at the start, as
``pptc build --controller-for`` takes them); ``limits_known`` with the description's actuator limits
when it has any; m = 3, sigma_i = 0.1; the funnel and the reference as given with ``--set`` (else
the controller's defaults).

Searched (:func:`candidates`): with the gains divided out, every step of the chain is an
integrator the networks correct, and the measured designs that hold (docs/design.md) share one
shape: a slow outer gain k1 (the funnel's transformed error already grows fast near the edge)
and equal, faster inner gains k2..kn; the adaptation rate r_i either the paper's 1 or a slow 0.01.
So the candidates are the grid k1 in :data:`OUTER`, k2 = .. = kn in :data:`INNER`, r in
:data:`RATES`, and the sampling steps :data:`STEPS` are tried from the longest until one holds.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Candidate", "candidates", "known_design", "OUTER", "INNER", "RATES", "STEPS"]

OUTER = (2.0, 10.0, 50.0)
"""The outer gains k1 tried."""

INNER = (20.0, 80.0, 300.0, 1000.0)
"""The inner gains k2 = .. = kn tried."""

RATES = (1.0, 0.01)
"""The adaptation rates r_1 = .. = r_n tried."""

STEPS = (1e-3, 5e-4, 2e-4, 1e-4)
"""The communication steps tried, longest first."""


@dataclass(frozen=True)
class Candidate:
    """One design of the grid: outer gain, inner gain, adaptation rate."""

    k1: float
    k_inner: float
    r: float

    def parameters(self, n: int) -> dict:
        """The controller parameters it sets (``k1..kn``, ``r1..rn``)."""
        out = {"k1": self.k1, **{f"k{i}": self.k_inner for i in range(2, n + 1)}}
        out.update({f"r{i}": self.r for i in range(1, n + 1)})
        return out


def candidates() -> list[Candidate]:
    """The grid of :data:`OUTER` x :data:`INNER` x :data:`RATES`, in that order."""
    return [Candidate(k1, k, r) for k1 in OUTER for k in INNER for r in RATES]


def known_design(description, log=print) -> dict:
    """The controller parameters fixed by ``description`` (module docstring): m, the gains, the limits.

    Raises
    ------
    pptc.errors.BuildError
        A gain that is 0 or not finite at the start (key ``g``).
    """
    from ..fmubuild.controller_for import plant_knowledge

    return {"m": 3, **plant_knowledge(description, log)}
