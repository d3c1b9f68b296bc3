"""Study files: a base scenario and the parameters to vary, as TOML data.

::

    name = "robustness-example1"
    scenario = "example1.toml"          # the base scenario, relative to this file

    [run]                               # optional; applied to every point
    stop = 50.0                         # s (the scenario's by default)
    step = 1e-3                         # s
    order = "gauss-seidel"
    decimation = 10                     # rows kept in each point's results (metrics see every step)
    keep_results = false                # keep each point's results.csv (default: only summary.json)
    engine = "fmu"                      # or "batch": many points at once as arrays (pptc.batch)

    [run.parameters]                    # optional: parameter values of every point, as pptc run --set
    controller.k1 = 45.0                # instance.parameter = value (the base of relative axes)

    [criteria]                          # optional: upper bounds on every loop's metrics (pptc.config.criteria)
    max_abs_v = 10.0                    # a point meets them (criteria_held) when its run ends ok within all

    [[sweep]]                           # a grid: the Cartesian product of its axes
    name = "iota"
    [[sweep.axis]]
    parameter = "plant.iota"            # instance.parameter, a list of them (set together), or "step"
    values = [0.5, 1.0, 1.5]            # or from = ..., to = ..., num = ..., spacing = "linear" | "log"
    relative = true                     # factors of the nominal value (scenario, else the FMU's start)

    [[montecarlo]]                      # random draws, reproducible from the seed
    name = "mc"
    samples = 64
    seed = 1
    [[montecarlo.axis]]
    parameter = "plant.iota"
    low = 0.5
    high = 1.5
    relative = true
    distribution = "uniform"            # or "loguniform"

    [find_max_step]                     # for pptc sweep --find-max-step (see pptc.studies.max_step.find_max_step)
    low = 1e-4                          # s: the geometric grid starts here ...
    high = 5e-2                         # s: ... and ends here
    ratio = 1.25                        # grid density: each grid step is 1.25 x the one below
    resolution = 0.01                   # refinement: tried steps at most 1 % apart near the boundary

The points of a study are the union of its sweeps' and Monte-Carlo blocks' points.
Unknown keys are errors (:class:`pptc.errors.ScenarioError`, ``file: key.path: problem``).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from . import tomlfile
from .criteria import parse_criteria
from .scenario import load_scenario, stem_name
from .study_points import PointIds as _PointIds
from .study_points import block_values as _block_values
from .study_points import check_steps
from .tomlfile import number as _number
from .tomlfile import string as _string
from .tomlfile import table as _table

__all__ = ["Study", "Point", "load_study", "parse_study", "ENGINES"]


@dataclass(frozen=True)
class Axis:
    parameters: tuple[str, ...]        # ("step",) for the communication step
    values: tuple[float, ...] = ()     # grid values (sweep)
    low: float | None = None           # Monte-Carlo bounds
    high: float | None = None
    distribution: str = "uniform"
    relative: bool = False
    log: bool = False                  # log spacing or log-uniform draws: figures use a log axis
    where: str = field(default="", compare=False)   # its key in the study file: sweep[0].axis[1]

    @property
    def label(self) -> str:
        return "+".join(self.parameters) + (" (x nominal)" if self.relative else "")


@dataclass(frozen=True)
class Block:
    kind: str                          # "sweep" or "montecarlo"
    name: str
    axes: tuple[Axis, ...]
    samples: int = 0
    seed: int = 0


@dataclass(frozen=True)
class Point:
    """One co-simulation of a study."""

    block: str
    coordinates: dict                  # axis label -> the drawn or grid value (factor if relative)
    parameters: dict                   # "instance.parameter" -> value
    step: float
    id: str = ""


@dataclass(frozen=True)
class Study:
    source: Path
    name: str
    description: str
    scenario_path: Path
    stop: float
    step: float
    order: str
    decimation: int
    keep_results: bool
    blocks: tuple[Block, ...]
    max_step: dict = field(default_factory=dict)
    time_limit: float | None = None    # s of wall time per point (None: no limit)
    parameters: dict = field(default_factory=dict)  # [run.parameters]: "instance.parameter" -> value
    criteria: dict = field(default_factory=dict)    # [criteria]: metric -> upper bound
    engine: str = "fmu"                             # [run] engine: "fmu" or "batch" (ENGINES)
    start: float = 0.0                              # the base scenario's experiment.start

    def parameter_keys(self) -> list[tuple[str, str, bool]]:
        """Every parameter the study names, with its key in the study file and whether it needs a
        nominal value: (``instance.parameter``, key, relative), ``run.parameters`` first."""
        named = [(p, f"run.parameters.{p}", False) for p in self.parameters]
        for block in self.blocks:
            for axis in block.axes:
                many = len(axis.parameters) > 1
                named += [(p, f"{axis.where}.parameter" + (f"[{i}]" if many else ""), axis.relative)
                          for i, p in enumerate(axis.parameters) if p != "step"]
        return named

    def points(self, nominal) -> list[Point]:
        """All points; ``nominal(parameter)`` gives a parameter's nominal value."""
        return list(self.iter_points(nominal))

    def iter_points(self, nominal):
        """:meth:`points` one at a time: every block's values drawn and every nominal value looked up
        at the first ``next`` (what can fail fails there), each point made as it is asked for."""
        ids = _PointIds(self)
        blocks = [(block, _block_values(block), [a.label for a in block.axes],
                   [[(p, nominal(p) if a.relative else None) for p in a.parameters] for a in block.axes])
                  for block in self.blocks]
        for block, columns, labels, scale in blocks:
            for values in zip(*columns):
                params, step = {}, self.step
                for axis, value, factors in zip(block.axes, values, scale):
                    for p, nom in factors:
                        actual = value * nom if axis.relative else value
                        if p == "step":
                            step = actual
                        else:
                            params[p] = actual
                yield Point(block.name, dict(zip(labels, values)), params, step, ids.of(params, step))

    def check_steps(self, nominal) -> None:
        """Check every step a point of the study takes from a ``"step"`` axis as ``pptc run --step``
        checks it (:func:`pptc.config.tomlfile.check_experiment`, against the study's start and stop);
        ``nominal`` as for :meth:`points`, whose draws these are.

        Raises
        ------
        ScenarioError
            At the first step no run can have (zero, negative, longer than the horizon, more steps
            or a larger RMS window than a run may have), naming its axis and the value.
        """
        check_steps(self, nominal)

    def point_id(self, point: Point) -> str:
        """The id of ``point``: a hash of what makes its run (the scenario, stop, order, decimation,
        its step and parameters, the study's ``[run.parameters]``)."""
        fields = {"scenario": str(self.scenario_path), "stop": self.stop, "order": self.order,
                  "decimation": self.decimation, "step": repr(point.step),
                  "parameters": {k: repr(v) for k, v in sorted(point.parameters.items())}}
        if self.parameters:         # (without [run.parameters] the ids are those of before it existed)
            fields["run_parameters"] = {k: repr(v) for k, v in sorted(self.parameters.items())}
        key = json.dumps(fields, sort_keys=True)
        return hashlib.sha256(key.encode()).hexdigest()[:16]


