"""Which studies the batch engine runs, and their points as :class:`pptc.batch.BatchProblem` groups.

A study runs on the batch engine when its base scenario is the project's own closed loop: one plant
FMU of the project (a paper example or a plant description), one controller FMU
``PptcControllerN<n>`` of the same order (MTN or RBF approximator), optionally the reference FMU
``PptcReference`` feeding ``yr_in``; the connections ``plant.x_i -> controller.x_i`` (all i),
``controller.v -> plant.v`` (and ``reference.yr -> controller.yr_in``); the Gauss-Seidel order; one
analysis loop on the controller's ``bound_ratio``, ``v``, ``e1`` and the plant's ``aleph``.
Anything else has a one-line reason (:func:`batch_reason`) and runs on the FMU engine.

Each point's settings are checked here as its FMUs would check them at initialization
(:func:`pptc.plant.check_settings`, :func:`pptc.controller.parameters_from_settings`,
:func:`pptc.controller.resolve_band`); a point they refuse ends as its run would, ``error`` with the
FMU's reason, without running. Points are grouped by what a batch shares (step, MTN order,
``max_substep``, the reference's settings, ``yr_from_input``, the RBF grids); within a group any
other value may differ.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from ..batch import BatchProblem
from ..batch.kernel import available as kernels_available
from ..fmubuild.variants import builtin_variant
from ..controller import controller_settings, generic_parameters, parameters_from_settings, resolve_band
from ..plant import check_settings, load_description, parse_description, plant_settings, substeps_for
from ..reference import ReferenceGenerator

if TYPE_CHECKING:
    from ..config.scenario import InstanceEntry
    from ..plant import PlantDescription

__all__ = ["BatchSetup", "batch_reason", "batch_setup", "group_points", "INTEGER_SETTINGS"]

INTEGER_SETTINGS = re.compile(r"(m|approximator|band|rbf_centres\d+)\Z")
"""Controller settings that are FMI Integers (a float value must be integral)."""


@dataclass(frozen=True)
class BatchSetup:
    """The roles of a scenario's instances on the batch engine."""

    plant: InstanceEntry
    controller: InstanceEntry
    reference: InstanceEntry | None
    description: PlantDescription
    order: int
    plant_defaults: dict = field(default_factory=dict)        # an FMU file's own defaults (its variant's)
    controller_defaults: dict = field(default_factory=dict)


def _role(entry):
    """("plant", description, defaults) / ("controller", order, defaults) / ("reference", None, {}) for the
    project's own FMUs, else None. An FMU file counts when this installation built it from its own sources
    (:func:`_own_file`): a plant FMU of ``pptc build --plant``, a ``--controller-for`` controller, a variant
    with defaults."""
    if entry.description is not None:
        return "plant", load_description(entry.description), {}
    if entry.builtin is not None:
        variant = builtin_variant(entry.builtin)
    elif entry.fmu_path is not None or entry.named is not None:
        from ..fmubuild import fmu_folder

        variant = _own_file(entry.fmu_path if entry.fmu_path is not None else
                            fmu_folder(None, entry.fmi) / f"{entry.named}.fmu")
        if variant is None:
            return None
    else:
        return None
    config = dict(variant.config)
    defaults = dict(config.get("defaults", {}))
    if variant.package == "plant":
        return "plant", parse_description(config["description"], variant.name), defaults
    if variant.package == "controller":
        return "controller", config["order"], defaults
    return ("reference", None, {}) if not config else None


def _own_file(path):
    """The variant an FMU file was built from, when this installation's sources built it (the same code,
    so the same bits), else None."""
    from ..fmubuild import source_hash
    from ..fmubuild.defaults import built_variant
    from ..fmubuild.identity import read_variant

    try:
        found = built_variant(path)
        if found is None:
            return None
        variant, fmi = found
        return variant if source_hash(variant, fmi) == (read_variant(path) or {}).get("source_hash") else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def batch_setup(scenario) -> BatchSetup | str:
    """The :class:`BatchSetup` of ``scenario``, or the reason (one line) it runs on the FMU engine."""
    roles = {}
    for entry in scenario.instances:
        role = _role(entry)
        if role is None:
            return f"instance {entry.name!r} ({entry.fmu}) is not one of the project's own FMUs"
        if role[0] in roles:
            return f"it has two {role[0]} instances"
        roles[role[0]] = (entry, role[1], role[2])
    if "plant" not in roles or "controller" not in roles:
        return "it has no plant and controller pair of the project's own FMUs"
    (plant, desc, plant_defaults), (controller, order, controller_defaults) = roles["plant"], roles["controller"]
    if order != desc.order:
        return f"the controller's order {order} is not the plant's {desc.order}"
    reference = roles.get("reference", (None, None, None))[0]
    return BatchSetup(plant, controller, reference, desc, order, plant_defaults, controller_defaults)


