"""What a run is checked for once its FMUs are known, before the loop: the traps a new user falls into.

- Every FMU input is connected, given a start value (``instances.<i>.start``) or declared
  unconnected on purpose (``instances.<i>.unconnected``); any other input is a warning
  (:func:`unconnected_warnings`: it keeps its start value all run, silently). The project's
  controller reads ``yr_in`` only when ``yr_from_input`` is true, so its ``yr_in`` counts only then.
- A name in ``unconnected`` that is not an input of the FMU, or is connected, is an error
  (:func:`check_unconnected_declared`).
- The project's controller (``PptcControllerN<k>``) connected to the project's plant (a built-in
  plant or a plant description) must have the plant's number of states as its order
  (:func:`check_controller_orders`). Which FMUs are the project's is read from the FMU files
  (:func:`pptc.fmubuild.identity.project_fmu`), whatever the scenario calls them.
- A raw step or square reference (the project's reference FMU with ``wn`` = 0) feeding the loop
  gives a hint for a violated run (:func:`prefilter_hint`).
- An FMI 3.0 FMU made by pythonfmu3 whose binary drops fmi3EnterInitializationMode's start time
  (pythonfmu3 0.3.4's as it ships it; not the project's FMUs, :mod:`pptc.fmubuild.start_time`) runs
  only from t = 0 (:func:`start_time_problem`).
- The work of one step is bounded before the run starts (:func:`check_step_work`): the RK4 substeps
  per communication step of the project's plant (``max_substep``) and reference prefilter
  (``max_substep``, ``wn``) are at most 10,000 (otherwise one step of ``max_substep = 1e-300`` would
  never return; the FMUs refuse it too, but only at the first step).

The checks belong here, where a scenario meets its FMUs, not in the master (which knows FMI only).
"""

from __future__ import annotations

import re

from pathlib import Path

from ..fmubuild import CONTROLLER_ORDERS
from ..fmubuild.identity import project_fmu
from ..fmubuild.start_time import honours_start_time
from ..errors import ConfigurationError
from ..names import hint as _hint

__all__ = ["project_fmus", "unconnected_warnings", "check_unconnected_declared", "check_controller_orders",
           "prefilter_hint", "check_step_work", "start_time_problem", "JUMPING_SIGNALS", "MAX_STEP_SUBSTEPS",
           "PYTHONFMU3"]

MAX_STEP_SUBSTEPS = 10_000
"""Most RK4 substeps in one communication step, as the plant and the prefilter bound them
(``pptc.plant.integrate.MAX_SUBSTEPS``, ``pptc.reference.prefilter.MAX_SUBSTEPS``)."""

JUMPING_SIGNALS = {1: "step", 2: "square wave"}
"""Values of the reference FMU's ``signal`` whose r(t) jumps."""

PYTHONFMU3 = "PythonFMU3"
"""generationTool prefix of pythonfmu3's FMUs, whose shipped binary drops fmi3EnterInitializationMode's
startTime (0.3.4; :mod:`pptc.fmubuild.start_time`)."""

_STATE = re.compile(r"x([1-9][0-9]*)\Z")


def start_time_problem(name: str, path: Path, md, start: float) -> str | None:
    """Why instance ``name`` of ``path`` cannot start at ``start``, or None: an FMI 3.0 FMU made by
    pythonfmu3 starts at t = 0 whatever the start time unless its binary passes the start time on (as
    ``pptc build`` makes it, :func:`pptc.fmubuild.start_time.honours_start_time`)."""
    if start == 0 or not md.fmiVersion.startswith("3.") or not (md.generationTool or "").startswith(PYTHONFMU3):
        return None
    if honours_start_time(Path(path), md.coSimulation.modelIdentifier):
        return None
    return (f"must be 0 with instance {name} ({Path(path).name}), got {start:g}: an FMI 3.0 FMU made by "
            f"{md.generationTool} whose binary drops the start time starts at t = 0 whatever it is told "
            f"(rebuild it with pptc build --fmi 3, or use its FMI 2.0 version)")


def project_fmus(scenario, paths: dict) -> dict:
    """Instance name -> :class:`pptc.fmubuild.identity.ProjectFmu` (None for an FMU the project did not build)."""
    return {i.name: project_fmu(paths[i.name]) for i in scenario.instances}


def _inputs(sim, name: str) -> list:
    return [v for v in sim.model_description(name).modelVariables if v.causality == "input"]


def _value(inst, md, name: str):
    """The value of variable ``name`` of an instance: the scenario's, else the FMU's start value."""
    if name in inst.parameters:
        return inst.parameters[name]
    for v in md.modelVariables:
        if v.name == name:
            return v.start
    return None


def _true(value) -> bool:
    return value is True or (isinstance(value, str) and value.strip().lower() in ("true", "1"))


