"""Strict-feedback plant models (paper eq. 1) and the paper's two examples.

A model of order n is the vector field, with aleph the hysteresis output::

    x_i' = x_{i+1} + f_i(x_1..x_i) + tau_i(t)      i = 1..n-1
    x_n' = aleph  + f_n(x)         + tau_n(t)
    y    = x_1

with disturbances ``tau_i(t) = d_i sin(t)`` (amplitudes ``d`` are parameters).

To add a plant, subclass :class:`StrictFeedbackModel`, set ``order``,
``default_disturbance`` and ``name``, implement :meth:`drift` (the f_i), and
add the class to :data:`MODELS`. Nothing in the integrator changes.
"""

from __future__ import annotations

import math
from typing import Sequence

__all__ = [
    "StrictFeedbackModel",
    "Example1Model",
    "DuffingHolmesModel",
    "MODELS",
    "make_model",
]


class StrictFeedbackModel:
    """Base class for a strict-feedback plant of order ``n`` (paper eq. 1).

    Parameters
    ----------
    disturbance : sequence of float, optional
        Amplitudes d_1..d_n of ``tau_i(t) = d_i sin(t)``; the model's
        ``default_disturbance`` if omitted.

    Notes
    -----
    All methods take and return plain Python floats and lists: the plant is
    advanced tens of thousands of times per run and numpy's per-call cost
    would dominate for n <= 3.
    """

    name: str = ""
    title: str = ""
    order: int = 0
    default_disturbance: tuple[float, ...] = ()
    max_substep: float = 1e-3
    """Longest RK4 substep (s) that keeps the step error under 1e-9 (see plant.integrate)."""

    def __init__(self, disturbance: Sequence[float] | None = None) -> None:
        d = self.default_disturbance if disturbance is None else tuple(disturbance)
        if len(d) != self.order:
            raise ValueError(
                f"parameter disturbance must have {self.order} amplitudes for {self.name}, got {len(d)}"
            )
        for i, di in enumerate(d, start=1):
            if not isinstance(di, (int, float)) or not math.isfinite(di):
                raise ValueError(f"parameter disturbance[{i}] (d{i}) must be a finite number, got {di!r}")
        self.disturbance = tuple(float(di) for di in d)

    def drift(self, x: Sequence[float]) -> list[float]:
        """The known-structure nonlinearities f_1(x)..f_n(x) of eq. (1)."""
        raise NotImplementedError

    def rhs(self, t: float, x: Sequence[float], aleph: float) -> list[float]:
        """dx/dt of eq. (1) for hysteresis output ``aleph``."""
        f = self.drift(x)
        st = math.sin(t)
        d = self.disturbance
        n = self.order
        dx = [x[i + 1] + f[i] + d[i] * st for i in range(n - 1)]
        dx.append(aleph + f[n - 1] + d[n - 1] * st)
        return dx


class Example1Model(StrictFeedbackModel):
    """Example 1 of the paper (eq. 81): third order.

    f1 = -1.5 x1, f2 = -x1, f3 = -50 x3; tau = (0.7, 0.04, 0.1) sin t.
    """

    name = "example1"
    title = "Example 1 of the paper (eq. 81), third order"
    order = 3
    default_disturbance = (0.7, 0.04, 0.1)
    max_substep = 2.5e-4  # the -50 x3 mode: 4 substeps per 1 ms step

    def drift(self, x: Sequence[float]) -> list[float]:
        return [-1.5 * x[0], -x[0], -50.0 * x[2]]

    def rhs(self, t: float, x: Sequence[float], aleph: float) -> list[float]:
        # Unrolled form of StrictFeedbackModel.rhs (same equations), for speed.
        st = math.sin(t)
        d1, d2, d3 = self.disturbance
        x1, x2, x3 = x
        return [x2 - 1.5 * x1 + d1 * st, x3 - x1 + d2 * st, aleph - 50.0 * x3 + d3 * st]


class DuffingHolmesModel(StrictFeedbackModel):
    """Example 2 of the paper (eq. 82): the Duffing-Holmes oscillator, second order.

    f1 = 0, f2 = -2 x1 - x2 - x1^3; tau = (0.4, 0.01) sin t.
    """

    name = "example2"
    title = "Duffing-Holmes oscillator, Example 2 of the paper (eq. 82), second order"
    order = 2
    default_disturbance = (0.4, 0.01)

    def drift(self, x: Sequence[float]) -> list[float]:
        x1, x2 = x
        return [0.0, -2.0 * x1 - x2 - x1 * x1 * x1]

    def rhs(self, t: float, x: Sequence[float], aleph: float) -> list[float]:
        st = math.sin(t)
        d1, d2 = self.disturbance
        x1, x2 = x
        return [x2 + d1 * st, aleph - 2.0 * x1 - x2 - x1 * x1 * x1 + d2 * st]


MODELS: dict[str, type[StrictFeedbackModel]] = {
    Example1Model.name: Example1Model,
    DuffingHolmesModel.name: DuffingHolmesModel,
}
"""Registered plant models by name."""


def make_model(name: str, disturbance: Sequence[float] | None = None) -> StrictFeedbackModel:
    """Instantiate a registered model by name.

    Raises
    ------
    ValueError
        If ``name`` is not in :data:`MODELS` (the message lists the known names).
    """
    try:
        cls = MODELS[name]
    except KeyError:
        known = ", ".join(sorted(MODELS))
        raise ValueError(f"unknown plant model {name!r}; known models: {known}") from None
    return cls(disturbance)