def batch_reason(scenario) -> str | None:
    """Why ``scenario`` cannot run on the batch engine (one line), or None when it can."""
    setup = batch_setup(scenario)
    if isinstance(setup, str):
        return setup
    if scenario.order != "gauss-seidel":
        return f"the {scenario.order} order is not batched (only gauss-seidel)"
    p, c, n = setup.plant.name, setup.controller.name, setup.order
    wanted = {(f"{p}.x{i}", f"{c}.x{i}") for i in range(1, n + 1)} | {(f"{c}.v", f"{p}.v")}
    if setup.reference is not None:
        wanted.add((f"{setup.reference.name}.yr", f"{c}.yr_in"))
    if set(scenario.connections) != wanted or len(scenario.connections) != len(wanted):
        return "its connections are not the plain loop (plant.x_i -> controller.x_i, controller.v -> plant.v" + \
               (", reference.yr -> controller.yr_in)" if setup.reference is not None else ")")
    if len(scenario.analysis) != 1:
        return f"it has {len(scenario.analysis)} analysis loops (the batch engine computes one)"
    if {**setup.controller_defaults, **setup.controller.parameters}.get("cross_terms") and not kernels_available():
        return ("its controller adds the cross terms (cross_terms), which the batch engine runs on its compiled "
                "kernels only (numba is not installed or PPTC_BATCH_KERNELS=0)")
    if {**setup.controller_defaults, **setup.controller.parameters}.get("limits_known") and not kernels_available():
        return ("its controller compensates the actuator's limits (limits_known), which the batch engine runs on its "
                "compiled kernels only (numba is not installed or PPTC_BATCH_KERNELS=0)")
    signals = scenario.analysis[0].signals
    expected = {"bound_ratio": f"{c}.bound_ratio", "v": f"{c}.v", "e1": f"{c}.e1", "aleph": f"{p}.aleph",
                "v_applied": f"{p}.v_applied"}
    for key, name in expected.items():          # aleph and v_applied may go unnamed (their metrics then None)
        if signals.get(key) != name and (key not in ("aleph", "v_applied") or signals.get(key) is not None):
            return f"its analysis loop's {key} is {signals.get(key)!r}, not {name!r}"
    return None


def _integral(name: str, value):
    if isinstance(value, bool) or value != math.floor(value):
        raise ValueError(f"parameter {name} must be an integer, got {value!r}")
    return int(value)


_PARTS: dict = {}


def _split(values: dict, setup: BatchSetup) -> tuple[dict, dict, dict]:
    """``{"instance.parameter": value}`` -> the plant's, the controller's and the reference's settings."""
    parts: dict[str, dict] = {setup.plant.name: {}, setup.controller.name: {}}
    if setup.reference is not None:
        parts[setup.reference.name] = {}
    for qualified, value in values.items():
        split = _PARTS.get(qualified)
        if split is None:           # each name split once
            instance, _, name = qualified.partition(".")
            split = _PARTS[qualified] = (instance, name)
        parts[split[0]][split[1]] = value
    reference = parts.get(setup.reference.name, {}) if setup.reference is not None else {}
    return parts[setup.plant.name], parts[setup.controller.name], reference


