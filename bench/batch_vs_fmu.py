"""The batch engine against the FMU engine (the reference), point by point, on the shipped studies.

Usage: python bench/batch_vs_fmu.py [STUDY ...] [--stop 10] [--sample N] [--seed S] [--workers 2]

STUDY defaults to every ``scenarios/study-*.toml``; a study whose scenario the batch engine cannot
run is skipped (one line says which and why), and so is ``study-montecarlo-example2.toml`` (10,000
points) unless ``--sample`` is given. A study without points of its own (``--find-max-step`` only)
runs the steps of its first ``--find-max-step`` grid (``pptc.studies.max_step.max_step_grid``). Every
point runs to ``--stop`` seconds on both engines with ``--workers`` processes each: all points, or
``--sample N`` of each study drawn at random (``--seed``; the same points for the same seed).
The FMUs are built (or found up to date) before the timing.

Prints per study: the points compared, both engines' wall times, the largest relative difference of
the compared metrics (``pptc.studies.engines.COMPARED``) over the points that did not blow up, how
many points end differently (status, ``t_end`` or ``steps``, or a metric only one engine gives), and
one line per point whose largest difference exceeds 1e-9 or that ends differently. A point that left
the funnel or blew up (not ``ok`` on the FMU engine, or ``max_bound_ratio`` above 1.5: it ends in a
burst that amplifies the last-bit differences of numpy's ``exp``/``tan`` against libm's,
``pptc.studies.engines``) is listed, marked ``diverged``, but does not fail the bench when it ends at
the same step with the same status. Every point that differs by more than 1e-9 runs once more on
the FMU engine with the plant's hbar changed by one unit in the last place: where the FMU engine
itself then moves by more than 1e-9, the point is chaotic (no engine reproduces it to 1e-9: a loop
chattering at a large step, say), listed as such with that figure, and does not fail the bench
either. Exit status 1 if any other point differs by more than 1e-9 or any point ends differently,
else 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pptc.fmubuild import BUILTIN_NAMES  # noqa: E402
from pptc.config.scenario import load_scenario  # noqa: E402
from pptc.config.study import Point, load_study  # noqa: E402
from pptc.runner.prepare import resolve_fmus  # noqa: E402
from pptc.studies.batch_points import batch_reason, batch_setup  # noqa: E402
from pptc.studies.batch_run import batch_rows  # noqa: E402
from pptc.studies.check import check_parameters  # noqa: E402
from pptc.studies.engines import compare_rows  # noqa: E402
from pptc.studies.max_step import max_step_grid  # noqa: E402
from pptc.studies.points import point_spec  # noqa: E402
from pptc.studies.pool import execute  # noqa: E402

TOLERANCE = 1e-9
BIG = "study-montecarlo-example2.toml"


def study_points(study, known) -> list:
    """The study's points, or the steps of its first --find-max-step grid when it has none."""
    points = study.points(known.nominal)
    if points or not study.max_step:
        return points
    ms = study.max_step
    grid = [Point("max_step", {"step": h}, {}, h) for h in max_step_grid(ms["low"], ms["high"], ms["ratio"])]
    return [dataclasses.replace(p, id=study.point_id(p)) for p in grid]


def plan(path: Path, args, out: Path):
    """(study, scenario, specs) to compare, or the reason (a few words) the study is skipped."""
    if path.name == BIG and args.sample is None:
        return "10,000 points: give --sample N"
    study = dataclasses.replace(load_study(path, BUILTIN_NAMES), stop=args.stop)
    scenario = load_scenario(study.scenario_path, BUILTIN_NAMES).with_overrides(order=study.order)
    reason = batch_reason(scenario)
    if reason is not None:
        return reason
    points = study_points(study, check_parameters(study, BUILTIN_NAMES))
    if not points:
        return "no points"
    if args.sample is not None and args.sample < len(points):
        picked = set(random.Random(f"{args.seed} {study.name}").sample(range(len(points)), args.sample))
        points = [p for i, p in enumerate(points) if i in picked]
    specs = [point_spec(study, p, out / study.name) for p in points]
    run = batch_rows(batch_setup(scenario), scenario, specs, workers=args.workers)
    if isinstance(run, str):
        return run
    plant = batch_setup(scenario).plant.name
    known = check_parameters(study, BUILTIN_NAMES)
    return study, scenario, specs, (f"{plant}.hbar", known.nominal(f"{plant}.hbar"))


def timed_rows(rows) -> tuple[dict, float]:
    began = time.perf_counter()
    got = {row["point"]: row for row in rows}
    return got, time.perf_counter() - began


def _ratio(row) -> str:
    value = row.get("max_bound_ratio")
    return "-" if value is None else f"{value:.6g}"


