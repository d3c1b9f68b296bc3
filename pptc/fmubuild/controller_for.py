"""The controller FMU built for a plant description: ``pptc build --controller-for PLANT.toml``.

What the engineer knows about the plant becomes the controller FMU's own defaults and units
(docs/equations.md, sections 9 and 10): an MTN-PPTC controller of the plant's order, named
``PptcControllerFor<plant name>``, with

- ``g1..gn`` the plant's input gains: each evaluated with the description's parameters at the
  start (t = 0, x = x0); a gain that depends on the state or the time is taken at that value, and
  said so (the law takes constant known gains);
- ``limits_known`` true and ``v_min``, ``v_max``, ``v_rate_max`` the description's actuator limits
  when it has any (a missing side of the range: the largest finite float; no rate limit: 0);
- the plant's units on its variables: x_i and z_i that of x_i; y_r, e1, omega and the band edges
  that of x1; v and its range that of v, the rate limit that per second.

Every other parameter keeps the generic default; a scenario's values still go over them.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import BuildError
from .variants import CONTROLLER_ORDERS, FmuVariant, adapter_file

__all__ = ["controller_for_variant", "controller_for_name", "plant_knowledge"]

_NO_LIMIT = sys.float_info.max
"""A side of the range the description does not limit: the largest finite float (FMI has no inf)."""


def controller_for_name(description) -> str:
    """The FMU name of the controller built for ``description``."""
    return f"PptcControllerFor{description.name}"


def _depends_on_state(text: str) -> bool:
    import ast

    names = {node.id for node in ast.walk(ast.parse(text, mode="eval")) if isinstance(node, ast.Name)}
    return any(name == "t" or (name[0] == "x" and name[1:].isdigit()) for name in names)


def _gains(description, log) -> dict:
    gains = description.make_gains()
    if gains is None:
        return {}
    values = gains(0.0, list(description.x0))
    for i, (text, value) in enumerate(zip(description.g, values), start=1):
        if _depends_on_state(text):
            log(f"note: g_{i} = {text} depends on the state or the time: the controller takes its value at the "
                f"start, g{i} = {value:.6g} (docs/equations.md, section 9)")
    return {f"g{i}": float(value) for i, value in enumerate(values, start=1)}


def _limits(description) -> dict:
    limits = description.limits
    if not limits:
        return {}
    return {"limits_known": True, "v_min": float(limits.get("v_min", -_NO_LIMIT)),
            "v_max": float(limits.get("v_max", _NO_LIMIT)), "v_rate_max": float(limits.get("v_rate_max", 0.0))}


def plant_knowledge(description, log=print) -> dict:
    """The controller parameters that what the description says fixes: ``g1..gn`` and the actuator's
    ``limits_known``, ``v_min``, ``v_max``, ``v_rate_max`` (module docstring).

    Raises
    ------
    pptc.errors.BuildError
        A gain that cannot be evaluated, or is 0 or not finite, at the start (key ``g``).
    """
    try:
        values = {**_gains(description, log), **_limits(description)}
    except (ArithmeticError, ValueError) as exc:
        raise BuildError(f"its input gains cannot be evaluated at the start: {exc}", description.source, "g") from None
    for name, value in values.items():
        if name[0] == "g" and not (value > 0 or value < 0) or value != value or abs(value) == float("inf"):
            raise BuildError(f"input gain {name} = {value} at the start: it must be non-zero and finite",
                             description.source, "g")
    return values


def controller_for_variant(description, log=print) -> FmuVariant:
    """The controller FMU for ``description`` (module docstring).

    Raises
    ------
    pptc.errors.BuildError
        The plant's order has no controller (2..8), or a gain is 0 or not finite at the start.
    """
    n = description.order
    if n not in CONTROLLER_ORDERS:
        raise BuildError(f"a controller needs a plant of order {CONTROLLER_ORDERS.start}..{CONTROLLER_ORDERS.stop - 1}, "
                         f"this one has order {n}", description.source, "f")
    defaults = plant_knowledge(description, log)
    units = {key: unit for key, unit in description.units.items() if key == "v" or (key[0] == "x" and key[1:].isdigit())}
    config = (("order", n), ("plant", description.name), ("units", units), ("defaults", defaults))
    return FmuVariant(controller_for_name(description), adapter_file("controller"), "controller", config)


def build_controller_for(path, out_dir=None, force: bool = False, log=print, fmi: int = 2) -> Path:
    """Build the controller FMU for the plant description file ``path``; returns its path."""
    from . import build_fmu, fmu_folder, load_plant_description

    description = load_plant_description(Path(path))
    target, rebuilt = build_fmu(controller_for_variant(description, log), fmu_folder(out_dir, fmi), force, fmi=fmi,
                                log=log)
    log(f"{'built' if rebuilt else 'up to date'}: {target}")
    return target
