"""``pptc sweep --find-max-step``: the safe communication step, found by a scan (not a bisection).

Keeping the funnel is not monotone in the step near the boundary (the sampled loop is chaotic
there), so every step of a geometric grid is tried, then every step between the last grid step
that keeps the funnel and the first that does not (:func:`scan_max_step`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..config.study import Point, Study
from .points import finished, point_spec
from .pool import execute
from .sweep import write_table

__all__ = ["find_max_step", "scan_max_step", "max_step_grid", "refinement_steps"]


def _tried(step: float) -> float:
    """A step as tried and reported: 4 significant digits (so that the number shown is the number run)."""
    return float(f"{step:.4g}")


def max_step_grid(low: float, high: float, ratio: float) -> list[float]:
    """The scan's geometric grid: ``low``, ``low * ratio``, ``low * ratio**2``, ... up to ``high``.

    Parameters
    ----------
    low, high : float
        The first and the last step of the grid (s); both are tried as given.
    ratio : float
        The grid's density: each step is ``ratio`` times the one below (the last interval, up to
        ``high``, may be shorter). Inner steps are rounded to 4 significant digits.

    Returns
    -------
    list of float
        Increasing, without repeats.
    """
    steps, k = [low], 1
    while low * ratio ** k < high * (1 - 1e-9):
        steps.append(_tried(low * ratio ** k))
        k += 1
    steps.append(high)
    return sorted(set(steps))


def refinement_steps(safe: float, failing: float, resolution: float) -> list[float]:
    """The steps strictly between ``safe`` and ``failing``, geometrically at most ``resolution`` apart.

    Parameters
    ----------
    safe, failing : float
        The last grid step that kept the funnel and the first one above it that did not.
    resolution : float
        The largest relative gap between two neighbouring tried steps (0.01: 1 %), counting the
        rounding to 4 significant digits (at most 0.05 % each).

    Returns
    -------
    list of float
        Increasing; empty when ``failing / safe <= 1 + resolution`` already.
    """
    per = (1.0 + resolution) / 1.001            # room for the rounding of both neighbours
    n = math.ceil(math.log(failing / safe) / math.log(per) - 1e-12)
    steps = {_tried(safe * (failing / safe) ** (j / n)) for j in range(1, n)}
    return sorted(h for h in steps if safe < h < failing)


def scan_max_step(evaluate, low: float, high: float, ratio: float = 1.25, resolution: float = 0.01) -> dict:
    """Find the safe step by a scan: a geometric grid, then a refinement below its first failure.

    1. Every step of :func:`max_step_grid` (``low`` to ``high``, ``ratio`` apart) is tried.
    2. Between the last grid step that kept the funnel with every grid step below it too, and the
       first grid step that did not, every step of :func:`refinement_steps` (at most
       ``resolution`` apart) is tried.

    The safe step is the largest tried step such that every tried step at or below it kept the
    funnel: a refinement step that fails lowers it, a failing step is never reported. Nothing is
    assumed about the steps above the smallest failing one (the loop can be chaotic there):
    those that kept the funnel are listed as the chaotic band, and are not safe. The safe step is
    within ``resolution`` of the smallest failing step; the steps below the refined interval are
    checked at the grid's density only.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(steps) -> rows``: runs the given steps (a list of floats) and returns one row
        (dict) per step, with at least ``"step"`` (the float given) and ``"funnel_held"`` (bool);
        the row is kept in the result's evaluations. May run the steps in any order or in parallel.
    low, high : float
        The scan's range (s), ``0 < low < high``.
    ratio : float, optional
        The grid's density, > 1.
    resolution : float, optional
        The refinement's largest relative gap.

    Returns
    -------
    dict
        ``safe_step`` (None if ``low`` fails), ``smallest_failing_step`` (None if every step
        tried keeps the funnel), ``chaotic_band`` (the tried steps above the smallest failing one
        that kept the funnel, increasing), ``gap`` (smallest failing / safe - 1), ``runs`` (the
        number of steps tried), ``note``, and ``evaluations`` (every row, by increasing step,
        with ``"phase"``: ``"grid"`` or ``"refine"``).
    """
    rows: dict[float, dict] = {}

    def run(steps, phase):
        todo = [h for h in steps if h not in rows]
        for row in evaluate(todo):
            rows[row["step"]] = {**row, "phase": phase}
        missing = [h for h in todo if h not in rows]
        if missing:
            raise ValueError(f"the evaluator returned no row for the steps {missing}")

    grid = max_step_grid(low, high, ratio)
    run(grid, "grid")
    first_fail = next((i for i, h in enumerate(grid) if not rows[h]["funnel_held"]), None)
    if first_fail:                              # not None, not the lowest step
        run(refinement_steps(grid[first_fail - 1], grid[first_fail], resolution), "refine")
    return _verdict(rows, low, high)


def _verdict(rows: dict, low: float, high: float) -> dict:
    """:func:`scan_max_step`'s result from the rows of the steps tried."""
    tried = sorted(rows)
    safe = failing = None
    for h in tried:
        if not rows[h]["funnel_held"]:
            failing = h
            break
        safe = h
    band = [h for h in tried if failing is not None and h > failing and rows[h]["funnel_held"]]
    if safe is None:
        note = f"the funnel breaks even at the lowest step tried, {low:g} s: lower find_max_step.low"
    elif failing is None:
        note = f"the funnel holds at every step tried, up to find_max_step.high = {high:g} s"
    else:
        note = ""
    return {"safe_step": safe, "smallest_failing_step": failing, "chaotic_band": band,
            "gap": failing / safe - 1 if safe is not None and failing is not None else None,
            "runs": len(tried), "note": note, "evaluations": [rows[h] for h in tried]}


