"""``pptc tune``: search a design's parameters on the batch engine, every design on every draw of the plant.

The search is scipy's differential evolution (:func:`scipy.optimize.differential_evolution`,
``vectorized=True``): each generation's designs are evaluated together, every design on every draw
of the robustness set, as one batch (:mod:`pptc.batch`; the draws of one design are linked, so the
first draw that fails ends them all). Why differential evolution: scipy is already a dependency, it
takes a whole population per call, keeps every design within the bounds, and needs no smooth
objective - half the designs of an early generation break the funnel, and those get a penalty, not
a gradient. Same seed, same designs, same result (the batch engine's values do not depend on how
the points are cut into chunks; a batch is cut between designs, so a design's linked draws end
together on whichever worker, local or Dask, runs them: :func:`_design_parts`). A time budget holds
within a generation (:class:`_Generations`), and a journal replays the batches a search evaluated
before (:mod:`pptc.studies.tune_journal`).

A design's value (lower is better), from its runs on the draws:

- it holds (every draw ends ``ok`` inside the funnel and meets the ``[criteria]``): the weighted sum
  of the objective's metrics per draw, then the mean (or the max) over the draws;
- a draw breaks the funnel or fails: ``PENALTY * (2 - f)``, f the fraction of the horizon it held
  (the designs that hold longer are better);
- the funnel holds but a criterion does not: ``PENALTY * (1 + excess)``, excess the summed relative
  excesses over the bounds (capped at 1).

Parameters with ``scale = "log"`` are searched in log10.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..config.criteria import unmet_criteria
from .tune_defaults import scenario_starts, with_actuator_criteria
from ..config.scenario import load_scenario
from ..errors import InputError, ScenarioError
from .batch_points import INTEGER_SETTINGS, batch_reason, batch_setup, group_points
from .batch_run import point_summary, unmeasured
from .check import check_parameters
from .points import PointSpec

if TYPE_CHECKING:
    from ..config.scenario import Scenario
    from ..config.study import Point
    from ..config.tune import Tune
    from .batch_points import BatchSetup
    from .tune_pool import TunePool

__all__ = ["TuneContext", "DesignValue", "check_tune", "evaluate_designs", "search", "journal_values", "PENALTY"]

PENALTY = 1e6
"""The value of a design that does not hold (see the module docstring)."""


@dataclass
class TuneContext:
    """A tuning checked against its FMUs: the base scenario, the draws, where the search starts."""

    tune: Tune
    scenario: Scenario
    setup: BatchSetup
    draws: list[Point]              # one per draw
    defaults: dict                  # tuned parameter -> the FMU's default


@dataclass
class DesignValue:
    """A design's value and what it comes from."""

    values: dict                    # tuned parameter -> value
    objective: float
    holds: bool
    failed_draws: int
    held_fraction: float            # of the horizon, on the draw that failed first (1 when it holds)
    metrics: dict = field(default_factory=dict)     # metric -> mean over the draws (when every draw ran to the end)
    worst: dict = field(default_factory=dict)       # metric -> max over the draws
    reason: str = ""


def check_tune(tune, builtin_fmus=()) -> TuneContext:
    """Check every parameter the tuning names against its FMUs, and that the batch engine can run it.

    Raises
    ------
    ScenarioError
        A parameter that is not a real parameter of its FMU (naming the tuning file's key).
    InputError
        A base scenario the batch engine cannot run (the reason in one line).
    """
    study = tune.study
    known = check_parameters(study, builtin_fmus)
    defaults = {}
    for entry in tune.parameters:
        for name in entry.parameters:
            known.check(name, f"{entry.where}.parameter")
            inst, _, var = name.partition(".")
            variable = known.variables(inst)[var]
            if variable.type != "Real" or INTEGER_SETTINGS.match(var):
                raise ScenarioError(f"{name} is an {variable.type} parameter: pptc tune searches real numbers (tune "
                                    f"it with a study)", tune.source, f"{entry.where}.parameter")
            defaults[name] = float(variable.start) if variable.start is not None else None
    scenario = load_scenario(study.scenario_path, builtin_fmus).with_overrides(
        step=study.step, stop=study.stop, order=study.order, decimation=study.decimation)
    reason = batch_reason(scenario)
    if reason is not None:
        raise InputError(f"{tune.source}: pptc tune runs its designs on the batch engine, which cannot run "
                         f"{study.scenario_path.name}: {reason}")
    setup = batch_setup(scenario)
    assert not isinstance(setup, str)           # batch_reason found none
    defaults.update(scenario_starts(scenario, defaults))     # a design's scenario is where the search starts
    return TuneContext(with_actuator_criteria(tune, setup), scenario, setup, study.points(known.nominal), defaults)


