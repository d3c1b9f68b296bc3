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
So the first candidates are the grid k1 in :data:`OUTER`, k2 = .. = kn in :data:`INNER`, r in
:data:`RATES`. Where none of them holds, a seeded random search follows (:func:`random_candidates`):
every gain and the common rate drawn log-uniformly over :data:`RANDOM_RANGES`, each gain on its own,
since a plant with a stiff link between its states (the flexible joint) needs inner gains that grow
along the chain, which the grid's equal inner gains cannot give. The sampling steps :data:`STEPS` are
tried from the longest until a design holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

__all__ = ["Candidate", "candidates", "random_candidates", "three_digits", "known_design", "OUTER", "INNER", "RATES", "STEPS",
           "RANDOM_RANGES"]

OUTER = (2.0, 10.0, 50.0)
"""The outer gains k1 tried."""

INNER = (20.0, 80.0, 300.0, 1000.0)
"""The inner gains k2 = .. = kn tried."""

RATES = (1.0, 0.01)
"""The adaptation rates r_1 = .. = r_n tried."""

STEPS = (1e-3, 5e-4, 2e-4, 1e-4)
"""The communication steps tried, longest first."""

RANDOM_RANGES = {"k1": (1.0, 100.0), "k2": (10.0, 3000.0), "k_inner": (10.0, 10000.0), "r": (0.01, 10.0)}
"""The random search's ranges, each drawn log-uniformly: k1, k2, each of k3..kn, the common rate r."""


@dataclass(frozen=True)
class Candidate:
    """One design: the gains k1..kn and the common adaptation rate r."""

    k: tuple
    r: float

    def parameters(self, n: int) -> dict:
        """The controller parameters it sets (``k1..kn``, ``r1..rn``)."""
        out = {f"k{i}": self.k[i - 1] for i in range(1, n + 1)}
        out.update({f"r{i}": self.r for i in range(1, n + 1)})
        return out

    def text(self) -> str:
        """The design as the terminal says it: ``k = (2, 80, 80), r = 1``."""
        return "k = (" + ", ".join(f"{k:.4g}" for k in self.k) + f"), r = {self.r:.4g}"


def candidates(n: int) -> list[Candidate]:
    """The grid of :data:`OUTER` x :data:`INNER` x :data:`RATES` for order ``n``, in that order."""
    return [Candidate((k1,) + (k,) * (n - 1), r) for k1 in OUTER for k in INNER for r in RATES]


def three_digits(value: float) -> float:
    """``value`` rounded to 3 significant digits: the designs the searches write, as a user would."""
    return float(f"{value:.3g}")


def random_candidates(n: int, count: int, seed: int) -> list[Candidate]:
    """``count`` designs of order ``n`` drawn log-uniformly over :data:`RANDOM_RANGES` (seeded: the same
    ``seed`` gives the same designs), each gain rounded to 3 significant digits."""
    import numpy as np

    rng = np.random.default_rng([seed, 36])

    def draw(key: str) -> float:
        low, high = RANDOM_RANGES[key]
        return three_digits(math.exp(rng.uniform(math.log(low), math.log(high))))

    out = []
    for _ in range(count):
        gains = [draw("k1")] + ([draw("k2")] if n >= 2 else []) + [draw("k_inner") for _ in range(3, n + 1)]
        out.append(Candidate(tuple(gains), draw("r")))
    return out


def known_design(description, log=print) -> dict:
    """The controller parameters fixed by ``description`` (module docstring): m, the gains, the limits.

    Raises
    ------
    pptc.errors.BuildError
        A gain that is 0 or not finite at the start (key ``g``).
    """
    from ..fmubuild.controller_for import plant_knowledge

    return {"m": 3, **plant_knowledge(description, log)}
