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

import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .rule import STEPS, Candidate, candidates, known_design
from .scenario_text import scenario_text

__all__ = ["DesignResult", "design", "CHATTER", "SPREAD", "BUDGET_S", "FRESH"]

CHATTER = 50.0
"""Largest total variation of v per second, in actuator ranges (v_max - v_min): above it a design chatters."""

SPREAD = 0.3
"""The hysteresis draws: hbar, iota and Lambda each a factor in [1 - SPREAD, 1 + SPREAD] of the nominal."""

FRESH = 32
"""Draws of the fresh check (another seed), besides the nominal plant."""

BUDGET_S = 120.0
"""The search's time budget: no new step is tried after it (the fresh check runs all the same)."""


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


def design(plant, out, settings: dict | None = None, stop: float = 20.0, draws: int = 8, seed: int = 1,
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
    if not (isinstance(stop, (int, float)) and 0 < stop <= 1e4):
        raise InputError(f"stop {stop}: must be in (0, 10000] s")
    desc = load_plant_description(plant)
    n, settings = desc.order, dict(settings or {})
    fixed = {**known_design(desc, log), **settings}
    _check_settings(fixed, n)
    out = Path(out)
    workers = workers or max(1, os.cpu_count() or 1)
    with tempfile.TemporaryDirectory(prefix="pptc-design-") as tmp:
        tried, best = _search(Path(tmp), plant, desc, fixed, settings, stop, _draws(desc, draws, seed), workers,
                              started, log)
        params, held, points, step, search_path = best
        fresh_held = _evaluate(search_path, load_scenario(search_path, BUILTIN_NAMES), [params],
                               _draws(desc, FRESH, seed + 1), step, stop, workers, fixed)[0][0]
    result = DesignResult(out, params, step, held, points, fresh_held, FRESH + 1, time.monotonic() - started, tried)
    _write(result, desc, plant, stop)
    log(f"written: {out} (fresh check: holds on {fresh_held} of {FRESH + 1} points; {result.seconds:.1f} s)")
    return result


def _search(tmp: Path, plant, desc, fixed: dict, settings: dict, stop: float, draw_set: list, workers: int,
            started: float, log) -> tuple[list, tuple]:
    """The grid at each step of :data:`STEPS` (module docstring): the steps tried, and the best
    ``(parameters, held, points, step, its search scenario)``."""
    from ..config.scenario import load_scenario
    from ..fmubuild import BUILTIN_NAMES

    n, grid = desc.order, candidates()
    tried: list = []
    best: tuple | None = None
    for step in STEPS:
        if best is not None and (best[1] == best[2] or time.monotonic() - started > BUDGET_S):
            break
        scenario_path = tmp / f"search-{len(tried)}.toml"
        designs = [{**fixed, **c.parameters(n), **settings} for c in grid]
        scenario_path.write_text(scenario_text("design-search", str(Path(plant).resolve()), n, fixed, stop, step, []))
        scores = _evaluate(scenario_path, load_scenario(scenario_path, BUILTIN_NAMES), designs, draw_set, step, stop,
                           workers, fixed)
        j = min(range(len(grid)), key=lambda i: (-scores[i][0], scores[i][2], scores[i][1]))
        points = len(draw_set) + 1
        tried.append((step, grid[j], scores[j][0], points))
        inner = "k2" if n == 2 else f"k2..k{n}"
        log(f"h = {step:g} s: best k1 = {grid[j].k1:g}, {inner} = {grid[j].k_inner:g}, r = {grid[j].r:g}: holds "
            f"on {scores[j][0]} of {points} points (mean max |e1|/edge {scores[j][1]:.3g})")
        if best is None or scores[j][0] > best[1]:
            best = (designs[j], scores[j][0], points, step, scenario_path)
    assert best is not None                 # STEPS is not empty
    return tried, best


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