class _Settings:
    """Checks each point's settings as its FMUs would; the controller's parameters and band are checked
    once per distinct set of controller values (a Monte Carlo of the plant checks them once)."""

    def __init__(self, setup: BatchSetup, start: float) -> None:
        self.setup, self.start = setup, start
        plant = plant_settings(setup.description)
        plant.update(setup.plant_defaults)
        plant.update(setup.plant.parameters)
        plant.update({f"{name}_0": value for name, value in setup.plant.start.items() if re.fullmatch(r"x\d+", name)})
        self.plant = plant
        self._floats: dict | None = None        # the plant's settings as floats (a ValueError: that point's)
        self.flat = controller_settings(generic_parameters(setup.order))
        self.flat.update(setup.controller_defaults)
        self.flat.update(setup.controller.parameters)
        self.reference = dict(setup.reference.parameters) if setup.reference is not None else {}
        self._controllers: dict = {}

    def point(self, values: dict):
        """(plant settings, controller parameters, controller flat settings, reference settings, signs) of
        one point (ValueError naming the FMU and the reason)."""
        setup = self.setup
        plant_values, controller_values, reference_values = _split(values, setup)
        try:
            plant = self._plant(plant_values)
            signs = check_settings(setup.description, plant, self.start)
        except ValueError as exc:
            raise ValueError(f"{setup.plant.name}: invalid parameter: {exc}") from None
        key = tuple(sorted(controller_values.items()))
        if key not in self._controllers:
            self._controllers[key] = self._controller(controller_values)
        params, flat = self._controllers[key]
        if isinstance(params, ValueError):
            raise params
        return plant, params, flat, {**self.reference, **reference_values}, signs

    def _plant(self, values: dict) -> dict:
        """The plant's settings of a point with ``values`` as floats (ValueError: one that is no number)."""
        if self._floats is None:
            try:
                self._floats = {k: float(v) for k, v in self.plant.items()}
            except ValueError:      # a base value no number: each point says so, unless it sets it
                self._floats = {}
        if not self._floats:
            return {k: float(v) for k, v in {**self.plant, **values}.items()}
        plant = dict(self._floats)
        plant.update({k: float(v) for k, v in values.items()})
        return plant

    def _controller(self, values: dict):
        try:
            flat = {k: (_integral(k, v) if INTEGER_SETTINGS.match(k) else bool(v) if k in BOOLEAN_SETTINGS else
                        float(v)) for k, v in {**self.flat, **values}.items()}
            params = parameters_from_settings(flat, self.setup.order)
            if params.cross_terms and (params.approximator != "mtn" or not kernels_available()):
                raise ValueError("cross_terms: the batch engine runs the law with the cross terms with the MTN on its "
                                 "compiled kernels only (pptc sweep --engine fmu runs it anywhere)")
            if params.limits_known and (params.approximator != "mtn" or not kernels_available()):
                raise ValueError("limits_known: the batch engine runs the law that knows the actuator with the MTN "
                                 "on its compiled kernels only (pptc sweep --engine fmu runs it anywhere)")
            return params, flat
        except ValueError as exc:
            return ValueError(f"{self.setup.controller.name}: initialization refused: {exc}"), None


BOOLEAN_SETTINGS = ("yr_from_input", "limits_known", "cross_terms")
"""The controller's Boolean settings (the others are numbers)."""


def reference_series(settings: dict, start: float, step: float, steps: int) -> list[float]:
    """y_r at t_0..t_N as the reference FMU outputs it (its generator advanced from each point)."""
    p = dict(settings)
    gen = ReferenceGenerator.from_parameters(int(p.pop("signal", 0)), t0=start, **{k: float(v) for k, v in p.items()})
    series = [gen.yr]
    for k in range(steps):
        gen.advance(start + k * step, step)
        series.append(gen.yr)
    return series


def step_count(start: float, stop: float, step: float) -> int:
    """Steps of a run, as :attr:`pptc.master.system.Experiment.steps` counts them."""
    return int((stop - start) / step * (1 + 1e-12) + 1e-9)


def _substeps_problem(checked: dict, setup: BatchSetup, step: float, max_substep: float) -> str | None:
    """Why the plant refuses ``step`` with ``max_substep`` (:func:`pptc.plant.substeps_for`), or None;
    each pair checked once (``checked``)."""
    if (step, max_substep) not in checked:
        try:
            substeps_for(step, max_substep)
            checked[step, max_substep] = None
        except ValueError as exc:
            checked[step, max_substep] = f"{setup.plant.name}: {exc}"
    return checked[step, max_substep]


@dataclass
class _Group:
    specs: list
    plant: list
    flat: list
    bands: list
    signs: list


