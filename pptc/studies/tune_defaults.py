"""What a tuning gets by default from its plant and its base scenario (docs/tuning.md, "Defaults"):

- **the actuator as hard criteria**: when the plant has actuator limits, every draw must keep the
  command within the range (``max_abs_v`` at most the larger of abs(v_min), abs(v_max)) and spend at most
  :data:`SATURATION_BOUND` of its points at a limit (``saturated_fraction``) and, with both range limits,
  not chatter: v's total variation at most :data:`CHATTER` actuator ranges per second
  (``v_total_variation_per_s``), unless the tuning's ``[criteria]`` bounds them itself;
- **the start**: a tuned parameter without ``start`` starts from the base scenario's value (a
  ``pptc design`` scenario's, say), else the FMU's default;
- **at a bound**: a tuned value within :data:`NEAR_BOUND` of its range (in the search's scale) is
  named, with the advice to widen that bound.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["SATURATION_BOUND", "CHATTER", "NEAR_BOUND", "actuator_criteria", "with_actuator_criteria", "scenario_starts",
           "at_bounds"]

SATURATION_BOUND = 0.05
"""The share of a draw's points at an actuator limit a tuned design may spend, by default."""

CHATTER = 50.0
"""The largest total variation of v per second, in actuator ranges (v_max - v_min), of a design that does
not chatter: the tuner's default criterion and `pptc design`'s (docs/tuning.md, docs/design.md)."""

NEAR_BOUND = 0.01
"""A tuned value this close to a bound, as a share of its range (log10 range for ``scale = "log"``), is named."""


def actuator_criteria(setup, given: dict) -> dict:
    """The criteria the plant's actuator limits add (module docstring) to the ``given`` ones."""
    desc = setup.description
    if not desc.limits:
        return {}
    plant = {**setup.plant_defaults, **setup.plant.parameters}
    values = {**desc.limits, **{k: float(v) for k, v in plant.items() if k in desc.limits}}
    out = {}
    edges = [abs(values[k]) for k in ("v_min", "v_max") if k in values]
    if edges and "max_abs_v" not in given:
        out["max_abs_v"] = max(edges)
    if "saturated_fraction" not in given:
        out["saturated_fraction"] = SATURATION_BOUND
    if "v_min" in values and "v_max" in values and "v_total_variation_per_s" not in given:
        out["v_total_variation_per_s"] = CHATTER * (values["v_max"] - values["v_min"])
    return out


def with_actuator_criteria(tune, setup):
    """``tune`` with :func:`actuator_criteria` among its study's criteria."""
    extra = actuator_criteria(setup, tune.study.criteria)
    if not extra:
        return tune
    study = dataclasses.replace(tune.study, criteria={**tune.study.criteria, **extra})
    return dataclasses.replace(tune, study=study)


def scenario_starts(scenario, names) -> dict:
    """The base scenario's value of each tuned ``instance.parameter`` it sets (a number)."""
    out = {}
    for name in names:
        instance, _, parameter = name.partition(".")
        entry = next((i for i in scenario.instances if i.name == instance), None)
        value = None if entry is None else entry.parameters.get(parameter)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            out[name] = float(value)
    return out


def at_bounds(parameters, values: dict) -> list[dict]:
    """The tuned values within :data:`NEAR_BOUND` of a bound: ``{parameter, value, bound, advice}``."""
    out = []
    for entry in parameters:
        value = values.get(entry.parameters[0])
        if value is None:
            continue
        scale = (lambda x: math.log10(x)) if entry.log else (lambda x: x)
        low, high, at = scale(entry.low), scale(entry.high), scale(value)
        for side, bound, distance in (("low", entry.low, at - low), ("high", entry.high, high - at)):
            if distance <= NEAR_BOUND * (high - low):
                out.append({"parameter": entry.label, "value": value, "bound": side, "advice":
                            f"{entry.label} = {value:.4g} ended at its {side} bound {bound:g} ({entry.where}.{side}): "
                            f"widen it"})
    return out