def _axis(source, where, a, kind):
    allowed = ("parameter", "relative") + (("values", "from", "to", "num", "spacing") if kind == "sweep"
                                           else ("low", "high", "distribution"))
    _table(source, where, a, allowed, ("parameter",))
    params = a["parameter"]
    params = (params,) if isinstance(params, str) else tuple(params) if isinstance(params, list) else None
    if not params or not all(isinstance(p, str) and (p == "step" or "." in p) for p in params):
        raise ScenarioError("must be instance.parameter, a list of them, or \"step\"", source, f"{where}.parameter")
    relative = a.get("relative", False)
    if not isinstance(relative, bool):
        raise ScenarioError("must be true or false", source, f"{where}.relative")
    if kind == "sweep":
        if "values" in a:
            if any(k in a for k in ("from", "to", "num", "spacing")):
                raise ScenarioError("give either values or from/to/num, not both", source, where)
            vals = a["values"]
            if not isinstance(vals, list) or not vals:
                raise ScenarioError("must be a non-empty array of numbers", source, f"{where}.values")
            values = tuple(v if isinstance(v, int) and not isinstance(v, bool) and -2**63 <= v < 2**63  # Integers stay int
                           else _number(source, f"{where}.values[{i}]", v) for i, v in enumerate(vals))
        else:
            for k in ("from", "to", "num"):
                if k not in a:
                    raise ScenarioError("is required (or give values)", source, f"{where}.{k}")
            lo, hi = _number(source, f"{where}.from", a["from"]), _number(source, f"{where}.to", a["to"])
            num = a["num"]
            tomlfile.positive_int(source, f"{where}.num", num, limit=MAX_GRID)
            spacing = a.get("spacing", "linear")
            if spacing == "log":
                if lo <= 0 or hi <= 0:
                    raise ScenarioError("log spacing needs from > 0 and to > 0", source, f"{where}.spacing")
                values = tuple(float(v) for v in np.geomspace(lo, hi, num))
            elif spacing == "linear":
                values = tuple(float(v) for v in np.linspace(lo, hi, num))
            else:
                raise ScenarioError(f"must be linear or log, got {spacing!r}", source, f"{where}.spacing")
        return Axis(params, values, relative=relative, log=a.get("spacing") == "log" or "step" in params,
                    where=where)
    for k in ("low", "high"):
        if k not in a:
            raise ScenarioError("is required", source, f"{where}.{k}")
    lo, hi = _number(source, f"{where}.low", a["low"]), _number(source, f"{where}.high", a["high"])
    if not hi > lo:
        raise ScenarioError(f"must be greater than low = {lo}", source, f"{where}.high")
    dist = a.get("distribution", "uniform")
    if dist not in ("uniform", "loguniform"):
        raise ScenarioError(f"must be uniform or loguniform, got {dist!r}", source, f"{where}.distribution")
    if dist == "loguniform" and lo <= 0:
        raise ScenarioError("loguniform needs low > 0", source, f"{where}.low")
    return Axis(params, low=lo, high=hi, distribution=dist, relative=relative,
                log=dist == "loguniform" or "step" in params, where=where)