def _specs(ctx: TuneContext, designs: list[dict]) -> tuple[list, dict]:
    study = ctx.tune.study
    specs, linked = [], {}
    for d, design in enumerate(designs):
        for r, draw in enumerate(ctx.draws):
            point = f"{d}:{r}"
            specs.append(PointSpec(point, "draws", {}, {**draw.parameters, **design}, draw.step, study.stop,
                                   study.order, study.decimation, False, str(study.scenario_path), "",
                                   run_parameters=dict(study.parameters)))
            linked[point] = d
    return specs, linked


TIMED_PARTS = 2
"""Chunks per worker at least in a generation of a search with a time budget (``seconds``): when the
budget runs out, the chunks that ended are kept, so smaller chunks keep more of the generation."""


def _design_parts(problems: list, workers: int, timed: bool) -> list:
    """The problems cut into chunks between designs (a design's draws stay in one chunk: its linked
    draws end together, whatever the chunking): about as many as :func:`pptc.batch.chunks` would cut
    (one per worker, more where memory asks), at least :data:`TIMED_PARTS` per worker when ``timed``.
    Where memory asks for more chunks than there are designs, :func:`pptc.batch.chunks`' own."""
    from ..batch import chunks

    parts = []
    for problem in problems:
        natural = chunks(problem, parts=workers)
        labels = problem.linked or list(range(problem.size))
        starts = [i for i in range(problem.size) if i == 0 or labels[i] != labels[i - 1]]
        if len(natural) > len(starts):      # a chunk of one design would keep more than a chunk may
            parts += natural
            continue
        count = max(TIMED_PARTS * workers, len(natural)) if timed else len(natural)
        picks = np.linspace(0, len(starts), min(count, len(starts)) + 1).round().astype(int)
        bounds = [starts[k] for k in picks[:-1]] + [problem.size]
        parts += [problem.take(range(a, b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    return parts


def evaluate_designs(ctx: TuneContext, designs: list[dict], pool: TunePool,
                     deadline: float | None = None, one: bool = False) -> list[DesignValue | None]:
    """Every design on every draw (one batch), and its value (module docstring).

    ``deadline`` (a :func:`time.monotonic` time): once it has passed, the chunks still running are
    stopped and those not started dropped (:meth:`pptc.studies.tune_pool.TunePool.run`); a design
    whose draws did not all run is None. ``one``: the first chunk is waited for whatever the deadline.
    """
    specs, linked = _specs(ctx, designs)
    grouped = group_points(ctx.setup, ctx.scenario, specs, linked)
    if isinstance(grouped, str):
        raise InputError(f"{ctx.tune.source}: {grouped}")
    problems, refused = grouped
    parts = _design_parts(problems, pool.workers, deadline is not None)
    ends: dict = {}
    for result, _ in pool.run(parts, deadline, one):
        ends.update(result)
    label = ctx.scenario.analysis[0].label
    draws = len(ctx.draws)
    return [_value(ctx, d, design, ends, refused, label)
            if all(f"{d}:{r}" in ends or f"{d}:{r}" in refused for r in range(draws)) else None
            for d, design in enumerate(designs)]


def _value(ctx: TuneContext, d: int, design: dict, ends: dict, refused: dict, label: str) -> DesignValue:
    tune, study = ctx.tune, ctx.tune.study
    horizon = study.stop - ctx.scenario.start
    summaries = []
    for r in range(len(ctx.draws)):
        point = f"{d}:{r}"
        if point in refused:
            return DesignValue(design, PENALTY * 2.0, False, len(ctx.draws), 0.0, reason=refused[point])
        summaries.append(point_summary(ends[point], label, 0.0, unmeasured(ctx.scenario))
                         if ends[point]["status"] != "stopped"
                         else {"status": "stopped", "t_end": ends[point]["t_end"]})
    failed = [s for s in summaries if s["status"] != "ok" or not (s.get("max_bound_ratio") or 0.0) < 1.0]
    if failed:
        held = min((s["t_end"] - ctx.scenario.start) / horizon for s in failed)
        first = next((s for s in failed if s["status"] != "stopped"), failed[0])
        return DesignValue(design, PENALTY * (2.0 - held), False, sum(s["status"] != "stopped" for s in failed),
                           held, reason=f"{first['status']} at t = {first['t_end']:.6g} s")
    metrics = {k: [s[k] for s in summaries] for k in tune.objective}
    worst = {k: max((s.get(k) or 0.0) for s in summaries) for k in ("max_bound_ratio",) + tuple(tune.objective)}
    unmet = [u for s in summaries for u in unmet_criteria(study.criteria, s)] if study.criteria else []
    if unmet:
        excess = sum(max(0.0, max((s.get(m) or 0.0) for s in summaries) / bound - 1.0)
                     for m, bound in study.criteria.items())
        return DesignValue(design, PENALTY * (1.0 + min(1.0, excess)), False, 0, 1.0, worst=worst,
                           reason="criteria: " + ", ".join(sorted(set(unmet))))
    per_draw = [sum(w * (s[k] if s[k] is not None else math.inf) for k, w in tune.objective.items()) for s in summaries]
    value = float(np.mean(per_draw)) if tune.over_draws == "mean" else max(per_draw)
    return DesignValue(design, value, True, 0, 1.0, {k: float(np.mean(v)) for k, v in metrics.items()}, worst)


@dataclass
class SearchResult:
    """What :func:`search` found: the best design, every design evaluated, and why it stopped."""

    best: DesignValue
    history: list                   # (generation, DesignValue) of every design evaluated, in order
    generations: int
    evaluations: int
    seconds: float
    stopped: str                    # "converged", "evaluations" or "seconds"
    start: dict                     # the design the search started from
    note: str = ""                  # the time budget ran out within a generation: how much of it ran
    replayed: int = 0               # designs read back from the journal, not evaluated again


def journal_values(journal, batch: str, designs: list[dict]) -> list[DesignValue] | None:
    """The values of ``designs`` as the journal (:class:`pptc.studies.tune_journal.Journal`, or None)
    holds them for batch ``batch``, or None: they are to be evaluated."""
    held = journal.replay(batch, designs) if journal is not None else None
    if held is None:
        return None
    return [DesignValue(**{**fields, "values": design}) for fields, design in zip(held, designs)]


class _OutOfTime(Exception):
    """The time budget ran out within a generation (what it evaluated is kept)."""


def _transforms(entries):
    """``(to_unit, from_unit)``: design values <-> the optimizer's coordinates (log10 where log)."""
    def to_unit(value, entry):
        return math.log10(value) if entry.log else value

    def from_unit(x, entry):
        return float(10.0 ** float(x)) if entry.log else float(x)
    return to_unit, from_unit


class _Generations:
    """The objective scipy calls once a generation (every design of it at once), and its callback."""

    def __init__(self, ctx: TuneContext, pool: TunePool, design_of, history: list, progress, budget: int,
                 population: int, limit: float | None, journal=None) -> None:
        self.ctx, self.pool, self.design_of, self.history, self.progress = ctx, pool, design_of, history, progress
        self.budget, self.population, self.journal = budget, population, journal
        self.generation, self.calls, self.replayed = 0, 0, 0
        self.best: DesignValue | None = None
        self.stopped, self.note = "converged", ""
        self.began = time.monotonic()
        self.deadline = None if limit is None else self.began + limit

    def __call__(self, xs) -> np.ndarray:      # xs: (parameters, designs)
        designs = [self.design_of(xs[:, j]) for j in range(xs.shape[1])]
        held = journal_values(self.journal, str(self.calls), designs)
        values: list[DesignValue | None] = list(held) if held is not None else \
            evaluate_designs(self.ctx, designs, self.pool, self.deadline, one=self.best is None)
        self.replayed += len(held or ())
        kept = [v for v in values if v is not None]
        for value in kept:
            self.history.append((self.generation, value))
            if self.best is None or value.objective < self.best.objective:
                self.best = value
        if len(kept) < len(values):
            self.stopped = "seconds"
            self.note = (f"the time budget ran out within generation {self.generation}: {len(kept)} of its "
                         f"{len(values)} designs evaluated (kept)")
            raise _OutOfTime
        if self.journal is not None:
            self.journal.record(str(self.calls), designs, [dataclasses.asdict(v) for v in kept])
        self.calls += 1
        return np.array([v.objective for v in kept])

    def callback(self, intermediate_result) -> bool:   # scipy passes an OptimizeResult to a parameter of this name
        self.generation += 1
        self.progress(self.generation, self.best, len(self.history))
        if len(self.history) + self.population > self.budget:
            self.stopped = "evaluations"
            return True
        if self.deadline is not None and time.monotonic() > self.deadline:
            self.stopped = "seconds"
            return True
        return False


def search(ctx: TuneContext, pool: TunePool, progress=lambda generation, best, evaluations: None,
           evaluations: int | None = None, seconds: float | None = None, history: list | None = None,
           journal=None) -> SearchResult:
    """Differential evolution over the tuned parameters (module docstring), from the start design.

    ``progress(generation, best DesignValue, evaluations)`` after every generation; ``evaluations``
    and ``seconds`` override the tuning's budget (the time is checked within a generation too: one
    the budget runs out in stops there, its designs evaluated so far kept, and the result's ``note``
    says so). ``history``: the list the designs evaluated are appended to as they are, ``(generation,
    DesignValue)`` (kept by the caller when the search is interrupted). ``journal``: a
    :class:`pptc.studies.tune_journal.Journal` that records every generation, and gives back those it
    holds instead of evaluating them again (the same designs, the same values: a resumed search
    goes the same way as an uninterrupted one).
    """
    from scipy.optimize import differential_evolution

    from ..config.tune import generation_size, start_value

    entries = ctx.tune.parameters
    to_unit, from_unit = _transforms(entries)
    bounds = [(to_unit(e.low, e), to_unit(e.high, e)) for e in entries]
    start = {e.label: start_value(e, ctx.defaults.get(e.parameters[0])) for e in entries}  # type: ignore[arg-type]
    x0 = [to_unit(start[e.label], e) for e in entries]
    budget = evaluations or ctx.tune.evaluations
    multiplier = generation_size(ctx.tune.population, len(entries)) // len(entries)

    def design_of(x) -> dict:
        return {name: from_unit(xi, e) for xi, e in zip(x, entries) for name in e.parameters}

    gens = _Generations(ctx, pool, design_of, [] if history is None else history, progress, budget,
                        multiplier * len(entries), seconds if seconds is not None else ctx.tune.seconds, journal)
    try:
        differential_evolution(gens, bounds, strategy="best1bin", maxiter=max(1, budget // gens.population),
                               popsize=multiplier, tol=1e-3, mutation=(0.5, 1.0), recombination=0.7,
                               seed=ctx.tune.seed, callback=gens.callback, polish=False, init="latinhypercube",
                               x0=x0, updating="deferred", vectorized=True)
    except _OutOfTime:
        pass
    assert gens.best is not None                # a generation evaluates a design at least
    return SearchResult(gens.best, gens.history, gens.generation, len(gens.history), time.monotonic() - gens.began,
                        gens.stopped, design_of(x0), gens.note, gens.replayed)
