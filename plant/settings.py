"""The plant's settings as one flat table of named values, and the plant they make.

The plant FMU's parameters (``fmus/plant_fmu.py``) and a batch of study points
(:mod:`pptc.batch.plant_arrays`) name a plant's settings the same way: ``hbar``, ``iota``, ``Lambda``,
``aleph0`` (eq. 2), ``v0`` (the input the hysteresis memory starts at), ``x1_0``..``xn_0`` (the
initial state), the description's ``[parameters]`` in file order, ``max_substep`` (the RK4 bound)
and the actuator limits the description gives (``v_min``, ``v_max``, ``v_rate_max``). One
definition, so that a study point run in a batch gets the plant the FMU would build.
"""

from __future__ import annotations

import math

from .gains import gain_signs
from .hysteresis import BacklashHysteresis
from .limits import ActuatorLimiter, check_limits
from .models import StrictFeedbackModel
from .plant import HystereticPlant

__all__ = ["plant_settings", "make_plant", "check_settings"]


def plant_settings(desc) -> dict:
    """The defaults of every setting of the plant of description ``desc``, by name (module docstring)."""
    hp = desc.hysteresis
    settings = {"hbar": hp["hbar"], "iota": hp["iota"], "Lambda": hp["Lambda"], "aleph0": hp["aleph0"],
                "v0": 0.0, "max_substep": desc.max_substep}
    settings.update({f"x{i}_0": x for i, x in enumerate(desc.x0, start=1)})
    settings.update(desc.parameters)
    settings.update(desc.limits)
    return settings


def make_plant(desc, settings: dict, t0: float = 0.0, signs=None) -> HystereticPlant:
    """The plant that ``settings`` (all of :func:`plant_settings`' names) give at time ``t0``.

    ``signs``: the input gains' signs at the start, when restoring a state; by default those at
    ``t0`` and the initial state.

    Raises
    ------
    ValueError
        A setting out of range (naming it), or an input gain that is 0 at the start.
    """
    p, n = settings, desc.order
    hyst = BacklashHysteresis(p["hbar"], p["iota"], p["Lambda"], p["aleph0"], p["v0"])
    model = StrictFeedbackModel(desc, {name: p[name] for name in desc.parameters})
    limiter = ActuatorLimiter(**{name: p[name] for name in desc.limits}) if desc.limits else None
    return HystereticPlant(model, hyst, [p[f"x{i}_0"] for i in range(1, n + 1)], t0, p["max_substep"], limiter, signs)


def check_settings(desc, settings: dict, t0: float = 0.0):
    """What :func:`make_plant` checks, without compiling the plant's code (cheap enough per study point).

    Returns the input gains' signs at the start (None without input gains).

    Raises
    ------
    ValueError
        As :func:`make_plant`: a setting out of range, naming it; an input gain 0 at the start.
    """
    p, n = settings, desc.order
    BacklashHysteresis(p["hbar"], p["iota"], p["Lambda"], p["aleph0"], p["v0"])
    for name in desc.parameters:
        if not math.isfinite(p[name]):
            raise ValueError(f"parameter {name} must be finite, got {p[name]}")
    check_limits({name: p[name] for name in desc.limits})
    x0 = [float(p[f"x{i}_0"]) for i in range(1, n + 1)]
    for i, xi in enumerate(x0, start=1):
        if not math.isfinite(xi):
            raise ValueError(f"parameter x0[{i}] (x{i}(0)) must be finite, got {xi}")
    if not float(p["max_substep"]) > 0:
        raise ValueError(f"parameter max_substep must be > 0, got {float(p['max_substep'])}")
    if not desc.has_gains:
        return None
    return gain_signs(desc.make_gains({name: p[name] for name in desc.parameters}), float(t0), x0)
