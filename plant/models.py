"""Strict-feedback plant models (paper eq. 1) built from plant descriptions.

A model of order n is the vector field, with aleph the hysteresis output::

    x_i' = f_i(x_1..x_i) + g_i(t, x_1..x_i) x_{i+1} + tau_i(t)      i = 1..n-1
    x_n' = f_n(x)        + g_n(t, x) aleph           + tau_n(t)
    y    = x_1

with the input gains g_i = 1 (the paper's eq. 1) unless the description gives ``g``.

Every model, the paper's two included, comes from a description
(:mod:`pptc.plant.description`): the paper's plants are the files ``example1.toml`` and
``example2.toml`` in ``plant/examples/``. There is no hand-written model class.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from .description import PlantDescription, load_description

__all__ = ["StrictFeedbackModel", "EXAMPLES", "EXAMPLES_DIR", "example_description", "make_model"]

EXAMPLES_DIR = Path(__file__).with_name("examples")
"""Where the paper's plant descriptions live."""

EXAMPLES = ("example1", "example2")
"""The shipped plant descriptions by short name (the paper's eqs. 81 and 82)."""


class StrictFeedbackModel:
    """The vector field of eq. (1) for one description and one set of parameter values.

    Parameters
    ----------
    description : PlantDescription
    parameters : dict, optional
        Values of the description's ``[parameters]`` (its defaults otherwise).

    Notes
    -----
    :meth:`rhs` takes and returns plain Python floats and lists: the plant is advanced
    tens of thousands of times per run and numpy's per-call cost would dominate for
    small n. It is generated code (:mod:`pptc.plant.codegen`).
    """

    def __init__(self, description: PlantDescription, parameters: dict | None = None) -> None:
        self.description = description
        self.name = description.name
        self.title = description.title
        self.order = description.order
        self.max_substep = description.max_substep
        self.parameters = {**description.parameters, **{k: float(v) for k, v in (parameters or {}).items()}}
        self.rhs = description.make_rhs(self.parameters)
        """``rhs(t, x, aleph) -> list``: dx/dt of eq. (1) for hysteresis output ``aleph``."""
        self.limits = dict(description.limits)
        """The description's actuator limits (:mod:`pptc.plant.limits`), the default of a plant's limiter."""
        self.gains = description.make_gains(self.parameters)
        """``gains(t, x) -> list`` of g_1..g_n, or None when every g_i is 1."""
        self.advance = None if self.gains is not None else description.make_advance(self.parameters)
        """``advance(t0, x, aleph, h, substeps) -> list``: one RK4 step with :attr:`rhs` written in (None
        with input gains: :meth:`checked_advance` makes it for the gains' signs at the start)."""

    def checked_advance(self, gain_signs):
        """:attr:`advance` for a plant with input gains: each RK4 substep checks every g_i against its
        sign at the start, ``gain_signs`` (:mod:`pptc.plant.gains`)."""
        return self.description.make_advance(self.parameters, gain_signs)


def example_description(name: str) -> PlantDescription:
    """The shipped description of a paper example (``"example1"`` or ``"example2"``).

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones).
    """
    if name not in EXAMPLES:
        raise ValueError(f"unknown plant model {name!r}; known models: {', '.join(EXAMPLES)}")
    return load_description(EXAMPLES_DIR / f"{name}.toml")


def make_model(name: str, disturbance: Sequence[float] | None = None) -> StrictFeedbackModel:
    """A paper example's model, optionally with other disturbance amplitudes d_1..d_n.

    Raises
    ------
    ValueError
        If ``name`` is unknown, or ``disturbance`` has the wrong length or a non-finite entry.
    """
    desc = example_description(name)
    if disturbance is None:
        return StrictFeedbackModel(desc)
    d = tuple(disturbance)
    if len(d) != desc.order:
        raise ValueError(f"parameter disturbance must have {desc.order} amplitudes for {name}, got {len(d)}")
    for i, di in enumerate(d, start=1):
        if isinstance(di, bool) or not isinstance(di, (int, float)) or not math.isfinite(di):
            raise ValueError(f"parameter disturbance[{i}] (d{i}) must be a finite number, got {di!r}")
    return StrictFeedbackModel(desc, {f"d{i}": di for i, di in enumerate(d, start=1)})