def chaos(specs, fmu: dict, hbar, workers: int) -> dict:
    """Point id -> how far the FMU engine itself moves (largest relative difference of its metrics)
    when the plant's hbar is changed by one unit in the last place: a point where that is above
    the tolerance is chaotic, the FMU engine itself cannot be reproduced to 1e-9 there."""
    name, nominal = hbar
    moved = [dataclasses.replace(s, id=f"{s.id}-ulp", out_dir=f"{s.out_dir}-ulp", parameters={
        **s.parameters, name: math.nextafter(float(s.parameters.get(name, nominal)), math.inf)}) for s in specs]
    again = {row["point"]: row for row in execute(moved, workers, None, lambda: None)} if moved else {}
    return {s.id: compare_rows(fmu[s.id], again[f"{s.id}-ulp"])["largest_relative"] for s in specs}


def compare_study(study, scenario, specs, hbar, workers: int) -> dict:
    """Run ``specs`` on both engines and print the study's lines; returns its counts."""
    resolve_fmus(scenario, log=lambda *a: None)         # built (or found up to date) outside the timing
    batch, batch_s = timed_rows(batch_rows(batch_setup(scenario), scenario, specs, workers=workers)())
    fmu, fmu_s = timed_rows(execute(specs, workers, None, lambda: None))
    counts = {"points": len(specs), "largest": 0.0, "mismatched": 0, "over": 0, "diverged_over": 0, "chaotic": 0}
    differing = [s for s in specs if compare_rows(fmu[s.id], batch[s.id])["largest_relative"] > TOLERANCE]
    moves = chaos(differing, fmu, hbar, workers)
    which, lines = None, []
    for spec in specs:
        c = compare_rows(fmu[spec.id], batch[spec.id])
        over = c["largest_relative"] > TOLERANCE
        chaotic = over and moves[spec.id] > TOLERANCE
        counts["mismatched"] += bool(c["mismatches"])
        counts["chaotic"] += chaotic
        if chaotic and not c["diverged"]:
            c["diverged"] = True
        counts["diverged_over" if c["diverged"] else "over"] += over
        if not c["diverged"] and c["largest_relative"] > counts["largest"]:
            counts["largest"], which = c["largest_relative"], c["largest_metric"]
        if over or c["mismatches"]:
            row = fmu[spec.id]
            lines.append(f"  point {spec.id} {row['status']:14} max|e1|/edge {_ratio(row):>9}  diff "
                         f"{c['largest_relative']:.2e} ({c['largest_metric'] or '-'})"
                         f"{'  diverged' if c['diverged'] else ''}"
                         + (f"; the FMU engine itself moves by {moves[spec.id]:.2e} under one ulp of {hbar[0]}"
                            + (": chaotic" if chaotic else "") if over else "")
                         + "".join(f"; {m}" for m in c["mismatches"]))
    print(f"{study.name}: {len(specs)} points at stop {study.stop:g} s; wall fmu {fmu_s:.1f} s, "
          f"batch {batch_s:.1f} s ({fmu_s / batch_s:.1f}x)")
    print(f"  largest relative difference, non-diverged points: {counts['largest']:.2e} ({which or '-'}); "
          f"status/t_end/steps mismatches: {counts['mismatched']}")
    for line in lines:
        print(line)
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("studies", nargs="*", type=Path, help="study files (default: scenarios/study-*.toml)")
    ap.add_argument("--stop", type=float, default=10.0, help="horizon of every point, s (default 10)")
    ap.add_argument("--sample", type=int, help="N points drawn at random per study (default: all)")
    ap.add_argument("--seed", type=int, default=0, help="seed of --sample (default 0)")
    ap.add_argument("--workers", type=int, default=2, help="processes per engine (default 2)")
    args = ap.parse_args(argv)
    if args.sample is not None and args.sample < 1:
        ap.error("--sample must be at least 1")
    paths = args.studies or sorted((ROOT / "scenarios").glob("study-*.toml"))
    with tempfile.TemporaryDirectory(prefix="pptc-batch-vs-fmu-") as tmp:
        plans = {path: plan(path, args, Path(tmp)) for path in paths}
        skipped = [f"{path.name} ({why})" for path, why in plans.items() if isinstance(why, str)]
        print(f"skipped: {'; '.join(skipped) if skipped else 'none'}")
        totals = [compare_study(*p, args.workers) for p in plans.values() if not isinstance(p, str)]
    total = {key: sum(t[key] for t in totals) for key in ("points", "mismatched", "over", "diverged_over", "chaotic")}
    largest = max((t["largest"] for t in totals), default=0.0)
    ok = total["mismatched"] == 0 and total["over"] == 0
    print(f"overall: {total['points']} points in {len(totals)} studies; largest relative difference, non-diverged "
          f"points: {largest:.2e}; over {TOLERANCE:g}: {total['over']} non-diverged, {total['diverged_over']} "
          f"diverged or chaotic ({total['chaotic']} chaotic); status/t_end/steps mismatches: {total['mismatched']}; "
          f"{'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
