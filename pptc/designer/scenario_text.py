"""A design as a scenario file: the plant description and the controller of its order in the plain loop
(plant.x_i -> controller.x_i, controller.v -> plant.v) with one analysis loop, as the shipped scenarios."""

from __future__ import annotations

import json
import math

__all__ = ["scenario_text"]


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if not math.isfinite(value):
        raise ValueError(f"a design value is not finite: {value!r}")
    return repr(float(value))


def _string(text: str) -> str:
    return json.dumps(text)        # a TOML basic string: JSON's escapes are TOML's


def scenario_text(name: str, plant_ref: str, n: int, parameters: dict, stop: float, step: float,
                  header: list[str]) -> str:
    """The scenario of a design; ``plant_ref``: the description as the scenario names it (relative to
    the scenario's folder), ``parameters``: the controller's, ``header``: comment lines."""
    lines = [f"# {line}" for line in header]
    lines += [f"name = {_string(name)}", f"description = {_string(f'pptc design of {plant_ref}')}", "",
              "[experiment]", "start = 0.0", f"stop = {_value(float(stop))}", f"step = {_value(float(step))}",
              'order = "gauss-seidel"', "", "[instances.plant]", f"fmu = {_string(plant_ref)}", "",
              "[instances.controller]", f'fmu = "PptcControllerN{n}"', "", "[instances.controller.parameters]"]
    lines += [f"{key} = {_value(value)}" for key, value in parameters.items()]
    for i in range(1, n + 1):
        lines += ["", "[[connections]]", f'from = "plant.x{i}"', f'to = "controller.x{i}"']
    lines += ["", "[[connections]]", 'from = "controller.v"', 'to = "plant.v"', "", "[[analysis]]", 'label = "MTN"',
              'y = "plant.x1"']
    lines += [f'{key} = "controller.{key}"' for key in ("yr", "e1", "omega", "band_lower", "band_upper",
                                                       "bound_ratio", "v")]
    lines += ['aleph = "plant.aleph"', 'status = "controller.status"',
              "states = [" + ", ".join(f'"plant.x{i}"' for i in range(1, n + 1)) + "]",
              "theta_norms = [" + ", ".join(f'"controller.theta{i}_norm"' for i in range(1, n + 1)) + "]"]
    return "\n".join(lines) + "\n"