def find_max_step(study: Study, out_dir: Path, quiet: bool = False, log=print, workers: int | None = None,
                  scheduler: str | None = None, evaluate=None) -> dict:
    """The largest communication step that keeps the funnel, checked: :func:`scan_max_step`.

    A step "keeps the funnel" when the run over the study's horizon ends ``ok`` with
    max_bound_ratio < 1. Each step tried is a point of the study (its id from the step), run by
    :func:`run_point` on the local pool (``workers``) or a Dask cluster (``scheduler``); a
    point already done in ``out_dir`` is not run again. Writes ``max_step.json`` (the result and
    every evaluation) and ``points.csv`` (the evaluations' rows).

    Parameters
    ----------
    study : Study
        Its ``max_step`` (``[find_max_step]``: low, high, ratio, resolution) sets the scan.
    out_dir : Path
        The study folder.
    quiet : bool, optional
        No line per evaluation.
    log : callable, optional
        Where the lines go.
    workers : int, optional
        Local worker processes (default: the number of cores).
    scheduler : str, optional
        A Dask scheduler's address, instead of the local pool.
    evaluate : callable, optional
        ``evaluate(steps) -> rows``, instead of running the points (for tests; see
        :func:`scan_max_step`).

    Returns
    -------
    dict
        What :func:`scan_max_step` returns, with the study, the scan's settings and ``reused``
        (the points found already done).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ms = study.max_step
    points = _StepPoints(study, out_dir, workers, scheduler, None if quiet else log)
    scan = scan_max_step(points.injected(evaluate) if evaluate else points.run, ms["low"], ms["high"], ms["ratio"],
                         ms["resolution"])
    keep = ("step", "phase", "status", "max_bound_ratio", "violation_time", "funnel_held")
    result = {"study": study.name, "scenario": str(study.scenario_path), "stop": study.stop, **ms,
              **{k: v for k, v in scan.items() if k != "evaluations"}, "reused": points.reused,
              "evaluations": [{k: r.get(k) for k in keep} for r in scan["evaluations"]]}
    (out_dir / "max_step.json").write_text(json.dumps(result, indent=2))
    write_table(out_dir, scan["evaluations"])
    return result


class _StepPoints:
    """The steps of a scan run as points of the study (each with an id from its step), reported one
    line each, counting the points found already done."""

    def __init__(self, study: Study, out_dir: Path, workers, scheduler, log) -> None:
        self.study, self.out_dir, self.workers, self.scheduler, self.log = study, out_dir, workers, scheduler, log
        self.reused = 0

    def report(self, row) -> None:
        if self.log is not None:
            ratio, when = row.get("max_bound_ratio"), row.get("violation_time")
            self.log(f"  step {row['step']:.4g}: {row.get('status')}, max |e1|/edge "
                     f"{'-' if ratio is None else f'{ratio:.3g}'}" + (f" (left at t = {when:g} s)" if when else ""))

    def run(self, steps) -> list[dict]:
        specs = []
        for step in steps:
            point = Point("max_step", {"step": step}, {}, step)
            specs.append(point_spec(self.study, Point(point.block, point.coordinates, {}, step,
                                                      self.study.point_id(point)), self.out_dir))
        self.reused += sum(finished(Path(s.out_dir)) for s in specs)
        rows = []
        for row in execute(specs, self.workers or os.cpu_count() or 1, self.scheduler, lambda: None):
            if row["status"] == "interrupted":
                raise KeyboardInterrupt
            self.report(row)
            rows.append(row)
        return rows

    def injected(self, evaluate):
        def run(steps):
            rows = evaluate(steps)
            for row in rows:
                self.report(row)
            return rows
        return run
