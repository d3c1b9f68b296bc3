"""A closed-loop case: one plant model, hysteresis, initial state and controller settings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from ..controller import ControllerParameters, preset
from ..errors import InputError
from ..plant import BacklashHysteresis, HysteresisParameters, HystereticPlant, PlantDescription, StrictFeedbackModel, make_model

__all__ = ["Case", "CASES", "make_case"]


@dataclass(frozen=True)
class Case:
    """Everything that defines one closed loop, as data.

    Parameters
    ----------
    model : str or PlantDescription
        A paper example (``"example1"``, ``"example2"``: :data:`pptc.plant.EXAMPLES`) or any plant description.
    controller : ControllerParameters
    hysteresis : HysteresisParameters
        The *true* hysteresis of the plant (the controller only knows iota_c).
    x0 : tuple of float, optional
        Initial plant state (zeros by default).
    aleph0, v0 : float
        Initial hysteresis memory.
    disturbance : tuple of float, optional
        Disturbance amplitudes (the model's defaults if omitted); for a paper example only.
    plant_parameters : dict, optional
        Values of a description's ``[parameters]``.
    """

    model: str | PlantDescription
    controller: ControllerParameters
    hysteresis: HysteresisParameters = field(default_factory=HysteresisParameters)
    x0: tuple[float, ...] | None = None
    aleph0: float = 0.0
    v0: float = 0.0
    disturbance: tuple[float, ...] | None = None
    max_substep: float | None = None
    plant_parameters: dict | None = None

    def make_plant(self, t0: float = 0.0) -> HystereticPlant:
        """A fresh plant object at t0."""
        if isinstance(self.model, PlantDescription):
            model = StrictFeedbackModel(self.model, self.plant_parameters)
        else:
            model = make_model(self.model, self.disturbance)
        if model.order != self.controller.order:
            raise InputError(
                f"controller order {self.controller.order} does not match plant {model.name} of order {model.order}"
            )
        h = self.hysteresis
        hyst = BacklashHysteresis(h.hbar, h.iota, h.Lambda, self.aleph0, self.v0)
        x0 = self.x0 if self.x0 is not None or not isinstance(self.model, PlantDescription) else self.model.x0
        return HystereticPlant(model, hyst, x0, t0, self.max_substep)


CASES = ("example1", "example2")


def make_case(name: str, approximator: str = "mtn", **controller_overrides) -> Case:
    """The paper's Example 1 or 2 with the spec's defaults.

    >>> make_case("example2").controller.k
    (2.0, 2.0)
    """
    if name not in CASES:
        raise InputError(f"unknown case {name!r}; known cases: {', '.join(CASES)}")
    return Case(model=name, controller=preset(name, approximator=approximator, **controller_overrides))
