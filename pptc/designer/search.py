"""The search of a starting design on the batch engine (docs/design.md).

Each candidate of :func:`pptc.designer.rule.candidates` runs on the nominal plant and on ``draws``
draws of its hysteresis (hbar, iota, Lambda each within +-30 % of the description's, seeded), at the
sampling steps of :data:`pptc.designer.rule.STEPS` from the longest, until a candidate holds on every
point or the time budget is spent. A point holds when its run ends ``ok`` (the funnel kept over the
horizon) without chatter: with actuator limits, v's total variation at most :data:`CHATTER` times
the actuator's range per second. The best candidate holds on the most points; ties go to the lower
mean total variation of v (the least effort and chatter: holding the funnel is the specification,
a smaller error than it asks is not), then to the lower mean max |e1|/edge. A fresh set of draws (another seed) then
checks it: the share that holds is said and kept.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import InputError
from ..studies.tune_defaults import CHATTER
from .rule import STEPS, Candidate, candidates, known_design, random_candidates, three_digits
from .scenario_text import scenario_text

__all__ = ["DesignResult", "design", "CHATTER", "SPREAD", "BUDGET_S", "FRESH", "RANDOM", "SCREENED"]


SPREAD = 0.3
"""The hysteresis draws: hbar, iota and Lambda each a factor in [1 - SPREAD, 1 + SPREAD] of the nominal."""

FRESH = 32
"""Draws of the fresh check (another seed), besides the nominal plant."""

BUDGET_S = 120.0
"""The search's time budget: no new step or stage is tried after it (the fresh check runs all the same)."""

RANDOM = 800
"""Designs of the random search per step, screened on the nominal plant."""

SCREENED = 32
"""The best of the random search's screen, run on the draws."""

REFINE, REFINE_ROUNDS = 32, 3
"""Designs per refinement round near the best so far, and the rounds at most."""

VALIDATE, VALIDATION = 8, 32
"""The designs that held on every point of a step's search run on :data:`VALIDATION` other draws (seed + 2),
at most :data:`VALIDATE` of them; the one that holds on most is the step's design."""


@dataclass
class DesignResult:
    """What :func:`design` found: the scenario written and how it was chosen."""

    scenario: Path
    parameters: dict                 # the controller's parameters written
    step: float
    held: int                        # points of the search that held (of ``points``)
    points: int
    fresh_held: int                  # fresh draws that held (of ``fresh``)
    fresh: int
    seconds: float
    tried: list = field(default_factory=list)      # (step, best candidate, held, points) per step tried


def _check_settings(values: dict, n: int) -> None:
    """The design's values name controller parameters and make a valid controller (one line otherwise)."""
    from ..controller import controller_settings, generic_parameters, parameters_from_settings
    from ..names import hint

    table = controller_settings(generic_parameters(n))
    for name in values:
        if name not in table:
            raise InputError(f"--set controller.{name}: the controller of order {n} has no parameter {name!r}"
                             f"{hint(name, list(table))}")
    try:
        parameters_from_settings({**table, **values}, n)
    except (ValueError, TypeError) as exc:
        raise InputError(f"--set: {exc}") from None