def _number(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def check_unconnected_declared(scenario, sim) -> None:
    """Each name in an instance's ``unconnected`` is one of its FMU's inputs and is not connected.

    Raises
    ------
    pptc.errors.ConfigurationError
        At ``instances.<i>.unconnected[j]``.
    """
    targets = {b: j for j, (_, b) in enumerate(scenario.connections)}
    for inst in scenario.instances:
        if isinstance(inst.unconnected, bool):
            continue
        names = [v.name for v in _inputs(sim, inst.name)]
        for j, name in enumerate(inst.unconnected):
            where = f"instances.{inst.name}.unconnected[{j}]"
            if name not in names:
                listed = f"; its inputs: {', '.join(names)}" if names else "; it has no inputs"
                raise ConfigurationError(f"{name!r} is not an input of {inst.name} "
                                         f"({sim.model_description(inst.name).modelName}){_hint(name, names)}"
                                         f"{listed}", key=where)
            if f"{inst.name}.{name}" in targets:
                raise ConfigurationError(f"{inst.name}.{name} is connected (connections[{targets[inst.name + '.' + name]}"
                                         f"]): remove it from this list", key=where)


def unconnected_warnings(scenario, sim, roles: dict) -> list[str]:
    """One line per input that is neither connected, nor given a start value, nor declared unconnected."""
    source, targets = scenario.source, {b for _, b in scenario.connections}
    lines = []
    for inst in scenario.instances:
        if inst.unconnected is True:
            continue
        md, role = sim.model_description(inst.name), roles.get(inst.name)
        for v in _inputs(sim, inst.name):
            if f"{inst.name}.{v.name}" in targets or v.name in inst.start or v.name in inst.unconnected:
                continue
            if role is not None and role.package == "controller" and v.name == "yr_in" \
                    and not _true(_value(inst, md, "yr_from_input")):
                continue        # the controller reads yr_in only with yr_from_input = true
            start = "its default" if v.start is None else f"{v.start}"
            lines.append(f"{source}: instances.{inst.name}: input {v.name} is neither connected nor given a start "
                         f"value: it stays at {start} all run (connect it, give it in instances.{inst.name}.start, "
                         f"or list it in instances.{inst.name}.unconnected)")
    return lines


def _states(md) -> int:
    """The number of states of a plant FMU: its outputs x1, x2 ... without a gap."""
    found = {int(m.group(1)) for v in md.modelVariables if v.causality == "output" for m in [_STATE.match(v.name)]
             if m}
    n = 0
    while n + 1 in found:
        n += 1
    return n


def check_controller_orders(scenario, sim, roles: dict) -> None:
    """The order of each project controller connected to a project plant is the plant's number of states.

    Raises
    ------
    pptc.errors.ConfigurationError
        At ``instances.<controller>.fmu``, naming the controller FMU, its order and the plant's states.
    """
    pairs: dict = {}
    for a, b in scenario.connections:
        src, dst = a.partition(".")[0], b.partition(".")[0]
        for plant, ctrl in ((src, dst), (dst, src)):
            if getattr(roles.get(plant), "package", None) == "plant" \
                    and getattr(roles.get(ctrl), "package", None) == "controller":
                pairs.setdefault((plant, ctrl), None)
    for plant, ctrl in pairs:
        n, order = _states(sim.model_description(plant)), roles[ctrl].order
        if n and order != n:
            fix = (f"use PptcControllerN{n}" if n in CONTROLLER_ORDERS else
                   f"no built-in controller has order {n} (orders {CONTROLLER_ORDERS.start}.."
                   f"{CONTROLLER_ORDERS.stop - 1})")
            raise ConfigurationError(f"{roles[ctrl].name} is a controller of order {order}, but plant {plant} "
                                     f"({roles[plant].name}) has {n} states (x1..x{n}): {fix}",
                                     key=f"instances.{ctrl}.fmu")


def prefilter_hint(scenario, sim, roles: dict) -> str | None:
    """A hint for a violated run when a project reference FMU with jumps and no prefilter feeds an input."""
    sources = {a.partition(".")[0] for a, _ in scenario.connections}
    for inst in scenario.instances:
        if getattr(roles.get(inst.name), "package", None) != "reference" or inst.name not in sources:
            continue
        md = sim.model_description(inst.name)
        signal, wn = _number(_value(inst, md, "signal")), _number(_value(inst, md, "wn"))
        if signal in JUMPING_SIGNALS and wn == 0:
            return (f"hint: {inst.name} ({roles[inst.name].name}) gives a raw {JUMPING_SIGNALS[int(signal)]} "
                    f"(wn = 0): each jump of "
                    f"y_r is a jump of e1 that the band cannot take; smooth it with the prefilter, e.g. --set "
                    f"{inst.name}.wn=2 (docs/reference-signals.md)")
    return None


def _substep_problem(inst, name: str, value, bound: float, h: float) -> ConfigurationError:
    return ConfigurationError(f"{inst.name}.{name} = {value!r} gives {h / bound:.3g} RK4 substeps per step of {h:g} s; "
                              f"at most {MAX_STEP_SUBSTEPS} (the work of a step is bounded)",
                              key=f"instances.{inst.name}.parameters.{name}")


def check_step_work(scenario, sim, roles: dict) -> None:
    """The RK4 substeps per step of the project's plants and reference prefilters are bounded.

    Raises
    ------
    pptc.errors.ConfigurationError
        At ``instances.<i>.parameters.<max_substep or wn>``, naming the value and the bound.
    """
    h = scenario.step
    for inst in scenario.instances:
        package = getattr(roles.get(inst.name), "package", None)
        if package not in ("plant", "reference"):
            continue
        md = sim.model_description(inst.name)
        substep = _number(_value(inst, md, "max_substep"))
        if package == "reference":
            wn = _number(_value(inst, md, "wn"))
            if wn is None or not wn > 0:
                continue                        # no filter: no substeps
            if substep is not None and substep > 0 and 0.05 / wn < substep and h / (0.05 / wn) > MAX_STEP_SUBSTEPS:
                raise _substep_problem(inst, "wn", _value(inst, md, "wn"), 0.05 / wn, h)
        if substep is not None and substep > 0 and h / substep * (1.0 - 1e-9) > MAX_STEP_SUBSTEPS:
            raise _substep_problem(inst, "max_substep", _value(inst, md, "max_substep"), substep, h)
