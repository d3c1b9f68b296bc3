"""Tuning files: what ``pptc tune`` searches, for what, and on which draws of the plant, as TOML data.

::

    name = "tune-example4"
    scenario = "example4.toml"          # the base scenario, relative to this file
    seed = 1                            # same seed, same result

    [run]                               # as a study's [run] (stop, step, decimation, parameters)
    stop = 20.0

    [[tune]]                            # a parameter to tune (or a list of them, set to one value)
    parameter = "controller.k1"
    low = 1.0
    high = 300.0
    scale = "log"                       # or "linear" (default)
    start = 2.0                         # optional: the FMU's default (the generic design) otherwise

    [objective]                         # a weighted sum of summary metrics, per draw
    rms_e1_last_10s = 1.0
    max_abs_v = 1e-4
    over_draws = "mean"                 # the designs' value: the mean over the draws, or "max"

    [robustness]                        # the draws of the plant, as a study's [[montecarlo]] block
    samples = 32
    seed = 1
    [[robustness.axis]]
    parameter = "plant.iota"
    low = 0.7
    high = 1.3
    relative = true

    [criteria]                          # optional: upper bounds, as a study's (every draw must meet them)
    max_abs_v = 500.0

    [budget]                            # when to stop: whichever comes first
    evaluations = 4000                  # designs evaluated (each on every draw)
    seconds = 540
    population = 24                     # designs per generation

    [check]                             # optional
    fmu_draws = 8                       # fresh draws also run through the FMU co-simulation (0: none)

Unknown keys are errors (:class:`pptc.errors.ScenarioError`, ``file: key.path: problem``). The draws,
the base scenario and the criteria are read as a study (:func:`pptc.config.study.parse_study`), so
they mean what they mean in a study file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import ScenarioError
from . import tomlfile
from .criteria import CRITERIA
from .scenario import stem_name
from .study import Study, parse_study

__all__ = ["Tune", "TunedParameter", "load_tune", "OBJECTIVE_METRICS", "MAX_EVALUATIONS", "MAX_GENERATION_POINTS",
           "generation_size", "DEFAULT_FMU_DRAWS"]

OBJECTIVE_METRICS = CRITERIA
"""The metrics an objective may weigh (summary.json's per-loop metrics, ``violation_time`` aside)."""

DEFAULT_OBJECTIVE = {"rms_e1_last_10s": 1.0, "v_total_variation_per_s": 1e-5}
"""The objective of a tuning without ``[objective]``: the tracking error, and chatter (v's total
variation per second; 1e-5 weighs 1000 units of v per second as 0.01 of RMS error)."""

MAX_EVALUATIONS = 1_000_000
"""At most this many designs in one tuning (each runs on every draw)."""

MAX_GENERATION_POINTS = 100_000
"""At most this many points in one generation (its designs x the draws, one batch), checked before
anything runs: a generation is one batch held in memory with its rows (about 4 kB a point in the
study's process, docs/performance.md), so 100,000 points stay near 0.4 GB, under the batch engine's
memory budget on any machine this runs on."""


def generation_size(population: int, tuned: int) -> int:
    """The designs of one generation: ``population`` rounded up to a multiple of the ``tuned`` values
    (differential evolution's population is a multiple of the dimension)."""
    return max(1, math.ceil(population / tuned)) * tuned


@dataclass(frozen=True)
class TunedParameter:
    """One ``[[tune]]`` entry: the parameters set to one value, its bounds, scale and start."""

    parameters: tuple[str, ...]
    low: float
    high: float
    log: bool
    start: float | None
    where: str

    @property
    def label(self) -> str:
        return "+".join(self.parameters)


@dataclass(frozen=True)
class Tune:
    """A validated tuning file."""

    source: Path
    name: str
    study: Study                        # the base scenario, [run], the draws (one Monte-Carlo block) and [criteria]
    parameters: tuple[TunedParameter, ...]
    objective: dict                     # metric -> weight
    over_draws: str                     # "mean" or "max"
    evaluations: int
    seconds: float | None
    population: int
    seed: int
    fmu_draws: int = 8                  # [check] fmu_draws: fresh draws also run through the FMUs


DEFAULT_FMU_DRAWS = 8
"""Fresh draws also checked through the FMU co-simulation when ``[check] fmu_draws`` is not given."""

MAX_FMU_DRAWS = 10_000
"""At most this many fresh draws through the FMUs (``[check] fmu_draws``): each is a co-simulation."""


def _check_table(source, value) -> int:
    tomlfile.table(source, "check", value, ("fmu_draws",))
    draws = value.get("fmu_draws", DEFAULT_FMU_DRAWS)
    if isinstance(draws, bool) or not isinstance(draws, int) or not 0 <= draws <= MAX_FMU_DRAWS:
        raise ScenarioError(f"must be an integer in 0..{MAX_FMU_DRAWS}, got {tomlfile.short(draws)}", source,
                            "check.fmu_draws")
    return draws


def _study_problem(exc: ScenarioError) -> ScenarioError:
    """A study's message about the draws, named as the tuning file names them."""
    key = exc.key.replace("montecarlo[0]", "robustness") if isinstance(exc.key, str) else exc.key
    return ScenarioError(exc.problem, exc.file, key)


def _parameter(source, where, entry, robust: set) -> TunedParameter:
    tomlfile.table(source, where, entry, ("parameter", "low", "high", "scale", "start"), ("parameter", "low", "high"))
    names = entry["parameter"]
    names = (names,) if isinstance(names, str) else tuple(names) if isinstance(names, list) else ()
    if not names or not all(isinstance(p, str) and "." in p for p in names):
        raise ScenarioError("must be instance.parameter or a list of them", source, f"{where}.parameter")
    for name in names:
        if name in robust:
            raise ScenarioError(f"{name} is drawn in [robustness]: it cannot be tuned", source, f"{where}.parameter")
    low, high = (tomlfile.number(source, f"{where}.{k}", entry[k]) for k in ("low", "high"))
    if not high > low:
        raise ScenarioError(f"must be greater than low = {low}", source, f"{where}.high")
    scale = entry.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise ScenarioError(f"must be linear or log, got {tomlfile.short(scale)}", source, f"{where}.scale")
    if scale == "log" and not low > 0:
        raise ScenarioError("a log scale needs low > 0", source, f"{where}.low")
    start = entry.get("start")
    if start is not None:
        start = tomlfile.number(source, f"{where}.start", start)
        if not low <= start <= high:
            raise ScenarioError(f"must be within low..high ({low}..{high}), got {start}", source, f"{where}.start")
    return TunedParameter(names, low, high, scale == "log", start, where)


def _objective(source, value) -> tuple[dict, str]:
    tomlfile.table(source, "objective", value, OBJECTIVE_METRICS + ("over_draws",))
    weights = {}
    for metric in OBJECTIVE_METRICS:
        if metric in value:
            weight = tomlfile.number(source, f"objective.{metric}", value[metric])
            if weight < 0:
                raise ScenarioError(f"a weight must be >= 0, got {weight}", source, f"objective.{metric}")
            weights[metric] = weight
    if not any(w > 0 for w in weights.values()):
        raise ScenarioError(f"needs at least one weight > 0 (metrics: {', '.join(OBJECTIVE_METRICS)})", source,
                            "objective")
    over = value.get("over_draws", "mean")
    if over not in ("mean", "max"):
        raise ScenarioError(f"must be mean or max, got {tomlfile.short(over)}", source, "objective.over_draws")
    return weights, over


def _budget(source, value) -> tuple[int, float | None, int]:
    tomlfile.table(source, "budget", value, ("evaluations", "seconds", "population"))
    evaluations = value.get("evaluations", 2000)
    tomlfile.positive_int(source, "budget.evaluations", evaluations, limit=MAX_EVALUATIONS)
    seconds = value.get("seconds")
    if seconds is not None and tomlfile.time_limit_problem(tomlfile.number(source, "budget.seconds", seconds)):
        raise ScenarioError(tomlfile.time_limit_problem(seconds), source, "budget.seconds")  # type: ignore[arg-type]
    population = value.get("population", 24)
    tomlfile.positive_int(source, "budget.population", population, limit=10_000)
    if population < 5:
        raise ScenarioError(f"must be at least 5 (differential evolution), got {population}", source,
                            "budget.population")
    return evaluations, seconds, population


def load_tune(path, builtin_fmus=()) -> Tune:
    """Read and validate a tuning file (its base scenario too; the parameters are checked against the
    FMUs later, before anything runs: :func:`pptc.studies.tune.check_tune`)."""
    path = Path(path)
    source = str(path)
    data = tomlfile.read_toml(path)
    tomlfile.table(source, "", data, ("name", "scenario", "seed", "run", "tune", "objective", "robustness", "criteria",
                                      "budget", "check"), ("scenario", "tune", "robustness"))
    robustness = data["robustness"]
    tomlfile.table(source, "robustness", robustness, ("samples", "seed", "axis"), ("samples", "axis"))
    if isinstance(data.get("run"), dict) and "engine" in data["run"]:
        raise ScenarioError("a tuning always runs on the batch engine (and checks on the FMUs)", source, "run.engine")
    study_data = {"scenario": data["scenario"], "run": data.get("run", {}), "criteria": data.get("criteria", {}),
                  "montecarlo": [{"name": "draws", **robustness}]}
    study_data["name"] = tomlfile.plain_name(source, "name", data["name"], "tuning name") if "name" in data \
        else stem_name(path)
    try:
        study = parse_study(study_data, path, builtin_fmus)
    except ScenarioError as exc:
        raise _study_problem(exc) from None
    entries = data["tune"]
    if not isinstance(entries, list) or not entries:
        raise ScenarioError("needs at least one [[tune]] entry", source, "tune")
    robust = {p for axis in study.blocks[0].axes for p in axis.parameters}
    parameters = tuple(_parameter(source, f"tune[{i}]", e, robust) for i, e in enumerate(entries))
    names = [p for entry in parameters for p in entry.parameters]
    if len(set(names)) != len(names):
        raise ScenarioError("a parameter is tuned twice", source, "tune")
    objective, over = _objective(source, data.get("objective", DEFAULT_OBJECTIVE))
    evaluations, seconds, population = _budget(source, data.get("budget", {}))
    designs, draws = generation_size(population, len(parameters)), study.blocks[0].samples
    if designs * draws > MAX_GENERATION_POINTS:
        raise ScenarioError(f"a generation of {designs} designs on {draws} draws (robustness.samples) is "
                            f"{designs * draws} points, over the {MAX_GENERATION_POINTS} one generation may run: "
                            f"lower budget.population or robustness.samples", source, "budget.population")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ScenarioError(f"must be an integer in 0..2**32-1, got {tomlfile.short(seed)}", source, "seed")
    return Tune(path, study.name, study, parameters, objective, over, evaluations, seconds, population, seed,
                _check_table(source, data.get("check", {})))


def start_value(entry: TunedParameter, default: float) -> float:
    """Where the search starts for ``entry``: its ``start``, else ``default`` (the FMU's) clipped into the bounds."""
    value = entry.start if entry.start is not None else default
    if value is None or not math.isfinite(value):
        value = math.sqrt(entry.low * entry.high) if entry.log else 0.5 * (entry.low + entry.high)
    return min(max(float(value), entry.low), entry.high)