MAX_PARSED = 10 ** 9
"""Most samples of a Monte Carlo block read from a study file; a study's size is refused by the memory its
points need (:func:`pptc.studies.check.check_size`), before they are drawn."""

MAX_GRID = 10 ** 7
"""Most values of one grid axis given by ``num`` (made when the file is read)."""

ENGINES = ("fmu", "batch")
"""How a study's points run: each a co-simulation of the FMUs (the reference), or many at once as
numpy arrays (:mod:`pptc.batch`, the project's own plant and controller only)."""

#: at most this many grid (or refinement) steps in one --find-max-step scan
MAX_STEP_GRID_LIMIT = 200


def _max_step(source, ms) -> dict:
    """The ``[find_max_step]`` table of study file ``source``, ``ms``, validated: ``{"low": s, "high": s,
    "ratio": r, "resolution": q}`` (floats, each given or its default).

    Raises
    ------
    ScenarioError
        Naming the key at fault.
    """
    if isinstance(ms, dict) and "digits" in ms:
        raise ScenarioError("is no longer used: the scan's density is find_max_step.ratio (grid) and "
                            "find_max_step.resolution (refinement)", source, "find_max_step.digits")
    out = tomlfile.numbers(source, "find_max_step", ms,
                           {"low": 1e-4, "high": 5e-2, "ratio": 1.25, "resolution": 0.01})
    if not out["low"] > 0:
        raise ScenarioError(f"must be > 0, got {out['low']!r}", source, "find_max_step.low")
    if not out["high"] > out["low"]:
        raise ScenarioError(f"must be greater than low = {out['low']!r}", source, "find_max_step.high")
    if not 1.0 < out["ratio"] <= 10.0:
        raise ScenarioError(f"must be in (1, 10], got {out['ratio']!r}", source, "find_max_step.ratio")
    if not 0.002 <= out["resolution"] <= 0.5:
        raise ScenarioError(f"must be in [0.002, 0.5] (steps are tried at 4 significant digits), "
                            f"got {out['resolution']!r}", source,
                            "find_max_step.resolution")
    grid = math.log(out["high"] / out["low"]) / math.log(out["ratio"])
    if grid > MAX_STEP_GRID_LIMIT:
        raise ScenarioError(f"{out['ratio']!r} makes {grid:.0f} grid steps from low to high (at most "
                            f"{MAX_STEP_GRID_LIMIT}); make it larger", source, "find_max_step.ratio")
    fine = math.log(out["ratio"]) / math.log(1.0 + out["resolution"])
    if fine > MAX_STEP_GRID_LIMIT:
        raise ScenarioError(f"{out['resolution']!r} makes {fine:.0f} "
                            f"refinement steps per grid interval (at most {MAX_STEP_GRID_LIMIT}); "
                            f"make it larger", source, "find_max_step.resolution")
    return out


def _run_parameters(source, base, value) -> dict:
    """``[run.parameters]``: ``instance.parameter = value`` (TOML dotted keys, or quoted), applied to
    the base scenario as ``pptc run --set`` applies its values (:meth:`Scenario.with_parameters`)."""
    tomlfile.table(source, "run.parameters", value)
    flat = {}
    for inst, params in value.items():
        if isinstance(params, dict):
            tomlfile.table(source, f"run.parameters.{inst}", params)
            flat.update({f"{inst}.{name}": v for name, v in params.items()})
        else:
            flat[inst] = params
    for name, v in flat.items():
        try:
            base.with_parameters({name: v}, label=source)
        except ScenarioError as exc:
            raise ScenarioError(exc.problem, source, f"run.parameters.{name}") from None
    return flat


