"""``pptc sweep --find-max-step``: the safe communication step, found by a scan (not a bisection).

A step is safe where its run keeps the funnel and, for a study with ``[criteria]``, meets them
(:func:`step_failures`). That is not monotone in the step near the boundary (the sampled loop is
chaotic there), so every step of a geometric grid is tried, then every step between the last grid
step that holds and the first that does not (:func:`scan_max_step`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..config.study import Point, Study
from ..results.files import write_file
from .check import check_parameters
from .points import finished, point_spec
from .pool import execute
from .sweep import write_table

__all__ = ["find_max_step", "scan_max_step", "max_step_grid", "refinement_steps", "step_failures", "held"]


def step_failures(row: dict) -> list[str]:
    """Why a step's row is not safe; empty for a safe step.

    ``"funnel"`` when the run ended ok or bound_violated without keeping the funnel,
    ``"run <status>"`` when it failed (error, timed_out ...), then the criteria not met (its
    ``criteria_failed``, without the run's status said already)."""
    status = row.get("status")
    if row["funnel_held"]:
        failed = []
    else:
        failed = ["funnel"] if status in ("ok", "bound_violated") else [f"run {status}"]
    if row.get("criteria_held", True) is False:
        unmet = str(row.get("criteria_failed") or "criteria").split("; ")
        failed += [c for c in unmet if c and not (failed and c.startswith("run "))]
    return failed


def held(row: dict) -> bool:
    """A step's row is safe: the funnel held and so did the criteria (when the study has any)."""
    return bool(row["funnel_held"]) and row.get("criteria_held", True) is not False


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
        (dict) per step, with at least ``"step"`` (the float given) and ``"funnel_held"`` (bool),
        and ``"criteria_held"`` (bool) for a study with criteria (:func:`held`); the row is kept
        in the result's evaluations. May run the steps in any order or in parallel.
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
    first_fail = next((i for i, h in enumerate(grid) if not held(rows[h])), None)
    if first_fail:                              # not None, not the lowest step
        run(refinement_steps(grid[first_fail - 1], grid[first_fail], resolution), "refine")
    return _verdict(rows, low, high)


def _verdict(rows: dict, low: float, high: float) -> dict:
    """:func:`scan_max_step`'s result from the rows of the steps tried."""
    tried = sorted(rows)
    safe = failing = None
    for h in tried:
        if not held(rows[h]):
            failing = h
            break
        safe = h
    band = [h for h in tried if failing is not None and h > failing and held(rows[h])]
    if safe is None:
        note = f"even the lowest step tried, {low:g} s, fails ({', '.join(step_failures(rows[tried[0]]))}): " \
               f"lower find_max_step.low"
    elif failing is None:
        note = f"every step tried holds, up to find_max_step.high = {high:g} s"
    else:
        note = ""
    return {"safe_step": safe, "smallest_failing_step": failing, "chaotic_band": band,
            "gap": failing / safe - 1 if safe is not None and failing is not None else None,
            "runs": len(tried), "note": note, "evaluations": [rows[h] for h in tried]}


def find_max_step(study: Study, out_dir: Path, quiet: bool = False, log=print, workers: int | None = None,
                  scheduler: str | None = None, evaluate=None, figures: bool = True, builtin_fmus=(),
                  known=None) -> dict:
    """The largest communication step that keeps the funnel and meets the criteria, checked:
    :func:`scan_max_step` with :func:`held`.

    Each step tried is a point of the study (its id from the step), run by :func:`run_point` on the
    local pool (``workers``) or a Dask cluster (``scheduler``), once the study's parameters are
    checked (:func:`pptc.studies.check.check_parameters`, unless ``known`` holds them checked); a
    point already done in ``out_dir`` is not run again. Writes ``max_step.json`` (the result, every
    evaluation with what failed), ``points.csv`` and, with ``figures``, ``max_step.png``
    (:func:`pptc.figures.scan_figure.write_scan_figure`).

    Parameters
    ----------
    study : Study
        Its ``max_step`` (``[find_max_step]``) sets the scan, its ``criteria`` what holds.
    out_dir : Path
        The study folder.
    quiet, log : bool, callable, optional
        No line per evaluation; where the lines go.
    workers, scheduler : int, str, optional
        Local worker processes (default: the number of cores), or a Dask scheduler's address.
    evaluate : callable, optional
        ``evaluate(steps) -> rows`` instead of running points (for tests; nothing is checked).
    figures, builtin_fmus, known : optional
        Write the figure; the built-in FMU names and the checked parameters, for the check.

    Returns
    -------
    dict
        What :func:`scan_max_step` returns, with the study, the scan's settings, ``criteria``,
        ``failed_at_smallest_failing_step`` (:func:`step_failures`), ``reused`` (the points done
        already) and ``written`` (file names).
    """
    if evaluate is None and known is None:
        check_parameters(study, builtin_fmus)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ms = study.max_step
    points = _StepPoints(study, out_dir, workers, scheduler, None if quiet else log)
    scan = scan_max_step(points.injected(evaluate) if evaluate else points.run, ms["low"], ms["high"], ms["ratio"],
                         ms["resolution"])
    by_step = {r["step"]: r for r in scan["evaluations"]}
    failing = scan["smallest_failing_step"]
    result = {"study": study.name, "scenario": str(study.scenario_path), "stop": study.stop, **ms,
              "criteria": dict(study.criteria), **{k: v for k, v in scan.items() if k != "evaluations"},
              "failed_at_smallest_failing_step": None if failing is None else step_failures(by_step[failing]),
              "reused": points.reused, "evaluations": [_evaluation(r, study.criteria) for r in scan["evaluations"]]}
    written = write_table(out_dir, scan["evaluations"])
    result["written"] = ["max_step.json"] + [Path(w).name for w in written]
    write_file(out_dir / "max_step.json", json.dumps(result, indent=2))     # the result before any figure
    if figures:
        from ..figures.scan_figure import write_scan_figure

        if write_scan_figure(out_dir / "max_step.png", result) is not None:     # None: said in one line
            result["written"].append("max_step.png")
            write_file(out_dir / "max_step.json", json.dumps(result, indent=2))
    return result


def _evaluation(row: dict, criteria: dict) -> dict:
    """A step's entry in max_step.json: its outcome, the metrics bounded (and the effort, max |v|
    and max |aleph|), and what failed (:func:`step_failures`)."""
    keep = ("step", "phase", "status", "max_bound_ratio", "violation_time", "max_abs_v", "max_abs_aleph",
            *[c for c in criteria if c not in ("max_bound_ratio", "max_abs_v", "max_abs_aleph")], "funnel_held")
    entry = {k: row.get(k) for k in keep}
    if criteria:
        entry["criteria_held"] = row.get("criteria_held")
    entry["failed"] = step_failures(row)
    return entry


class _StepPoints:
    """The steps of a scan run as points of the study (each with an id from its step), reported one
    line each, counting the points found already done."""

    def __init__(self, study: Study, out_dir: Path, workers, scheduler, log) -> None:
        self.study, self.out_dir, self.workers, self.scheduler, self.log = study, out_dir, workers, scheduler, log
        self.reused = 0

    def report(self, row) -> None:
        if self.log is not None:
            ratio, when = row.get("max_bound_ratio"), row.get("violation_time")
            failed = [f for f in step_failures(row) if f != "funnel" and not f.startswith("run ")]
            self.log(f"  step {row['step']:.4g}: {row.get('status')}, max |e1|/edge "
                     f"{'-' if ratio is None else f'{ratio:.3g}'}" + (f" (left at t = {when:g} s)" if when else "")
                     + (f"; criteria not met: {', '.join(failed)}" if failed else ""))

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