def group_points(setup: BatchSetup, scenario, specs, linked: dict | None = None) -> tuple[list, dict] | str:
    """The points ``specs`` (:class:`pptc.studies.points.PointSpec`) as batch problems, and the points
    refused at initialization (id -> the FMU's reason); or the reason (one line) the points cannot run
    as batches. ``linked``: point id -> an integer label (:attr:`pptc.batch.BatchProblem.linked`)."""
    groups: dict = {}
    refused: dict = {}
    series: dict = {}
    start = scenario.start
    settings = _Settings(setup, start)
    bands: dict = {}
    checked: dict = {}          # (step, max_substep) -> None, or why the plant refuses it
    for spec in specs:
        try:
            plant, params, flat, reference, signs = settings.point({**spec.run_parameters, **spec.parameters})
        except ValueError as exc:
            refused[spec.id] = str(exc)
            continue
        steps = step_count(start, spec.stop, spec.step)
        ref_key = None
        if flat["yr_from_input"]:
            ref_key = (tuple(sorted(reference.items())), spec.step, steps) if setup.reference is not None else \
                ("unconnected", float(setup.controller.start.get("yr_in", 0.0)), steps)
            if ref_key not in series:
                if setup.reference is None:
                    series[ref_key] = [ref_key[1]] * (steps + 1)
                else:
                    try:
                        series[ref_key] = reference_series(reference, start, spec.step, steps)
                    except ValueError as exc:
                        series[ref_key] = f"{setup.reference.name}: invalid parameter: {exc}"
            if isinstance(series[ref_key], str):
                refused[spec.id] = series[ref_key]
                continue
        band_key = (id(params), plant["x1_0"], ref_key)
        if band_key not in bands:
            try:
                bands[band_key] = resolve_band(params, start, plant["x1_0"],
                                               None if ref_key is None else series[ref_key][0])
            except ValueError as exc:
                bands[band_key] = f"{setup.controller.name}: initialization refused: {exc}"
        band = bands[band_key]
        if isinstance(band, str):
            refused[spec.id] = band
            continue
        substeps = _substeps_problem(checked, setup, spec.step, plant["max_substep"])
        if substeps is not None:
            refused[spec.id] = substeps
            continue
        rbf = None if params.approximator == "mtn" else \
            tuple(((params.rbf_centres[i],) * (i + 1), tuple(params.rbf_half_widths[:i + 1])) for i in range(setup.order))
        key = (spec.step, steps, spec.decimation, params.m, plant["max_substep"], ref_key, rbf, params.limits_known,
               params.cross_terms)
        group = groups.setdefault(key, _Group([], [], [], [], []))
        for part, value in zip((group.specs, group.plant, group.flat, group.bands, group.signs),
                               (spec, plant, flat, band, signs)):
            part.append(value)
    problems = [_problem(setup, scenario, key, group, series.get(key[5])) for key, group in groups.items()]
    if linked is not None:
        problems = [replace(p, linked=[linked[i] for i in p.ids]) for p in problems]
    return problems, refused


def _column(rows: list, name: str):
    values = [row[name] for row in rows]
    return values[0] if all(v == values[0] for v in values) else values


def _problem(setup: BatchSetup, scenario, key, group: _Group, yr_series) -> BatchProblem:
    step, steps, decimation, m, _, _, rbf, compensated, cross = key
    n = setup.order
    names = [f"{k}{i}" for k in ("k", "r", "sigma", "g") for i in range(1, n + 1)] + \
        ["w1", "w2", "w3", "yr_amplitude", "yr_frequency", "yr_phase", "yr_offset", "violation_fraction", "iota_c"] + \
        (["v_min", "v_max", "v_rate_max"] if compensated else [])
    columns = {name: _column(group.flat, name) for name in names}
    for name in ("lo", "hi", "a", "b"):
        columns[name] = _column([{name: getattr(band, name)} for band in group.bands], name)
    signs = None
    if setup.description.has_gains:
        signs = [[s[i] for s in group.signs] for i in range(n)]
    return BatchProblem(
        ids=tuple(spec.id for spec in group.specs), description=setup.description.to_data(),
        description_name=setup.description.name, order=n, m=m, start=scenario.start, step=step, steps=steps,
        decimation=decimation, plant_settings={name: _column(group.plant, name) for name in group.plant[0]},
        controller_columns=columns, gain_signs=signs, yr_series=yr_series,
        min_frequency_hz=scenario.analysis[0].min_frequency_hz, rbf=None if rbf is None else list(rbf),
        compensated=compensated, cross=cross)