def _run(source, base, data) -> dict:
    """The ``[run]`` table, validated against the base scenario: the keyword arguments of :class:`Study`."""
    run = _table(source, "run", data.get("run", {}), ("stop", "step", "order", "decimation", "keep_results",
                                                      "time_limit", "parameters", "engine"))
    stop = _number(source, "run.stop", run.get("stop", base.stop))
    step = _number(source, "run.step", run.get("step", base.step))
    order = run.get("order", base.order)
    tomlfile.check_experiment(source, base.start, stop, step, order,
                              {"start": "experiment.start", "stop": "run.stop", "step": "run.step", "order": "run.order"})
    base.with_overrides(step=step, stop=stop, order=order, label=source)
    decimation = tomlfile.check_decimation(source, "run.decimation", run.get("decimation", base.decimation))
    keep = tomlfile.boolean(source, "run.keep_results", run.get("keep_results", False))
    time_limit = run.get("time_limit")
    if time_limit is not None and tomlfile.time_limit_problem(_number(source, "run.time_limit", time_limit)):
        raise ScenarioError(tomlfile.time_limit_problem(time_limit) +  # type: ignore[operator]
                            " (seconds of wall time per point)", source, "run.time_limit")
    engine = run.get("engine", "fmu")
    if engine not in ENGINES:
        raise ScenarioError(f"must be one of {', '.join(map(repr, ENGINES))}, got "
                            f"{tomlfile.short(engine)}", source, "run.engine")
    return {"stop": stop, "step": step, "order": order, "decimation": decimation, "keep_results": keep,
            "time_limit": time_limit, "parameters": _run_parameters(source, base, run.get("parameters", {})),
            "engine": engine}


def _blocks(source, data) -> tuple:
    """The ``[[sweep]]`` and ``[[montecarlo]]`` blocks, validated (their size: :func:`pptc.studies.check.check_size`)."""
    blocks = []
    for kind in ("sweep", "montecarlo"):
        entries = data.get(kind, [])
        if not isinstance(entries, list):
            raise ScenarioError(f"must be an array of tables ([[{kind}]])", source, kind)
        for i, b in enumerate(entries):
            where = f"{kind}[{i}]"
            allowed = ("name", "axis") + (("samples", "seed") if kind == "montecarlo" else ())
            _table(source, where, b, allowed, ("axis",) + (("samples",) if kind == "montecarlo" else ()))
            axes = b["axis"]
            if not isinstance(axes, list) or not axes:
                raise ScenarioError(f"needs at least one [[{kind}.axis]]", source, f"{where}.axis")
            name = tomlfile.plain_name(source, f"{where}.name", b.get("name", f"{kind}{i + 1}"), "block name")
            samples, seed = 0, 0
            if kind == "montecarlo":
                samples, seed = b["samples"], b.get("seed", 0)
                tomlfile.positive_int(source, f"{where}.samples", samples, limit=MAX_PARSED)
                if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
                    raise ScenarioError(f"must be an integer in 0..2**63-1, got "
                                        f"{tomlfile.short(seed)}", source, f"{where}.seed")
            blocks.append(Block(kind, name, tuple(_axis(source, f"{where}.axis[{j}]", a, kind)
                                                  for j, a in enumerate(axes)), samples, seed))
    names = [b.name for b in blocks]
    if len(set(names)) != len(names):
        raise ScenarioError("two blocks have the same name", source, "sweep")
    return tuple(blocks)


def load_study(path, builtin_fmus=()) -> Study:
    """Read and validate a study file (the base scenario is loaded and validated too).

    The parameters it names are checked against the FMUs later, before any point runs
    (:func:`pptc.studies.check.check_parameters`): reading a study builds nothing.
    """
    path = Path(path)
    return parse_study(tomlfile.read_toml(path), path, builtin_fmus)


def parse_study(data: dict, path: Path, builtin_fmus=()) -> Study:
    """:func:`load_study` of a study's data (``path``: the file, for messages and relative paths)."""
    source = str(path)
    _table(source, "", data, ("name", "description", "scenario", "run", "sweep", "montecarlo", "find_max_step",
                              "criteria"), ("scenario",))
    scenario_path = (path.parent / _string(source, "scenario", data["scenario"])).resolve()
    base = load_scenario(scenario_path, builtin_fmus)
    run = _run(source, base, data)
    blocks = _blocks(source, data)
    max_step = _max_step(source, data.get("find_max_step", {}))
    criteria = parse_criteria(source, data.get("criteria", {}))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("must be a string", source, "description")
    name = tomlfile.plain_name(source, "name", data["name"], "study name") if "name" in data else stem_name(path)
    return Study(path, name, description, scenario_path, run["stop"], run["step"], run["order"], run["decimation"],
                 run["keep_results"], blocks, max_step, run["time_limit"], run["parameters"], criteria, run["engine"],
                 base.start)