def _draws(desc, count: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    nominal = {name: float(desc.hysteresis[name]) for name in ("hbar", "iota", "Lambda")}
    out = []
    for _ in range(count):
        out.append({f"plant.{name}": value * float(rng.uniform(1 - SPREAD, 1 + SPREAD))
                    for name, value in nominal.items()})
    return out


def _holds(row: dict, fixed: dict) -> bool:
    if row.get("status") != "ok":
        return False
    if fixed.get("limits_known"):
        tv = row.get("v_total_variation_per_s")
        return tv is not None and tv <= CHATTER * (fixed["v_max"] - fixed["v_min"])
    return True


def _evaluate(scenario_path: Path, scenario, designs: list[dict], draws: list[dict], step: float, stop: float,
              workers: int, fixed: dict) -> list[tuple[int, float, float]]:
    """Per design (its controller parameters): (points held, mean max ratio, mean total variation)."""
    from ..studies.batch_points import batch_setup
    from ..studies.batch_run import batch_rows
    from ..studies.points import PointSpec

    setup = batch_setup(scenario)
    if isinstance(setup, str):
        raise InputError(f"pptc design runs its search on the batch engine, which cannot run this plant: {setup}")
    decimation = max(1, int(round(1e-2 / step)))
    specs = [PointSpec(f"c{j}d{d}", "design", {}, {**{f"controller.{k}": v for k, v in params.items()}, **draw}, step,
                       stop, "gauss-seidel", decimation, False, str(scenario_path), str(scenario_path.parent / "points"))
             for j, params in enumerate(designs) for d, draw in enumerate([{}] + draws)]
    run = batch_rows(setup, scenario, specs, workers=workers)
    if isinstance(run, str):
        raise InputError(f"pptc design runs its search on the batch engine, which cannot run these points: {run}")
    rows: dict = {}
    for row in run():
        rows[row["point"]] = row
    out = []
    for j in range(len(designs)):
        mine = [rows[f"c{j}d{d}"] for d in range(len(draws) + 1)]
        ratios = [r["max_bound_ratio"] if isinstance(r.get("max_bound_ratio"), float) else 1e300 for r in mine]
        tvs = [r["v_total_variation_per_s"] if isinstance(r.get("v_total_variation_per_s"), float) else 1e300
               for r in mine]
        out.append((sum(_holds(r, fixed) for r in mine), float(np.mean(ratios)), float(np.mean(tvs))))
    return out


def design(plant, out, settings: dict | None = None, stop: float = 20.0, draws: int = 16, seed: int = 1,
           workers: int | None = None, log=print) -> DesignResult:
    """Search a starting design for the plant description ``plant`` and write it as the scenario ``out``.

    Parameters
    ----------
    plant, out : path-like
        The description file; the scenario file to write (its folder is made).
    settings : dict, optional
        Controller parameters given (``{"w2": 0.04, "yr_amplitude": 0.5}``): the funnel, the reference, or
        any design value, which then stays as given.
    stop : float
        The horizon of every run of the search and of the scenario, s.
    draws, seed : int
        Hysteresis draws per candidate, and their seed (the fresh check: :data:`FRESH` draws of ``seed + 1``).
    workers : int, optional
        Processes of the batch engine (default: the cores).

    Raises
    ------
    pptc.errors.PptcError
        A bad description, setting or folder (one line).
    """
    from ..config.scenario import load_scenario
    from ..fmubuild import BUILTIN_NAMES, load_plant_description

    started = time.monotonic()
    if not (isinstance(stop, (int, float)) and 10 * STEPS[0] <= stop <= 1e4):
        raise InputError(f"stop {stop}: must be in [{10 * STEPS[0]:g}, 10000] s (at least 10 of the longest step tried)")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise InputError(f"seed {seed!r}: must be an integer in 0..2**32-1")
    desc = load_plant_description(plant)
    n, settings = desc.order, dict(settings or {})
    from ..fmubuild.variants import CONTROLLER_ORDERS

    if n not in CONTROLLER_ORDERS:
        raise InputError(f"{plant}: the plant is of order {n}; the controller FMUs are of order "
                         f"{CONTROLLER_ORDERS.start}..{CONTROLLER_ORDERS.stop - 1}")
    fixed = {**known_design(desc, log), **settings}
    _check_settings(fixed, n)
    out = Path(out)
    workers = workers or max(1, os.cpu_count() or 1)
    with tempfile.TemporaryDirectory(prefix="pptc-design-") as tmp:
        tried, best = _search(Path(tmp), plant, desc, fixed, settings, stop, _draws(desc, draws, seed), workers,
                              started, log, seed)
        params, held, points, step, search_path = best
        fresh_held = _evaluate(search_path, load_scenario(search_path, BUILTIN_NAMES), [params],
                               _draws(desc, FRESH, seed + 1), step, stop, workers, fixed)[0][0]
    result = DesignResult(out, params, step, held, points, fresh_held, FRESH + 1, time.monotonic() - started, tried)
    _write(result, desc, plant, stop)
    log(f"written: {out} (fresh check: holds on {fresh_held} of {FRESH + 1} points; {result.seconds:.1f} s)")
    return result


def _search(tmp: Path, plant, desc, fixed: dict, settings: dict, stop: float, draw_set: list, workers: int,
            started: float, log, seed: int = 1) -> tuple[list, tuple]:
    """The search of each step of :data:`STEPS` (:class:`_StepSearch`) from the longest, until a design holds
    on every point or the budget is spent: the steps tried, and the best ``(parameters, held, points, step,
    its search scenario)``."""
    n, points = desc.order, len(draw_set) + 1
    tried: list = []
    best: tuple | None = None
    for step in STEPS:
        if best is not None and (best[1] == best[2] or time.monotonic() - started > BUDGET_S):
            break
        scenario_path = tmp / f"search-{len(tried)}.toml"
        scenario = _search_scenario(scenario_path, plant, n, fixed, stop, step)
        search = _StepSearch(scenario_path, scenario, n, fixed, settings, draw_set, step, stop, workers, started, log,
                             _draws(desc, VALIDATION, seed + 2))
        candidate, score, params = search.run(seed + len(tried))
        tried.append((step, candidate, score[0], points))
        if best is None or score[0] > best[1]:
            best = (params, score[0], points, step, scenario_path)
    assert best is not None                 # STEPS is not empty
    return tried, best


@dataclass
class _StepSearch:
    """The search at one step: the grid; where its best does not hold on every point, the random search
    (:data:`RANDOM` designs screened on the nominal plant, the :data:`SCREENED` best on the draws); then up
    to :data:`REFINE_ROUNDS` rounds of :data:`REFINE` designs near the best so far, while none holds on every
    point and the budget lasts."""

    path: Path
    scenario: Any
    n: int
    fixed: dict
    settings: dict
    draws: list
    step: float
    stop: float
    workers: int
    started: float
    log: Callable[..., object]
    validation: list = field(default_factory=list)    # the validation draws
    pool: list = field(default_factory=list)          # (score, candidate, parameters)

    def run(self, seed: int) -> tuple:
        """The step's best ``(candidate, score, parameters)``; score: (held, mean ratio, mean total variation)."""
        self._stage("grid", candidates(self.n))
        searched = all(f"k{i}" in self.settings for i in range(1, self.n + 1))
        rng = np.random.default_rng([seed, 37])
        if not searched and self._open():
            screened = _screened(self.path, self.scenario, self.n, random_candidates(self.n, RANDOM, seed), self.fixed,
                                 self.settings, self.step, self.stop, self.workers)
            self._stage(f"random search ({RANDOM} screened, best {len(screened)} on the draws)", screened)
        for round_ in range(REFINE_ROUNDS if not searched else 0):
            if not self._open():
                break
            self._stage(f"refinement {round_ + 1} ({REFINE} near the best)", self._near_best(rng))
        score, candidate, params = min(self.pool, key=lambda e: _rank(e[0]))
        if score[0] == len(self.draws) + 1 and self.validation:
            return self._validated()
        return candidate, score, params

    def _validated(self) -> tuple:
        """Of the designs that held on every point, the :data:`VALIDATE` best run on the validation draws;
        the one that holds on most of them (then by :func:`_rank`) is the step's design."""
        full = len(self.draws) + 1
        holders = sorted((e for e in self.pool if e[0][0] == full), key=lambda e: _rank(e[0]))
        unique = list({e[1]: e for e in holders}.values())[:VALIDATE]
        scores = _evaluate(self.path, self.scenario, [e[2] for e in unique], self.validation, self.step, self.stop,
                           self.workers, self.fixed)
        j = min(range(len(unique)), key=lambda i: (-scores[i][0],) + _rank(unique[i][0])[1:])
        self.log(f"h = {self.step:g} s, validation ({len(unique)} that held on {len(self.validation)} other draws): "
                 f"best {unique[j][1].text()}: holds on {scores[j][0]} of {len(self.validation) + 1}")
        return unique[j][1], unique[j][0], unique[j][2]

    def _open(self) -> bool:
        best = min(self.pool, key=lambda e: _rank(e[0]))[0]
        return best[0] < len(self.draws) + 1 and time.monotonic() - self.started <= BUDGET_S

    def _stage(self, what: str, grid: list) -> None:
        designs = [{**self.fixed, **c.parameters(self.n), **self.settings} for c in grid]
        scores = _evaluate(self.path, self.scenario, designs, self.draws, self.step, self.stop, self.workers, self.fixed)
        self.pool += list(zip(scores, grid, designs))
        j = min(range(len(grid)), key=lambda i: _rank(scores[i]))
        self.log(f"h = {self.step:g} s, {what}: best {grid[j].text()}: holds on {scores[j][0]} of "
                 f"{len(self.draws) + 1} points (mean max |e1|/edge {scores[j][1]:.3g}, mean v total variation "
                 f"{scores[j][2]:.4g} /s)")

    def _near_best(self, rng) -> list:
        """:data:`REFINE` designs around the 4 best so far: each gain and the rate times exp(N(0, 0.4^2))."""
        parents = [e[1] for e in sorted(self.pool, key=lambda e: _rank(e[0]))[:4]]
        out = []
        for j in range(REFINE):
            parent = parents[j % len(parents)]
            gains = tuple(three_digits(k * math.exp(rng.normal(0.0, 0.4))) for k in parent.k)
            out.append(Candidate(gains, three_digits(parent.r * math.exp(rng.normal(0.0, 0.4)))))
        return out


def _rank(score: tuple) -> tuple:
    """The order of designs: the most points held, then the least mean v total variation, then the least
    mean max |e1|/edge."""
    return (-score[0], score[2], score[1])


def _search_scenario(path: Path, plant, n: int, fixed: dict, stop: float, step: float):
    from ..config.scenario import load_scenario
    from ..fmubuild import BUILTIN_NAMES

    path.write_text(scenario_text("design-search", str(Path(plant).resolve()), n, fixed, stop, step, []))
    return load_scenario(path, BUILTIN_NAMES)


def _screened(scenario_path: Path, scenario, n: int, grid: list, fixed: dict, settings: dict, step: float,
              stop: float, workers: int) -> list:
    """The :data:`SCREENED` best of ``grid`` on the nominal plant alone: of those that held, half with the
    least v total variation (the least chatter), half with the least max |e1|/edge (the widest margin to
    the funnel, which a draw of the hysteresis eats into)."""
    designs = [{**fixed, **c.parameters(n), **settings} for c in grid]
    scores = _evaluate(scenario_path, scenario, designs, [], step, stop, workers, fixed)
    by_effort = sorted(range(len(grid)), key=lambda i: (-scores[i][0], scores[i][2], scores[i][1]))
    by_margin = sorted(range(len(grid)), key=lambda i: (-scores[i][0], scores[i][1], scores[i][2]))
    chosen: list[int] = []
    for i in (j for pair in zip(by_effort, by_margin) for j in pair):
        if i not in chosen and len(chosen) < SCREENED:
            chosen.append(i)
    return [grid[i] for i in chosen]


def _write(result: DesignResult, desc, plant, stop: float) -> None:
    import os.path

    out = result.scenario
    plant_ref = os.path.relpath(Path(plant).resolve(), out.resolve().parent)
    header = [f"A starting design for {desc.name} (pptc design {plant_ref}): docs/design.md.",
              f"Searched on the batch engine at h = {result.step:g} s: held on {result.held} of {result.points} points "
              f"(the nominal plant and draws of +-{int(SPREAD * 100)} % hysteresis);",
              f"a fresh check (the nominal plant and {FRESH} other draws) held on {result.fresh_held} of "
              f"{result.fresh}."]
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(scenario_text(out.stem, plant_ref, desc.order, result.parameters, stop, result.step, header))
    except OSError as exc:
        from ..errors import OutputError

        raise OutputError(f"cannot write the scenario: {exc.strerror or exc}", out) from None
